"""Paper eqs. 1–3 applied to a session (DESIGN.md §3).

- ``P_base = T_base_odom @ T_odom_tracker(t) @ T_tracker_cam @ P_cam``
- ``T_base_ee(t) = T_base_odom @ T_odom_tracker(t) @ T_tracker_ee``
- ``T_base_cam(t) = T_base_ee(t) @ T_ee_cam``

``T_odom_tracker(t)`` is interpolated at each depth timestamp (linear + slerp); a depth frame outside
the pose stream's span is an error. The gripper width is interpolated likewise.

The resulting episode's ``agent_pos`` and ``action`` are (T, 10): end-effector xyz + 6-D rotation +
gripper width, in the base frame; ``action[t]`` is the pose reached at frame ``t + 1`` (the last frame
holds its pose), i.e. absolute end-effector targets as a policy executes them.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from schemas.bounds import MAX_POINTS, MAX_VOXEL_M
from schemas.calibration import Calibration
from schemas.episode import Episode, EpisodeMeta
from schemas.errors import InputError
from schemas.transform import Transform
from umigen.calibration.cloud import frame_cloud
from umigen.geometry import compose, interpolate_poses, invert, matrix_to_pose7, matrix_to_rot6d
from umigen.io.session_folder import SessionRecording


class IngestOptions(BaseModel):
    """How depth frames become fixed-size clouds."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    points: int = Field(default=4096, gt=0, le=MAX_POINTS, description="points per frame after sampling")
    voxel_m: float = Field(
        default=0.004,
        ge=0,
        le=MAX_VOXEL_M,
        allow_inf_nan=False,
        description="voxel size of the thinning before FPS",
    )


@dataclasses.dataclass(frozen=True)
class CalibrationResult:
    """Per depth frame: ``T_base_ee`` (T, 4, 4), ``T_base_cam`` (T, 4, 4), ``gripper_m`` (T,)."""

    T_base_ee: np.ndarray
    T_base_cam: np.ndarray
    gripper_m: np.ndarray


def frame_poses(rec: SessionRecording, cal: Calibration) -> CalibrationResult:
    """End-effector and camera poses and gripper width at every depth timestamp of ``rec``."""
    t = rec.frame_timestamps_s
    try:
        T_odom_tracker = interpolate_poses(t, rec.pose_timestamps_s, rec.T_odom_tracker)
    except ValueError as err:
        raise InputError(
            rec.root / rec.files.poses, "timestamp_s", f"pose stream does not cover the depth frames: {err}"
        ) from None
    g_t = rec.gripper_timestamps_s
    if t.min() < g_t[0] or t.max() > g_t[-1]:
        raise InputError(
            rec.root / rec.files.gripper,
            "timestamp_s",
            f"gripper stream [{g_t[0]:.6f}, {g_t[-1]:.6f}] s does not cover "
            f"the depth frames [{t.min():.6f}, {t.max():.6f}] s",
        )
    T_base_tracker = compose(cal.T_base_odom.as_array(), T_odom_tracker)
    return CalibrationResult(
        T_base_ee=compose(T_base_tracker, cal.T_tracker_ee.as_array()),
        T_base_cam=compose(T_base_tracker, cal.T_tracker_cam.as_array()),
        gripper_m=np.interp(t, g_t, rec.gripper_width_m),
    )


def pose_state(T_base_ee: np.ndarray, gripper: np.ndarray) -> np.ndarray:
    """(T, 10) float32: xyz + rot6d of ``T_base_ee`` (T, 4, 4) and the gripper width (T,)."""
    return np.concatenate(
        [T_base_ee[:, :3, 3], matrix_to_rot6d(T_base_ee[:, :3, :3]), gripper[:, None]], axis=1
    ).astype(np.float32)


def calibrate_session(
    rec: SessionRecording,
    cal: Calibration | None = None,
    options: IngestOptions | None = None,
    progress: Callable[[int], None] | None = None,
) -> Episode:
    """The calibrated episode of a session: clouds in cam and base frames, poses, state and actions."""
    cal = cal or rec.calibration
    options = options or IngestOptions()
    if cal is None:
        raise InputError(
            rec.root / rec.files.calibration, "<file>", "no calibration: give --calibration FILE"
        )
    poses = frame_poses(rec, cal)
    T, N = rec.num_frames, options.points
    cloud_cam = np.zeros((T, N, 6), dtype=np.float32)
    cloud_base = np.zeros((T, N, 6), dtype=np.float32)
    counts = np.zeros(T, dtype=np.int32)
    for i in range(T):
        color = rec.color(i) if rec.has_color() else None
        pts, count = frame_cloud(
            rec.depth_m(i), color, rec.manifest.intrinsics, cal.depth_range_m, options.points, options.voxel_m
        )
        if count == 0:
            raise InputError(rec.depth_path(i), "depth", "no valid depth inside depth_range_m")
        cloud_cam[i] = pts
        cloud_base[i, :, 3:] = pts[:, 3:]
        cloud_base[i, :count, :3] = (
            pts[:count, :3] @ poses.T_base_cam[i, :3, :3].T + poses.T_base_cam[i, :3, 3]
        ).astype(np.float32)
        counts[i] = count
        if progress:
            progress(i + 1)
    state = pose_state(poses.T_base_ee, poses.gripper_m)
    action = np.concatenate([state[1:], state[-1:]], axis=0)
    T_ee_cam = compose(invert(cal.T_tracker_ee.as_array()), cal.T_tracker_cam.as_array())
    meta = EpisodeMeta(
        episode_id=rec.manifest.session_id,
        task=rec.manifest.task,
        embodiment="handheld",
        source=f"session:{rec.root.name}",
        intrinsics=rec.manifest.intrinsics,
        T_ee_cam=Transform.from_array(T_ee_cam),
    )
    return Episode(
        meta=meta,
        point_cloud=cloud_base,
        point_count=counts,
        point_cloud_cam=cloud_cam,
        agent_pos=state,
        action=action,
        ee_pose=matrix_to_pose7(poses.T_base_ee).astype(np.float32),
        cam_pose=matrix_to_pose7(poses.T_base_cam).astype(np.float32),
        gripper=poses.gripper_m.astype(np.float32),
        timestamp_s=rec.frame_timestamps_s.astype(np.float64),
    )
