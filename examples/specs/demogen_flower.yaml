# DemoGen's flower task from its own source zarr (a fixed camera, DP3's layout), three of its 16
# placements, VAO off: what DemoGen itself generates (tests/generation/test_demogen_parity.py checks
# the match). The zarr is DemoGen's data, kept beside this repository in ../shared/data/demogen.
name: demogen-flower
source: {uri: ../../../shared/data/demogen/source/flower.zarr, format: dp3-zarr}
state: {position: [0, 3]}        # DP3's agent_pos starts with the end-effector xyz
action: {position: [0, 3], kind: delta}   # DP3's actions are xyz steps
rest: robot                      # a fixed camera: what is not an object moves with the arm
objects:                         # one box per source episode (3 episodes)
  - name: object
    role: manipulated
    bbox:
      - [[0.4076, -0.0013, 0.0], [0.5187, 0.2575, 0.2004]]
      - [[0.4131, -0.0023, 0.0], [0.5141, 0.2590, 0.1915]]
      - [[0.4088, -0.0038, 0.0], [0.5232, 0.2502, 0.2028]]
  - name: target
    role: target
    bbox:
      - [[0.3870, -0.2246, 0.0], [0.5238, -0.0879, 0.2357]]
      - [[0.3846, -0.2264, 0.0], [0.5237, -0.0840, 0.2361]]
      - [[0.3852, -0.2221, 0.0], [0.5241, -0.0859, 0.2370]]
stages:
  - {kind: motion, until: 6}
  - {kind: skill, object: object, until: 68}
  - {kind: motion, until: 83}
  - {kind: skill, object: target}
placements:
  - {object: [0.1, 0.1, 0.0], target: [0.1, 0.1, 0.0]}
  - {object: [0.1, 0.1, 0.0], target: [-0.1, 0.1, 0.0]}
  - {object: [0.1, 0.1, 0.0], target: [0.1, -0.1, 0.0]}
replan: stepwise
points: 1024
