"""A session's health before it is ingested (``umigen check``): stream integrity, tracking, drift, the
depth–pose time offset and depth holes near the gripper, each against a threshold.

- ``streams``: dropped and duplicated depth frames; tracker confidence, pose jumps and gaps
- ``plane``: the table plane in each depth frame (RANSAC)
- ``table``: drift and time offset from the table plane seen across frames
- ``gripper``: depth holes around the tool centre point's image
- ``session``: ``check_session(rec, calibration, thresholds) -> HealthReport``
"""

from umigen.health.session import check_session

__all__ = ["check_session"]
