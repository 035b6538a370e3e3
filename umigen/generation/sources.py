"""Source episodes for generation, with the end-effector trajectory each stage transform acts on."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np

from schemas.arrays import F64Array, FloatArray
from schemas.episode import Episode
from schemas.errors import InputError
from schemas.generation import GenerationSpec
from umigen.geometry import apply, invert, pose7_to_matrix, rot6d_to_matrix


@dataclasses.dataclass(frozen=True)
class SourceEpisode:
    """``T_base_ee`` (T, 4, 4) of the source and ``T_pre`` (4, 4), the pose before its first frame:
    known from a delta action (``agent_pos[0] - action[0]``), None for absolute actions, whose first
    frame is the start pose itself.

    ``oriented`` says whether the rotations are real (ee_pose or rot6d state) or identity placeholders
    (a position-only source such as DemoGen's zarr). ``T_base_cam`` (T, 4, 4) is the camera's pose at
    each source frame when known (``camera_poses``), and ``wrist`` whether the camera rides on the
    end-effector.
    """

    episode: Episode
    T_base_ee: F64Array
    T_pre: F64Array | None
    oriented: bool
    T_base_cam: F64Array | None = None
    wrist: bool = False

    @property
    def T_start(self) -> F64Array:
        """(4, 4) the pose the episode starts from: ``T_pre``, else (absolute actions) frame 0 itself."""
        return self.T_base_ee[0] if self.T_pre is None else self.T_pre

    def points_cam(self) -> FloatArray:
        """(T, N, 3) the source's points in its camera frame (``point_cloud_cam``, else the base-frame
        cloud seen from ``T_base_cam``)."""
        ep = self.episode
        if ep.point_cloud_cam is not None:
            return ep.point_cloud_cam[..., :3]
        if self.T_base_cam is None:
            raise ValueError(f"episode {ep.meta.episode_id}: the camera pose is unknown")
        return apply(invert(self.T_base_cam), ep.point_cloud[..., :3].astype(np.float64))


def camera_poses(
    ep: Episode, spec: GenerationSpec, T_base_ee: F64Array, oriented: bool
) -> tuple[F64Array | None, bool]:
    """``(T_base_cam (T, 4, 4) or None, wrist)``: a fixed camera's ``vao.camera.T_base_cam``; a wrist
    camera's ``T_base_ee @ T_ee_cam`` (the spec's ``T_ee_cam``, else the episode's) when the source's
    orientations are real, else the episode's recorded ``cam_pose``."""
    camera = spec.vao.camera
    if camera is not None and camera.T_base_cam is not None and camera.mount == "fixed":
        return np.broadcast_to(camera.T_base_cam.as_array(), T_base_ee.shape).copy(), False
    T_ee_cam = camera.T_ee_cam if camera is not None and camera.T_ee_cam is not None else ep.meta.T_ee_cam
    if T_ee_cam is not None and oriented:
        return T_base_ee @ T_ee_cam.as_array(), True
    if ep.cam_pose is not None:
        return pose7_to_matrix(ep.cam_pose), True
    return None, camera is not None and camera.mount == "wrist"


def _check_dims(ep: Episode, spec: GenerationSpec, spec_path: Path | str) -> None:
    """Every dims range of the spec lies within its vector (``agent_pos`` / ``action``) of ``ep``."""
    for vector, values, dims in (("state", ep.agent_pos, spec.state), ("action", ep.action, spec.action)):
        for field in ("position", "rotation6d"):
            span = getattr(dims, field)
            if span is not None and span[1] > values.shape[1]:
                what = f"episode {ep.meta.episode_id}'s {values.shape[1]} {vector} dims"
                raise InputError(spec_path, f"{vector}.{field}", f"dims {list(span)} exceed {what}")


def source_episode(ep: Episode, spec: GenerationSpec, spec_path: Path | str = "<spec>") -> SourceEpisode:
    """``ep`` with its end-effector trajectory, per ``spec``'s state / action dims (checked)."""
    _check_dims(ep, spec, spec_path)
    lo, hi = spec.state.position
    T = ep.length
    if ep.ee_pose is not None:
        T_ee, oriented = pose7_to_matrix(ep.ee_pose), True
    else:
        T_ee = np.broadcast_to(np.eye(4), (T, 4, 4)).copy()
        T_ee[:, :3, 3] = ep.agent_pos[:, lo:hi]
        rotation6d = spec.state.rotation6d
        oriented = rotation6d is not None
        if rotation6d is not None:
            r0, r1 = rotation6d
            T_ee[:, :3, :3] = rot6d_to_matrix(ep.agent_pos[:, r0:r1])
    T_pre = None
    if spec.action.kind == "delta":
        a0, a1 = spec.action.position
        T_pre = T_ee[0].copy()
        T_pre[:3, 3] = (ep.agent_pos[0, lo:hi] - ep.action[0, a0:a1]).astype(np.float32)
    T_base_cam, wrist = camera_poses(ep, spec, T_ee, oriented)
    return SourceEpisode(ep, T_ee, T_pre, oriented, T_base_cam, wrist)


@dataclasses.dataclass(frozen=True)
class Tracking:
    """How the source's end-effector follows its absolute targets ``c``, fitted over the episode as a
    damped second-order lag: its step into frame ``t + 1``, ``v(t) = p(t+1) - p(t)``, is
    ``momentum · v(t-1) + gain · (c(t) - p(t))`` (least squares). A robot that reaches each target has
    momentum 0 and gain 1 (``EXACT``); a controller that lags has less gain, and momentum."""

    momentum: float
    gain: float

    @classmethod
    def fit(cls, src: SourceEpisode, position: tuple[int, int]) -> Tracking:
        """Fitted on ``src``'s positions and targets ``action[:, position]``; ``EXACT`` when the targets
        are the positions themselves or the fit is not a stable lag."""
        p = src.T_base_ee[:, :3, 3]
        c = src.episode.action[:, position[0] : position[1]].astype(np.float64)
        v = np.diff(p, axis=0)
        if len(v) < 3 or float(np.abs(c[1:-1] - p[1:-1]).max()) <= 1e-9:
            return EXACT
        X = np.stack([v[:-1].reshape(-1), (c[1:-1] - p[1:-1]).reshape(-1)], axis=1)
        (momentum, gain), *_ = np.linalg.lstsq(X, v[1:].reshape(-1), rcond=None)
        if not (0.0 <= momentum < 1.0 and MIN_TRACKING_GAIN <= gain <= 1.0):
            return EXACT
        return cls(float(momentum), float(gain))


EXACT = Tracking(0.0, 1.0)
MIN_TRACKING_GAIN = 0.02


def resolve_uri(uri: str, spec_path: Path | str) -> str:
    """A relative local path is taken relative to the spec's folder; URLs and absolute paths as given."""
    if "://" in uri or Path(uri).is_absolute():
        return uri
    return str(Path(spec_path).parent / uri)


ReadEpisodes = Callable[[str, Sequence[str] | None], list[Episode]]
"""Episodes of a dataset URI (all, or those ids): ``storage.read_episodes``, given by the caller
(``umigen`` does not import ``storage``; DESIGN.md's layering)."""


def load_sources(
    spec: GenerationSpec, spec_path: Path | str, read_episodes: ReadEpisodes | None = None
) -> list[SourceEpisode]:
    """The spec's source episodes (zarr indices via ``episodes``, Lance ids via ``source.episodes``,
    read with ``read_episodes``)."""
    uri = resolve_uri(spec.source.uri, spec_path)
    if spec.source.format == "dp3-zarr":
        from umigen.io.dp3_zarr import read_dp3_zarr

        eps = read_dp3_zarr(Path(uri), spec.episodes)
    else:
        if read_episodes is None:
            raise ValueError(f"{spec_path}: a Lance source needs read_episodes (storage.read_episodes)")
        try:
            eps = read_episodes(uri, spec.source.episodes)
        except FileNotFoundError as err:
            raise InputError(spec_path, "source.uri", str(err)) from None
        except KeyError as err:
            raise InputError(spec_path, "source.episodes", str(err.args[0])) from None
        if spec.episodes is not None:
            if any(not 0 <= i < len(eps) for i in spec.episodes):
                raise InputError(spec_path, "episodes", f"indices must lie in 0..{len(eps) - 1}")
            eps = [eps[i] for i in spec.episodes]
    return [source_episode(ep, spec, spec_path) for ep in eps]
