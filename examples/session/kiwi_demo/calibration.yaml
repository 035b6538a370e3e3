# Calibration of the handheld device (docs/session.md#calibration). Each transform T_a_b is a 4x4
# rigid matrix, rows in metres, that maps points in frame b to frame a: p_a = T_a_b @ p_b.

# The depth camera (OpenCV optical frame: x right, y down, z forward) in the tracking camera's body.
T_tracker_cam:
- [0.9999208014070906, 0.005455964000184844, 0.01134122437084936, 0.01]
- [0.0069808775110298885, -0.9902541110308742, -0.13909731462407382, 0.05]
- [0.01047178411624579, 0.13916547001063617, -0.9902137717150479, 0.1]
- [0.0, 0.0, 0.0, 1.0]

# Where the tracker's session origin ("odom": its pose when tracking started) lies in the robot base
# frame (z up). Measure it by starting the recording with the device in a known dock.
T_base_odom:
- [0.0, 0.0, -1.0, 0.15676131081761674]
- [-1.0, 0.0, 0.0, 0.0]
- [0.0, 1.0, 0.0, 0.413390087285608]
- [0.0, 0.0, 0.0, 1.0]

# The tool centre point (between the fingertips) in the tracker's body frame.
T_tracker_ee:
- [1.0, 0.0, 0.0, 0.0]
- [0.0, -1.0, 0.0, -0.035]
- [0.0, 0.0, -1.0, -0.18]
- [0.0, 0.0, 0.0, 1.0]

# Depth kept [near, far] in metres (optional; default [0.1, 2.0]).
depth_range_m: [0.25, 1.0]
