"""Which points of a frame belong to which object, and which frames to which stage."""
