# The smallest spec for the example session: two placements, no perturbation, VAO on (two
# episodes in a few seconds). Every key left out takes its default (docs/spec.md).
name: kiwi-quick
source: {uri: ../../runs/examples/recorded, episodes: [kiwi_demo]}
rest: static
gripper_box_cam: [[-0.0732, 0.0273, 0.2224], [0.0467, 0.0697, 0.308]]
objects:
  - {name: object, role: manipulated, bbox: [[0.5132, -0.1689, 0.004], [0.5908, -0.1015, 0.055]]}
  - {name: target, role: target, bbox: [[0.3601, 0.0546, 0.004], [0.5101, 0.2046, 0.025]]}
stages:
  - {kind: motion, until: 9}
  - {kind: skill, object: object, until: 20, grasp: 16}
  - {kind: motion, until: 27}
  - {kind: skill, object: target}
placements:
  - {object: [0.05, 0.0, 0.0], target: [0.0, 0.03, 0.0]}
  - {object: [-0.05, 0.0, 0.0], target: [0.0, -0.03, 0.0]}
vao: {enabled: true, camera: {mount: wrist}, depth_range_m: [0.25, 1.0]}
