# Spatial generalisation on Lift (the paper's Kiwi: one object, no occlusion): umigen experiment spatial
# --task Lift. xy in the base frame (m) of the cube; its region is x, y in [-0.12, 0.12]
# (umigen.sim.spec, measured in docs/results/spatial_workspace.md). 3 sources × 8 points × 9 = 216
# generated demos per dataset. See docs/experiments.md.
task: Lift
sources: [[0.0, 0.0], [0.03, -0.03], [-0.03, 0.03]]   # near the centre
points:                                                # corners and edge midpoints of a ±10 cm square
  - [-0.1, -0.1]
  - [-0.1, 0.0]
  - [-0.1, 0.1]
  - [0.0, -0.1]
  - [0.0, 0.1]
  - [0.1, -0.1]
  - [0.1, 0.0]
  - [0.1, 0.1]
perturbation: {spacing_m: 0.015}
evaluation: {trials: 10, radius_m: 0.015, random_trials: 30, arms: [UR5e, Kinova3, IIWA], workers: 2}
train: {preset: cpu, steps: 2000, batch_size: 64, seed: 42, checkpoint_every: 500, threads: 1, lanes: 2}
cloud_points: 1024
fidelity_episodes: 12
seed: 0
