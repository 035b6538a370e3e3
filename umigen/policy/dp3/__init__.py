"""DP3 (3D Diffusion Policy, Ze et al. 2024): a light PointNet encoder and a conditional 1-D UNet."""
