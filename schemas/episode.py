"""An episode: per-frame arrays in the dataset contract (DESIGN.md §6) and its metadata.

Shapes (T frames, N points per frame):

- ``point_cloud``      (T, N, 6) float32: xyz in the base frame + rgb 0–255
- ``point_cloud_cam``  (T, N, 6) float32 or None: the same points in the camera frame
- ``point_count``      (T,) int32: how many leading points of each frame are real (the rest
  is padding; not given: every point real)
- ``agent_pos``        (T, S) float32: proprioceptive state as the source defines it
- ``action``           (T, A) float32: action as the source defines it
- ``ee_pose``          (T, 7) float32 or None: ``T_base_ee`` as xyz + qxyzw
- ``cam_pose``         (T, 7) float32 or None: ``T_base_cam`` as xyz + qxyzw
- ``gripper``          (T,) float32 or None: opening in metres, or the source's gripper signal
- ``timestamp_s``      (T,) float64 or None: seconds since the recording started
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, cast

import numpy as np
from numpy.typing import NDArray
from pydantic import BaseModel, ConfigDict, Field

from schemas.arrays import F32Array, F64Array, I32Array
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


def _as_array(value: object) -> NDArray[Any] | None:
    return cast("NDArray[Any]", value) if isinstance(value, np.ndarray) else None


def _check(
    name: str, value: object, shape: tuple[int | None, ...], dtype: type[np.generic], optional: bool
) -> None:
    if value is None:
        if not optional:
            raise ValueError(f"Episode.{name} is required")
        return
    array = _as_array(value)
    if array is None or array.dtype != dtype:
        got: object = getattr(value, "dtype", type(value).__name__)
        raise ValueError(f"Episode.{name} must be a {np.dtype(dtype).name} array, got {got}")
    fits = array.ndim == len(shape) and all(
        s is None or s == v for s, v in zip(shape, array.shape, strict=False)
    )
    if not fits:
        raise ValueError(f"Episode.{name} has shape {array.shape}, expected {shape}")


@dataclass
class Episode:
    """Per-frame arrays of one episode plus its metadata; shapes and dtypes are checked on construction
    (the annotations say what the check enforces)."""

    meta: EpisodeMeta
    point_cloud: F32Array
    agent_pos: F32Array
    action: F32Array
    point_count: I32Array = field(default_factory=lambda: np.empty(0, np.int32))  # empty: every point real
    point_cloud_cam: F32Array | None = None
    ee_pose: F32Array | None = None
    cam_pose: F32Array | None = None
    gripper: F32Array | None = None
    timestamp_s: F64Array | None = None
    extras: dict[str, NDArray[Any]] = field(default_factory=dict[str, "NDArray[Any]"])

    def __post_init__(self) -> None:
        if not isinstance(cast(object, self.point_cloud), np.ndarray) or self.point_cloud.ndim != 3:
            raise ValueError("Episode.point_cloud must be a (T, N, 6) array")
        T, N = self.point_cloud.shape[:2]
        if T == 0:
            raise ValueError("Episode has no frames")
        if not isinstance(cast(object, self.point_count), np.ndarray) or self.point_count.size == 0:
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
