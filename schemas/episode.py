"""An episode: per-frame arrays in the dataset contract (DESIGN.md §6) and its metadata.

Shapes (T frames, N points per frame):

- ``point_cloud``      (T, N, 6) float32: xyz in the base frame + rgb 0–255
- ``point_cloud_cam``  (T, N, 6) float32 or None: the same points in the camera frame
- ``point_count``      (T,) int32: how many leading points of each frame are real (the rest is padding)
- ``agent_pos``        (T, S) float32: proprioceptive state as the source defines it
- ``action``           (T, A) float32: action as the source defines it
- ``ee_pose``          (T, 7) float32 or None: ``T_base_ee`` as xyz + qxyzw
- ``cam_pose``         (T, 7) float32 or None: ``T_base_cam`` as xyz + qxyzw
- ``gripper``          (T,) float32 or None: opening in metres, or the source's gripper signal
- ``timestamp_s``      (T,) float64 or None: seconds since the recording started
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from schemas.camera import Intrinsics
from schemas.transform import Transform


class Lineage(BaseModel):
    """Where a generated episode came from (all None / False for a recorded one)."""

    model_config = ConfigDict(frozen=True)

    source_episode_id: str | None = None
    placement_id: int | None = None
    perturbation_id: int | None = None
    generated: bool = False
    vao: bool = False


class EpisodeMeta(BaseModel):
    """One row of ``episodes.lance``, less what the storage layer adds when it writes."""

    model_config = ConfigDict(frozen=True)

    episode_id: str = Field(min_length=1)
    task: str = ""
    embodiment: str = "handheld"
    source: str = Field(default="", description="where the episode came from: a session, a zarr, a sim")
    lineage: Lineage = Lineage()
    intrinsics: Intrinsics | None = None
    T_ee_cam: Transform | None = None
    spec_hash: str | None = Field(
        default=None,
        description="generated episodes: hash of what of the spec they depend on (their placement, "
        "their source's boxes and annotation; not the other placements)",
    )
    spec_name: str | None = Field(
        default=None,
        description="generated episodes: the name of the spec that produced them (a spec's run replaces "
        "its own earlier episodes: docs/datasets.md)",
    )
    success: bool | None = Field(default=None, description="replay or rollout success, when validated")
    placement: dict[str, list[float]] | None = Field(
        default=None, description="object name -> [dx, dy, dz, yaw] applied to the source"
    )


def _check(name: str, value: np.ndarray | None, shape: tuple, dtype: type, optional: bool) -> None:
    if value is None:
        if not optional:
            raise ValueError(f"Episode.{name} is required")
        return
    if not isinstance(value, np.ndarray) or value.dtype != dtype:
        got = getattr(value, "dtype", type(value).__name__)
        raise ValueError(f"Episode.{name} must be a {np.dtype(dtype).name} array, got {got}")
    fits = value.ndim == len(shape) and all(
        s is None or s == v for s, v in zip(shape, value.shape, strict=False)
    )
    if not fits:
        raise ValueError(f"Episode.{name} has shape {value.shape}, expected {shape}")


@dataclass
class Episode:
    """Per-frame arrays of one episode plus its metadata; shapes are checked on construction."""

    meta: EpisodeMeta
    point_cloud: np.ndarray
    agent_pos: np.ndarray
    action: np.ndarray
    point_count: np.ndarray | None = None
    point_cloud_cam: np.ndarray | None = None
    ee_pose: np.ndarray | None = None
    cam_pose: np.ndarray | None = None
    gripper: np.ndarray | None = None
    timestamp_s: np.ndarray | None = None
    extras: dict[str, np.ndarray] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if not isinstance(self.point_cloud, np.ndarray) or self.point_cloud.ndim != 3:
            raise ValueError("Episode.point_cloud must be a (T, N, 6) array")
        T, N = self.point_cloud.shape[:2]
        if T == 0:
            raise ValueError("Episode has no frames")
        if self.point_count is None:
            self.point_count = np.full(T, N, dtype=np.int32)
        _check("point_cloud", self.point_cloud, (T, N, 6), np.float32, False)
        _check("point_count", self.point_count, (T,), np.int32, False)
        _check("point_cloud_cam", self.point_cloud_cam, (T, N, 6), np.float32, True)
        _check("agent_pos", self.agent_pos, (T, None), np.float32, False)
        _check("action", self.action, (T, None), np.float32, False)
        _check("ee_pose", self.ee_pose, (T, 7), np.float32, True)
        _check("cam_pose", self.cam_pose, (T, 7), np.float32, True)
        _check("gripper", self.gripper, (T,), np.float32, True)
        _check("timestamp_s", self.timestamp_s, (T,), np.float64, True)

    @property
    def length(self) -> int:
        return int(self.point_cloud.shape[0])

    @property
    def num_points(self) -> int:
        return int(self.point_cloud.shape[1])
