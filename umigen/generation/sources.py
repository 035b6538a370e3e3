"""Source episodes for generation, with the end-effector trajectory each stage transform acts on."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np

from schemas.episode import Episode
from schemas.errors import InputError
from schemas.generation import GenerationSpec
from umigen.geometry import pose7_to_matrix, rot6d_to_matrix


@dataclasses.dataclass(frozen=True)
class SourceEpisode:
    """``T_base_ee`` (T, 4, 4) of the source and ``T_pre`` (4, 4), the pose before its first frame.

    ``oriented`` says whether the rotations are real (ee_pose or rot6d state) or identity placeholders
    (a position-only source such as DemoGen's zarr).
    """

    episode: Episode
    T_base_ee: np.ndarray
    T_pre: np.ndarray
    oriented: bool


def source_episode(ep: Episode, spec: GenerationSpec) -> SourceEpisode:
    lo, hi = spec.state.position
    if ep.agent_pos.shape[1] < hi or ep.action.shape[1] < spec.action.position[1]:
        raise InputError(spec.source.uri, "state.position", f"episode {ep.meta.episode_id} has too few dims")
    T = ep.length
    if ep.ee_pose is not None:
        T_ee, oriented = pose7_to_matrix(ep.ee_pose), True
    else:
        T_ee = np.broadcast_to(np.eye(4), (T, 4, 4)).copy()
        T_ee[:, :3, 3] = ep.agent_pos[:, lo:hi]
        oriented = spec.state.rotation6d is not None
        if oriented:
            r0, r1 = spec.state.rotation6d
            T_ee[:, :3, :3] = rot6d_to_matrix(ep.agent_pos[:, r0:r1])
    T_pre = T_ee[0].copy()
    if spec.action.kind == "delta":
        a0, a1 = spec.action.position
        T_pre[:3, 3] = (ep.agent_pos[0, lo:hi] - ep.action[0, a0:a1]).astype(np.float32)
    return SourceEpisode(ep, T_ee, T_pre, oriented)


def resolve_uri(uri: str, spec_path: Path | str) -> str:
    """A relative local path is taken relative to the spec's folder; URLs and absolute paths as given."""
    if "://" in uri or Path(uri).is_absolute():
        return uri
    return str(Path(spec_path).parent / uri)


def load_sources(spec: GenerationSpec, spec_path: Path | str) -> list[SourceEpisode]:
    """The spec's source episodes (zarr indices via ``episodes``, Lance ids via ``source.episodes``)."""
    uri = resolve_uri(spec.source.uri, spec_path)
    if spec.source.format == "dp3-zarr":
        from umigen.io.dp3_zarr import read_dp3_zarr

        eps = read_dp3_zarr(Path(uri), spec.episodes)
    else:
        from storage import read_episodes

        try:
            eps = read_episodes(uri, spec.source.episodes)
        except (FileNotFoundError, KeyError) as err:
            raise InputError(spec_path, "source", str(err).strip("'\"")) from None
        if spec.episodes is not None:
            if any(not 0 <= i < len(eps) for i in spec.episodes):
                raise InputError(spec_path, "episodes", f"indices must lie in 0..{len(eps) - 1}")
            eps = [eps[i] for i in spec.episodes]
    return [source_episode(ep, spec) for ep in eps]
