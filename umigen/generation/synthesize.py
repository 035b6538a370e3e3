"""Generated episodes for a batch of variants of one source episode, vectorised over the batch.

``generate_variants`` follows the paper's steps (Synthetic Demonstration Generation, then VAO): each
object's configuration change ``Δs_0`` as a rigid motion (``variants.object_motions``); skill segments
moved with their objects and motion segments replanned to join them, the robot's motion
(``plan.robot_motions``); the segmented point clouds (``segments``), the proprioceptive state and the
arm's actions moved alike, the hand's commands copied; then, with VAO on, each frame cropped to what the
camera sees and sampled to N points (``vao``).

Everything that depends only on the source (segment labels, the fused scene) is computed once and
shared by every variant; per variant only rigid motions, a crop and a sample differ.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from schemas.annotation import Annotation
from schemas.arrays import F32Array, F64Array, FloatArray, IntArray
from schemas.episode import Episode, EpisodeMeta, Lineage
from schemas.generation import GenerationSpec
from schemas.transform import Transform
from umigen.generation.fused import fused_scene
from umigen.generation.plan import robot_motions
from umigen.generation.segments import move_points, release_frames, segment_labels, segment_motions
from umigen.generation.sources import SourceEpisode, Tracking
from umigen.generation.vao import Clouds, View, generated_camera_poses, vao_clouds, vao_intrinsics
from umigen.generation.variants import Offset, Variant, object_motions, object_offsets
from umigen.geometry import apply, matrix_to_pose7, matrix_to_rot6d, rot6d_to_matrix, rotate


def moved_vectors(
    vectors: FloatArray,
    robot_motion: F64Array,
    position: tuple[int, int],
    rotation6d: tuple[int, int] | None,
    as_point: bool,
) -> F64Array:
    """(B, T, D) copies of ``vectors`` (T, D) whose ``position`` dims (a point when ``as_point``, else a
    displacement) and ``rotation6d`` dims move with ``robot_motion`` (B, T, 4, 4)."""
    out = np.repeat(vectors[None].astype(np.float64), robot_motion.shape[0], axis=0)
    lo, hi = position
    move = apply if as_point else rotate
    out[..., lo:hi] = move(robot_motion, out[..., None, lo:hi])[..., 0, :]
    if rotation6d is not None:
        r0, r1 = rotation6d
        rotated = robot_motion[..., :3, :3] @ rot6d_to_matrix(out[..., r0:r1])
        out[..., r0:r1] = matrix_to_rot6d(rotated)
    return out


def generated_actions(
    src: SourceEpisode, ann: Annotation, robot_motion: F64Array, spec: GenerationSpec
) -> F64Array:
    """(B, T, A) for robot motions ``robot_motion`` (B, T, 4, 4): absolute targets move with the frame
    they lead to (``tracking: fitted``: plus the lead a lagging controller needs for the motion
    generation adds, ``lagged_lead``); delta xyz follow the new path."""
    action = src.episode.action
    lo, hi = spec.action.position
    if spec.action.kind == "absolute":
        nxt = np.minimum(np.arange(len(action)) + 1, len(action) - 1)
        out = moved_vectors(action, robot_motion[:, nxt], spec.action.position, spec.action.rotation6d, True)
        if spec.action.tracking == "fitted":
            out[..., lo:hi] += lagged_lead(src, robot_motion, Tracking.fit(src, spec.action.position))
        return out
    out = moved_vectors(action, robot_motion, spec.action.position, None, False)
    T_base_ee = robot_motion @ src.T_base_ee
    B = robot_motion.shape[0]
    for stage in ann.stages:
        if stage.kind == "motion":
            s, e = stage.start, stage.end
            before = T_base_ee[:, s - 1, None, :3, 3] if s else src.T_start[None, None, :3, 3]
            path = np.concatenate([np.broadcast_to(before, (B, 1, 3)), T_base_ee[:, s:e, :3, 3]], axis=1)
            out[:, s:e, lo:hi] = np.diff(path, axis=1)
    return out


def lagged_lead(src: SourceEpisode, robot_motion: F64Array, tracking: Tracking) -> F64Array:
    """(B, T, 3) what to add to the moved targets so a controller that tracks as ``tracking`` says
    follows the path of robot motions ``robot_motion`` (B, T, 4, 4). The path's shift from the source's,
    ``s(t)``, grows by ``ds(t) = s(t+1) - s(t)`` into each frame; by linearity the controller adds that
    step when commanded ``(ds(t) - momentum · ds(t-1)) / gain`` more than the source's target, and the
    moved targets hold ``ds(t)`` of it already."""
    p = src.T_base_ee[:, :3, 3]
    shift = (robot_motion @ src.T_base_ee)[..., :3, 3] - p
    ds = np.zeros_like(shift)
    ds[:, :-1] = shift[:, 1:] - shift[:, :-1]
    before = np.zeros_like(ds)
    before[:, 1:] = ds[:, :-1]
    return (ds - tracking.momentum * before) / tracking.gain - ds


def moved_clouds(src: SourceEpisode, labels: IntArray, segment_motion: F64Array, n: int) -> Clouds:
    """VAO off: every source point moved by its segment's motion ``segment_motion`` (B, T, S, 4, 4),
    farthest-point sampled to ``n`` when the source's clouds hold another number of points."""
    ep = src.episode
    B, T, N = segment_motion.shape[0], ep.length, ep.num_points
    rgb = ep.point_cloud[..., 3:]
    if n == N:
        # written in place, C order: each episode's cloud one block, which pickling, content hashing and
        # the Arrow conversion then read without copying
        points = np.empty((B, T, N, 6), dtype=np.float32)
        points[..., 3:] = rgb
        move_points(ep.point_cloud[..., :3], labels, segment_motion, out=points[..., :3])
        return Clouds(points, np.broadcast_to(ep.point_count, (B, T)).astype(np.int32))
    points_base = move_points(ep.point_cloud[..., :3], labels, segment_motion)
    clouds = Clouds.zeros(B, T, n)
    for b in range(B):
        for t in range(T):
            clouds.sample(b, t, points_base[b, t], rgb[t], np.arange(int(ep.point_count[t])))
    return clouds


@dataclasses.dataclass(frozen=True)
class GeneratedArrays:
    """The arrays of B generated episodes: ``clouds``, ``state`` (B, T, S), ``action`` (B, T, A),
    ``ee_pose`` (B, T, 7) float32 (None: the source's orientations are placeholders) and ``T_base_cam``
    (B, T, 4, 4) (None: the camera's pose is unknown)."""

    clouds: Clouds
    state: F64Array
    action: F64Array
    ee_pose: F32Array | None
    T_base_cam: F64Array | None

    def episode(self, b: int, meta: EpisodeMeta, source: Episode) -> Episode:
        """Episode ``b`` of the batch, with ``meta``; gripper and timestamps are the ``source``'s."""
        T_base_cam = self.T_base_cam[b] if self.T_base_cam is not None else None
        return Episode(
            meta=meta,
            point_cloud=self.clouds.points[b],
            point_count=self.clouds.counts[b].astype(np.int32),
            point_cloud_cam=self.clouds.seen_from(b, T_base_cam) if T_base_cam is not None else None,
            agent_pos=self.state[b].astype(np.float32),
            action=self.action[b].astype(np.float32),
            ee_pose=self.ee_pose[b] if self.ee_pose is not None else None,
            cam_pose=matrix_to_pose7(T_base_cam).astype(np.float32) if T_base_cam is not None else None,
            gripper=source.gripper,
            timestamp_s=source.timestamp_s,
        )


def generated_episode_id(spec_name: str, source_id: str, placement_id: int, perturbation_id: int) -> str:
    """The id of the episode spec ``spec_name`` generates from source episode ``source_id``."""
    return f"{spec_name}-{source_id}-p{placement_id:03d}-q{perturbation_id}"


def generated_meta(
    spec: GenerationSpec, source: Episode, variant: Variant, offsets: dict[str, Offset], spec_hash: str | None
) -> EpisodeMeta:
    """The meta of ``source``'s episode generated for ``variant`` (its objects moved by ``offsets``)."""
    return EpisodeMeta(
        episode_id=generated_episode_id(
            spec.name, source.meta.episode_id, variant.placement_id, variant.perturbation_id
        ),
        task=source.meta.task,
        embodiment=source.meta.embodiment,
        source=source.meta.source,
        lineage=Lineage(
            source_episode_id=source.meta.episode_id,
            placement_id=variant.placement_id,
            perturbation_id=variant.perturbation_id,
            generated=True,
            vao=spec.vao.enabled,
        ),
        intrinsics=vao_intrinsics(spec, source),
        T_ee_cam=_ee_cam(spec, source.meta.T_ee_cam),
        spec_hash=spec_hash,
        spec_name=spec.name,
        placement={k: list(val) for k, val in offsets.items()},
    )


def _ee_cam(spec: GenerationSpec, fallback: Transform | None) -> Transform | None:
    camera = spec.vao.camera
    return camera.T_ee_cam if camera is not None and camera.T_ee_cam is not None else fallback


def generate_variants(
    src: SourceEpisode,
    ann: Annotation,
    variants: list[Variant],
    spec: GenerationSpec,
    spec_hashes: dict[int, str] | None = None,
) -> list[Episode]:
    """One generated episode per variant of ``src`` (all of the same source episode), by the module
    docstring's steps; ``spec_hashes``: placement id → the ``spec_hash`` its episodes carry."""
    ep = src.episode
    view = View.of(spec, src) if spec.vao.enabled else None
    offsets = [object_offsets(spec, v, ann) for v in variants]
    object_motion = object_motions(ann, offsets)
    robot_motion = robot_motions(ann, src, object_motion, spec.replan)
    labels = segment_labels(ann, src, spec.rest)
    releases = release_frames(ann, spec.rest)
    segment_motion = segment_motions(robot_motion, list(object_motion.values()), releases)
    state = moved_vectors(ep.agent_pos, robot_motion, spec.state.position, spec.state.rotation6d, True)
    action = generated_actions(src, ann, robot_motion, spec)
    T_base_ee = robot_motion @ src.T_base_ee
    T_base_cam = (
        None if src.T_base_cam is None else generated_camera_poses(src.T_base_cam, src.wrist, robot_motion)
    )
    if view is not None and T_base_cam is not None:  # View.of refused an unknown camera pose
        fused = fused_scene(ann, src, labels, spec.rest) if spec.vao.fill == "fused" else None
        clouds = vao_clouds(view, src, labels, segment_motion, T_base_cam, fused, spec.points)
    else:
        clouds = moved_clouds(src, labels, segment_motion, spec.points)
    arrays = GeneratedArrays(
        clouds,
        state,
        action,
        matrix_to_pose7(T_base_ee).astype(np.float32) if src.oriented else None,
        T_base_cam,
    )
    hashes = spec_hashes or {}
    return [
        arrays.episode(b, generated_meta(spec, ep, v, offsets[b], hashes.get(v.placement_id)), ep)
        for b, v in enumerate(variants)
    ]
