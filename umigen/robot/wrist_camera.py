"""A RealSense on the arm's wrist, seen through the ingest point pipeline: each observation's cloud is
made from the newest depth frame exactly as ``umigen ingest`` makes a recorded frame's
(``umigen.calibration.cloud.frame_cloud`` with the same ``IngestOptions``), then moved into the base
frame by ``T_base_cam = T_base_ee @ T_ee_cam`` (the calibration's ``T_tracker_ee⁻¹ T_tracker_cam``).
"""

from __future__ import annotations

import dataclasses
import threading

import numpy as np
import pyrealsense2 as rs

from schemas.calibration import Calibration
from umigen.calibration.apply import IngestOptions, pose_state
from umigen.calibration.cloud import frame_cloud
from umigen.geometry import compose, invert
from umigen.io.realsense_record import DEVICES, DeviceSource, find_streams
from umigen.io.realsense_streams import TO_RGB, aligned, pinhole_intrinsics

FRAME_TIMEOUT_S = 2.0


@dataclasses.dataclass(frozen=True)
class FieldObservation:
    """What the policy sees on a real arm (the attributes of ``umigen.sim.SimObservation`` it reads):
    ``wrist_cloud`` (N, 6) base frame, ``wrist_cloud_cam`` (N, 6) camera frame, ``wrist_count`` real
    points, ``agent_pos`` (10,) TCP xyz + rot6d + gripper width (m), the measured ``T_base_ee``."""

    wrist_cloud: np.ndarray
    wrist_cloud_cam: np.ndarray
    wrist_count: int
    agent_pos: np.ndarray
    T_base_ee: np.ndarray


class WristCamera:
    """The newest depth (and aligned colour) frame of ``source``'s depth camera, as a cloud."""

    def __init__(self, source: DeviceSource, calibration: Calibration, options: IngestOptions) -> None:
        self.streams = find_streams(source.sensors())
        self.source = source
        color = self.streams.color  # used only when aligned to depth
        self.color = color if color is not None and aligned(self.streams.depth[1], color[1]) else None
        self.intrinsics = pinhole_intrinsics(DEVICES, self.streams.depth[1])
        self.depth_scale = float(self.streams.depth[0].as_depth_sensor().get_depth_scale())
        self.T_ee_cam = compose(
            invert(calibration.T_tracker_ee.as_array()), calibration.T_tracker_cam.as_array()
        )
        self.depth_range_m = calibration.depth_range_m
        self.options = options
        self._latest: dict[str, np.ndarray] = {}
        self._fresh = threading.Event()
        self._lock = threading.Lock()
        self._started: list = []

    def _on_frame(self, frame: rs.frame) -> None:
        kind = frame.get_profile().stream_type().name
        if kind == "depth":
            image = np.array(frame.as_depth_frame().get_data(), dtype=np.uint16, copy=True)
        else:
            fmt = frame.get_profile().format().name
            image = np.ascontiguousarray(TO_RGB[fmt](np.asanyarray(frame.as_video_frame().get_data())))
        with self._lock:
            self._latest[kind] = image
        if kind == "depth":
            self._fresh.set()

    def start(self) -> None:
        pairs = [self.streams.depth] + ([self.color] if self.color is not None else [])
        with self.source.starting():
            for sensor, profile in pairs:
                sensor.open(profile)
                sensor.start(self._on_frame)
                self._started.append(sensor)

    def stop(self) -> None:
        while self._started:
            sensor = self._started.pop()
            sensor.stop()
            sensor.close()

    def observation(self, T_base_ee: np.ndarray, gripper_m: float) -> FieldObservation:
        """The cloud of the newest depth frame (waiting for one after the previous call, unless the source
        has ended), with the state of the arm at ``T_base_ee`` (4, 4) and ``gripper_m``."""
        if not self._fresh.wait(FRAME_TIMEOUT_S) and not (self.source.finished.is_set() and self._latest):
            raise RuntimeError(f"the wrist camera sent no depth frame for {FRAME_TIMEOUT_S:g} s")
        self._fresh.clear()
        with self._lock:
            depth, color = self._latest["depth"], self._latest.get("color")
        cam, count = frame_cloud(
            depth.astype(np.float32) * np.float32(self.depth_scale), color, self.intrinsics,
            self.depth_range_m, self.options.points, self.options.voxel_m,
        )  # fmt: skip
        T_base_cam = compose(T_base_ee, self.T_ee_cam)
        base = cam.copy()
        base[:count, :3] = cam[:count, :3] @ T_base_cam[:3, :3].T.astype(np.float32) + T_base_cam[:3, 3]
        state = pose_state(T_base_ee[None], np.array([gripper_m]))[0]
        return FieldObservation(base, cam, int(count), state, T_base_ee)
