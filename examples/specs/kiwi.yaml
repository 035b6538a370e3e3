# The Kiwi protocol on the example session (docs/spec.md explains every key; defaults are given in
# brackets). Run it after ingesting the session (examples/README.md):
#   umigen generate examples/specs/kiwi.yaml --out runs/examples/generated
# All positions are metres in the robot base frame (z up) unless a key says otherwise.

name: kiwi                       # prefix of generated episode ids: kiwi-<source id>-p<placement>-q<perturbation> [gen]

source:                          # where the source episodes are
  uri: ../../runs/examples/recorded   # a dataset URI; a relative path is taken from this file's folder
  format: lance                  # lance (a UMIGen dataset) | dp3-zarr (a DP3 / DemoGen zarr) [lance]
  episodes: [kiwi_demo]          # episode ids of a lance source [all]

state:                           # which agent_pos dims are the end-effector pose
  position: [0, 3]               # xyz: dims [start, end) [0, 3]
  rotation6d: [3, 9]             # 6-D rotation dims; needed for yawed placements [none]
action:
  position: [0, 3]               # [0, 3]
  rotation6d: [3, 9]             # [none]
  kind: absolute                 # absolute (targets) | delta (steps, DP3's zarrs) [absolute]
  tracking: fitted               # fitted (lead for a lagging controller) | none [fitted]

rest: static                     # unlabelled points: static (the scene stays put; a wrist camera)
                                 # | robot (they move with the end-effector; DemoGen's fixed camera) [robot]
gripper_box_cam: [[-0.0732, 0.0273, 0.2224], [0.0467, 0.0697, 0.308]]
                                 # with rest: static, the CAMERA-frame box holding the gripper's own
                                 # fingers (they move with the camera) [found in the source]

objects:                         # axis-aligned boxes over the source's first frames (umigen viz boxes)
  - name: object                 # letters, digits, _ and -
    role: manipulated            # manipulated (grasped, carried) | target (acted on in place)
    bbox: [[0.5132, -0.1689, 0.004], [0.5908, -0.1015, 0.055]]   # [[x0, y0, z0], [x1, y1, z1]]
  - name: target
    role: target
    bbox: [[0.3601, 0.0546, 0.004], [0.5101, 0.2046, 0.025]]     # or one such box per source episode

stages:                          # consecutive frame ranges; each ends before `until`; the last runs to the end
  - {kind: motion, until: 9}     # free-space motion: replanned to join the moved skills
  - {kind: skill, object: object, until: 20, contact: grasp, grasp: 16}
                                 # moves with its object; contact: grasp | push [grasp if the gripper
                                 # closes here]; grasp: the frame it closes, release: the frame it opens
                                 # again [both from the gripper signal]
  - {kind: motion, until: 27}
  - {kind: skill, object: target}

placements:                      # per source episode, one generated demo per entry (before perturbation):
                                 # object name -> [dx, dy, dz] or [dx, dy, dz, yaw_rad] (yaw about the box
                                 # centre), or an absolute spot {at: [x, y(, z(, yaw_rad))]} of its box centre
  - {object: [0.05, 0.0, 0.0], target: [0.0, 0.03, 0.0]}
  - {object: [0.0354, 0.0354, 0.0], target: [-0.0212, 0.0212, 0.0]}
  - {object: [0.0, 0.05, 0.0], target: [-0.03, 0.0, 0.0]}
  - {object: [-0.0354, 0.0354, 0.0], target: [-0.0212, -0.0212, 0.0]}
  - {object: [-0.05, 0.0, 0.0], target: [0.0, -0.03, 0.0]}
  - {object: [-0.0354, -0.0354, 0.0], target: [0.0212, -0.0212, 0.0]}
  - {object: [0.0, -0.05, 0.0], target: [0.03, 0.0, 0.0]}
  - {object: {at: [0.5874, -0.1706]}, target: [0.0212, 0.0212, 0.0]}   # the kiwi's box centre at x, y

perturbations:
  count: 9                       # 1 (the placement itself) | 9 (a 3x3 xy grid around it) [1]
  spacing_m: 0.015               # grid spacing [0.015]
  objects: [object]              # the objects the grid shifts [the manipulated ones]

replan: linear                   # linear | stepwise (DemoGen's 0.015 m z-steps, xy first) | stepwise-reach
                                 # | blend (the source's path and pace, shifted) [linear]
points: 1024                     # points per generated frame [1024]

vao:                             # visibility-aware optimisation [off]
  enabled: true
  camera: {mount: wrist}         # wrist (its T_ee_cam from the source, or T_ee_cam: 4x4 here)
                                 # | fixed (T_base_cam: 4x4)
  # intrinsics: {width: 640, height: 480, fx: 600, fy: 600, cx: 320, cy: 240}   # [the source's]
  depth_range_m: [0.25, 1.0]     # depth the camera sees, metres [0.1, 2.0]
  occlusion: none                # none | zbuffer (also drop points hidden behind nearer ones) [none]
  zbuffer_cell_px: 1             # smallest zbuffer cell, pixels (sized from the cloud's density) [1]
  zbuffer_margin_m: 0.01         # how far behind the nearest point is hidden [0.01]
  fill: none                     # none | fused (also offer what other source frames saw; needs zbuffer) [none]
  sampler: exact                 # exact (FPS on the visible points) | voxel (FPS after a voxel thinning) [exact]
  voxel_m: 0.004                 # voxel size of the voxel sampler [0.004]

seed: 0                          # [0]
