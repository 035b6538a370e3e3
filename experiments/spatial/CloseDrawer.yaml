# Spatial generalisation on CloseDrawer (the paper's Open-Drawer: articulated): umigen experiment
# spatial --task CloseDrawer. xy in the base frame (m) of the cabinet (the drawer moves with it); its
# region is x in [0.15, 0.27], y in [-0.12, 0.12] (umigen.sim.spec, measured in
# docs/results/spatial_workspace.md). 3 sources × 5 points × 9 = 135 generated demos per dataset.
task: CloseDrawer
sources: [[0.21, 0.0], [0.21, -0.03], [0.21, 0.03]]
points:                               # the four corners and one edge midpoint, 1 cm inside the region
  - [0.16, -0.11]
  - [0.16, 0.11]
  - [0.26, -0.11]
  - [0.26, 0.11]
  - [0.21, 0.11]
perturbation: {spacing_m: 0.015}
evaluation: {trials: 10, radius_m: 0.015, random_trials: 30, arms: [UR5e, Kinova3, IIWA], workers: 1}
train: {preset: cpu, steps: 4000, batch_size: 64, seed: 42, checkpoint_every: 500, threads: 1}
cloud_points: 1024
fidelity_episodes: 12
seed: 0
