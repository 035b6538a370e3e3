"""Running a policy on an arm (``umigen deploy``): a small robot interface with two backends.

- ``safety``: targets held inside the workspace and under the speed limits
- ``env``: ``RobotEnv``, a backend seen as an evaluation environment (``umigen.policy.rollout.Env``), so
  a deployment runs the very loop evaluation runs; dry-run, limits, a stop on any exception
- ``sim_backend``: the simulator (``umigen.sim.SimEnv``), the reference
- ``ur_rtde_backend``: a Universal Robots arm through ``ur_rtde`` (servoL), imported lazily
- ``wrist_camera``: a RealSense on the wrist → the ingest point pipeline (``umigen.calibration.cloud``)
- ``deploy``: ``deploy(checkpoint, backend, limits, …)``
"""
