"""Apply a Cloud-UMI calibration: depth frames → points in cam and base frames, EE and camera poses."""

from umigen.calibration.apply import CalibrationResult, IngestOptions, calibrate_session, frame_poses

__all__ = ["CalibrationResult", "IngestOptions", "calibrate_session", "frame_poses"]
