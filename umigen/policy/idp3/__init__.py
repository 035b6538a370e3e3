"""iDP3 (Improved 3D Diffusion Policy, Ze et al. 2024b): egocentric camera-frame clouds, multi-stage
PointNet encoder."""
