"""Simulation renders on the CPU through EGL; set that before anything imports MuJoCo."""

import os

os.environ.setdefault("MUJOCO_GL", "egl")
