"""Generated episodes for a batch of variants of one source episode, vectorised over the batch.

Everything that depends only on the source (segment labels, the fused scene, FPS orderings) is
computed once and shared by every variant; per variant only rigid motions, a crop and a sample differ.
"""

from __future__ import annotations

import functools
import operator

import numpy as np

from schemas.annotation import Annotation
from schemas.camera import Intrinsics
from schemas.episode import Episode, EpisodeMeta, Lineage
from schemas.generation import GenerationSpec
from schemas.transform import Transform
from umigen.generation.fused import fused_scene
from umigen.generation.plan import robot_motions
from umigen.generation.segments import (
    ROBOT,
    carries,
    num_segments,
    released,
    resting,
    segment_labels,
)
from umigen.generation.sources import SourceEpisode, Tracking
from umigen.generation.vao import Surfels, visible_subsets
from umigen.generation.variants import Variant, object_motions, object_offsets
from umigen.geometry import (
    apply,
    farthest_point_indices,
    invert,
    matrix_to_pose7,
    matrix_to_rot6d,
    rot6d_to_matrix,
    voxel_downsample_indices,
)


def segment_motions(R: np.ndarray, X: list[np.ndarray], releases: list[int | None]) -> np.ndarray:
    """(B, T, S, 4, 4): per frame, the motion of each segment (``umigen.generation.segments``): ROBOT
    ``R`` (B, T, 4, 4), STATIC none, object ``k`` at rest ``X[k]`` (B, 4, 4), object ``k`` set down the
    robot's motion at its release frame ``releases[k]`` (None: never set down)."""
    B, T = R.shape[:2]
    K = len(X)
    M = np.broadcast_to(np.eye(4), (B, T, num_segments(K), 4, 4)).copy()
    M[:, :, ROBOT] = R
    for k, Xk in enumerate(X):
        M[:, :, resting(k)] = Xk[:, None]
        if releases[k] is not None:
            M[:, :, released(k, K)] = R[:, releases[k], None]
    return M


def move_points(xyz: np.ndarray, labels: np.ndarray, M: np.ndarray) -> np.ndarray:
    """(B, T, N, 3) float64: each point of ``xyz`` (T, N, 3) moved by ``M[b, t, labels[t, n]]``."""
    B, T = M.shape[:2]
    p = xyz.astype(np.float64)
    if np.allclose(M[..., :3, :3], np.eye(3), atol=0.0, rtol=0.0):
        t_idx = np.arange(T)[:, None]
        return p[None] + M[..., :3, 3][:, t_idx, labels]
    out = np.empty((B, *xyz.shape))
    for s in range(M.shape[2]):
        tt, nn = np.nonzero(labels == s)
        if tt.size:
            Ms = M[:, tt, s]
            out[:, tt, nn] = np.einsum("bmij,mj->bmi", Ms[..., :3, :3], p[tt, nn]) + Ms[..., :3, 3]
    return out


def _transform_vectors(
    vec: np.ndarray, R: np.ndarray, pos: tuple[int, int], rot6d: tuple[int, int] | None, as_point: bool
) -> np.ndarray:
    """(B, T, D) copies of ``vec`` (T, D) with the position dims moved by ``R`` (B, T, 4, 4)."""
    out = np.repeat(vec[None].astype(np.float64), R.shape[0], axis=0)
    lo, hi = pos
    out[..., lo:hi] = np.einsum("btij,btj->bti", R[..., :3, :3], out[..., lo:hi])
    if as_point:
        out[..., lo:hi] += R[..., :3, 3]
    if rot6d is not None:
        r0, r1 = rot6d
        rotated = R[..., :3, :3] @ rot6d_to_matrix(out[..., r0:r1])
        out[..., r0:r1] = matrix_to_rot6d(rotated)
    return out


def generated_actions(src: SourceEpisode, ann: Annotation, R: np.ndarray, spec: GenerationSpec) -> np.ndarray:
    """(B, T, A): absolute targets move with the frame they lead to (``tracking: fitted``: plus the lead
    a lagging controller needs for the motion generation adds, ``lagged_lead``); delta xyz follow the
    new path."""
    action = src.episode.action
    if spec.action.kind == "absolute":
        nxt = np.minimum(np.arange(len(action)) + 1, len(action) - 1)
        out = _transform_vectors(action, R[:, nxt], spec.action.position, spec.action.rotation6d, True)
        if spec.action.tracking == "fitted":
            lo, hi = spec.action.position
            out[..., lo:hi] += lagged_lead(src, R, Tracking.fit(src, spec.action.position))
        return out
    out = _transform_vectors(action, R, spec.action.position, None, False)
    new_ee = (R @ src.T_base_ee)[..., :3, 3]
    lo, hi = spec.action.position
    for stage in ann.stages:
        if stage.kind == "motion":
            s, e = stage.start, stage.end
            before = (
                (R[:, s - 1] @ src.T_base_ee[s - 1])[:, None, :3, 3] if s else src.T_pre[None, None, :3, 3]
            )
            path = np.concatenate([np.broadcast_to(before, (R.shape[0], 1, 3)), new_ee[:, s:e]], axis=1)
            out[:, s:e, lo:hi] = np.diff(path, axis=1)
    return out


def lagged_lead(src: SourceEpisode, R: np.ndarray, tracking: Tracking) -> np.ndarray:
    """(B, T, 3) what to add to the moved targets so a controller that tracks as ``tracking`` says
    follows the generated path. The path's shift from the source's, ``s(t)``, grows by ``ds(t) = s(t+1) -
    s(t)`` into each frame; by linearity the controller adds that step when commanded ``(ds(t) -
    momentum · ds(t-1)) / gain`` more than the source's target, and the moved targets hold ``ds(t)`` of it
    already."""
    p = src.T_base_ee[:, :3, 3]
    shift = (R @ src.T_base_ee)[..., :3, 3] - p
    ds = np.zeros_like(shift)
    ds[:, :-1] = shift[:, 1:] - shift[:, :-1]
    before = np.zeros_like(ds)
    before[:, 1:] = ds[:, :-1]
    return (ds - tracking.momentum * before) / tracking.gain - ds


def camera_poses(src: SourceEpisode, R: np.ndarray, spec: GenerationSpec) -> np.ndarray | None:
    """(B, T, 4, 4) ``T'_base_cam`` of every generated frame, or None when unknown: a fixed camera stays;
    a wrist camera rides with the end-effector, ``R_t @ T_base_cam(t)``."""
    if src.T_base_cam is None:
        return None
    if not src.wrist:
        return np.broadcast_to(src.T_base_cam, R.shape)
    return R @ src.T_base_cam


def generated_episode_id(spec_name: str, source_id: str, placement_id: int, perturbation_id: int) -> str:
    """The id of the episode spec ``spec_name`` generates from source episode ``source_id``."""
    return f"{spec_name}-{source_id}-p{placement_id:03d}-q{perturbation_id}"


def generate_variants(
    src: SourceEpisode,
    ann: Annotation,
    variants: list[Variant],
    spec: GenerationSpec,
    spec_hashes: dict[int, str] | None = None,
) -> list[Episode]:
    """One generated episode per variant of ``src`` (all of the same source episode); ``spec_hashes``:
    placement id → the ``spec_hash`` its episodes carry."""
    ep = src.episode
    intrinsics = spec.vao.intrinsics or ep.meta.intrinsics
    T, N = ep.length, ep.num_points
    offsets = [object_offsets(spec, v, ann) for v in variants]
    X = object_motions(ann, offsets)
    R = robot_motions(ann, src, X, spec.replan)
    held = carries(ann, spec.rest)
    releases = [
        held[o.name].end if o.name in held and held[o.name].released_within(T) else None for o in ann.objects
    ]
    M = segment_motions(R, list(X.values()), releases)
    labels = segment_labels(ann, src, spec.rest)
    rgb = ep.point_cloud[..., 3:]
    state = _transform_vectors(ep.agent_pos, R, spec.state.position, spec.state.rotation6d, True)
    action = generated_actions(src, ann, R, spec)
    T_cam = camera_poses(src, R, spec)
    ee = matrix_to_pose7(R @ src.T_base_ee).astype(np.float32) if src.oriented else None
    vao = spec.vao.enabled
    if vao:
        clouds, counts = _vao_clouds(src, ann, labels, M, T_cam, spec, intrinsics)
    elif spec.points != N:
        xyz = move_points(ep.point_cloud[..., :3], labels, M)
        clouds, counts = _resampled(xyz, rgb, ep.point_count, spec.points)
    else:
        xyz = move_points(ep.point_cloud[..., :3], labels, M)
        clouds = np.concatenate([xyz, np.broadcast_to(rgb, (*xyz.shape[:3], 3))], axis=-1)
        # C order: each episode's cloud one block (move_points leaves the variant axis innermost), which
        # pickling, content hashing and the Arrow conversion then read without copying.
        clouds = clouds.astype(np.float32, order="C")
        counts = np.broadcast_to(ep.point_count, (len(variants), T)).copy()
    out = []
    for b, v in enumerate(variants):
        cloud_cam = None
        if T_cam is not None:
            cloud_cam = clouds[b].copy()
            cloud_cam[..., :3] = apply(invert(T_cam[b]), clouds[b, ..., :3])
            pad = np.arange(clouds.shape[2])[None, :] >= counts[b][:, None]
            cloud_cam[pad] = 0.0
        meta = EpisodeMeta(
            episode_id=generated_episode_id(spec.name, ep.meta.episode_id, v.placement_id, v.perturbation_id),
            task=ep.meta.task,
            embodiment=ep.meta.embodiment,
            source=ep.meta.source,
            lineage=Lineage(
                source_episode_id=ep.meta.episode_id,
                placement_id=v.placement_id,
                perturbation_id=v.perturbation_id,
                generated=True,
                vao=vao,
            ),
            intrinsics=intrinsics or ep.meta.intrinsics,
            T_ee_cam=_ee_cam(spec, ep.meta.T_ee_cam),
            spec_hash=(spec_hashes or {}).get(v.placement_id),
            spec_name=spec.name,
            placement={k: list(val) for k, val in offsets[b].items()},
        )
        out.append(
            Episode(
                meta=meta,
                point_cloud=clouds[b],
                point_count=counts[b].astype(np.int32),
                point_cloud_cam=cloud_cam,
                agent_pos=state[b].astype(np.float32),
                action=action[b].astype(np.float32),
                ee_pose=ee[b] if ee is not None else None,
                cam_pose=matrix_to_pose7(T_cam[b]).astype(np.float32) if T_cam is not None else None,
                gripper=ep.gripper,
                timestamp_s=ep.timestamp_s,
            )
        )
    return out


def _ee_cam(spec: GenerationSpec, fallback: Transform | None) -> Transform | None:
    cam = spec.vao.camera
    return cam.T_ee_cam if cam is not None and cam.T_ee_cam is not None else fallback


def _resampled(xyz: np.ndarray, rgb: np.ndarray, counts: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
    B, T = xyz.shape[:2]
    clouds = np.zeros((B, T, n, 6), dtype=np.float32)
    out_counts = np.zeros((B, T), dtype=np.int32)
    for b in range(B):
        for t in range(T):
            m = int(counts[t])
            idx = farthest_point_indices(xyz[b, t, :m], n)
            clouds[b, t, : len(idx), :3] = xyz[b, t, idx]
            clouds[b, t, : len(idx), 3:] = rgb[t, idx]
            out_counts[b, t] = len(idx)
    return clouds, out_counts


def _vao_clouds(
    src: SourceEpisode,
    ann: Annotation,
    labels: np.ndarray,
    M: np.ndarray,
    T_cam: np.ndarray | None,
    spec: GenerationSpec,
    intrinsics: Intrinsics | None,
) -> tuple[np.ndarray, np.ndarray]:
    """(B, T, n, 6) visible clouds and (B, T) kept counts."""
    vao, n, ep = spec.vao, spec.points, src.episode
    if T_cam is None:
        raise ValueError(
            "vao: the camera pose is unknown: give vao.camera.T_ee_cam and a source with ee_pose"
        )
    if intrinsics is None:
        raise ValueError("vao.intrinsics: required (neither the spec nor the source episode gives them)")
    B, T = M.shape[:2]
    fused = fused_scene(ann, src, labels, spec.rest) if vao.fill == "fused" else None
    zbuffer = vao.occlusion == "zbuffer"
    clouds = np.zeros((B, T, n, 6), dtype=np.float32)
    counts = np.zeros((B, T), dtype=np.int32)
    T_cam_base = invert(T_cam)
    for t in range(T):
        m = int(ep.point_count[t])
        keep = np.arange(m)
        if vao.sampler == "voxel":
            keep = voxel_downsample_indices(ep.point_cloud[t, :m, :3], vao.voxel_m)
        xyz = ep.point_cloud[t, keep, :3]
        moved = [move_points(xyz[None], labels[t, keep][None], M[:, t, None])[:, 0]]
        colours = [ep.point_cloud[t, keep, 3:]]
        surfels = [Surfels.of(xyz)] if zbuffer else []
        for part_xyz, part_rgb, part_surfels in fused.at(t, M[:, t]) if fused is not None else []:
            moved.append(part_xyz)
            colours.append(part_rgb)
            surfels.append(part_surfels)
        moved, col = np.concatenate(moved, axis=1), np.concatenate(colours)
        subsets = visible_subsets(
            apply(T_cam_base[:, t], moved),
            intrinsics,
            vao.depth_range_m,
            vao.occlusion,
            functools.reduce(operator.add, surfels) if surfels else None,
            vao.zbuffer_cell_px,
            vao.zbuffer_margin_m,
        )
        for b, vis in enumerate(subsets):
            idx = vis[farthest_point_indices(moved[b, vis], n)]
            clouds[b, t, : len(idx), :3] = moved[b, idx]
            clouds[b, t, : len(idx), 3:] = col[idx]
            counts[b, t] = len(idx)
    return clouds, counts
