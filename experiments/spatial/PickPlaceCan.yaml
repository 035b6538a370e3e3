# Spatial generalisation on PickPlaceCan (the paper's Pick-Place: two objects, the bin fixed):
# umigen experiment spatial --task PickPlaceCan. xy in the base frame (m) of the can; its region is
# x in [-0.01, 0.21], y in [-0.41, -0.09]: the whole start bin less the can's radius (robosuite's own
# range), where the scripted expert succeeds (umigen.sim.spec, measured in
# docs/results/spatial_workspace.md). 6 sources × 5 points × 9 = 270 generated demos per dataset.
task: PickPlaceCan
sources: [[0.1, -0.25], [0.13, -0.25], [0.07, -0.25], [0.1, -0.22], [0.1, -0.28], [0.13, -0.22]]
points:                               # the four corners and one edge midpoint, 2 cm inside the region
  - [0.01, -0.39]
  - [0.01, -0.11]
  - [0.19, -0.39]
  - [0.19, -0.11]
  - [0.1, -0.39]
perturbation: {spacing_m: 0.015}
evaluation: {trials: 10, radius_m: 0.015, random_trials: 30, arms: [UR5e, Kinova3, IIWA], workers: 1}
train: {preset: cpu, steps: 4000, batch_size: 64, seed: 42, checkpoint_every: 500, threads: 1}
cloud_points: 1024
fidelity_episodes: 12
seed: 0
