"""What the generator knows about a picture: a source's segment labels, a variant's moved points and
which of them VAO removed. The one module of ``umigen.viz`` that calls into ``umigen.generation``.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from umigen.generation.job import GenerationJob
from umigen.generation.segments import OBJECT, segment_labels
from umigen.generation.vao import View
from umigen.generation.variants import object_motion
from umigen.geometry import apply, invert, pose7_to_matrix
from umigen.viz.layers import Box3
from umigen.viz.palette import object_colour


def source_labels(job: GenerationJob, source_index: int) -> np.ndarray:
    """(T, N) int8 labels of the job's source episode for colouring: robot 0, static 1, object k 2 + k
    (an object at rest and after its release alike)."""
    ann = job.annotations[source_index]
    labels = segment_labels(ann, job.sources[source_index], job.spec.rest)
    k = len(ann.objects)
    return np.where(labels >= OBJECT, OBJECT + (labels - OBJECT) % k, labels).astype(np.int8)


def source_index(job: GenerationJob, episode_id: str) -> int:
    ids = [s.episode.meta.episode_id for s in job.sources]
    if episode_id not in ids:
        raise KeyError(f"episode {episode_id!r} is not a source of the spec (sources: {', '.join(ids)})")
    return ids.index(episode_id)


def object_boxes(
    job: GenerationJob, source_index: int, offsets: dict[str, list[float]] | None = None
) -> tuple[Box3, ...]:
    """The annotation's first-frame boxes, each moved by its placement offset when ``offsets`` are given."""
    out = []
    for k, obj in enumerate(job.annotations[source_index].objects):
        lo, hi = np.asarray(obj.box.min), np.asarray(obj.box.max)
        T = np.eye(4)
        if offsets and obj.name in offsets:
            dx, dy, dz, yaw = [*offsets[obj.name], 0.0, 0.0, 0.0, 0.0][:4]
            T = object_motion((dx, dy, dz, yaw), (lo + hi) / 2)
        out.append(Box3(lo, hi, object_colour(k), T))
    return tuple(out)


@dataclasses.dataclass(frozen=True)
class VariantPoints:
    """Every source point moved as one variant moves it, before VAO: ``xyz`` (T, N, 3) base frame in
    the source's point order, ``labels`` (T, N), ``real`` (T, N) bool (not padding), ``visible``
    (T, N) bool (kept by VAO's visibility test), ``T_base_cam`` (T, 4, 4) or None."""

    xyz: np.ndarray
    labels: np.ndarray
    real: np.ndarray
    visible: np.ndarray
    T_base_cam: np.ndarray | None


def variant_points(
    job: GenerationJob, source_index: int, placement_id: int, perturbation_id: int
) -> VariantPoints:
    """Regenerate one variant without VAO and without resampling (so each point keeps its source
    label), then mark the points VAO's camera test keeps at each frame."""
    variant = next(
        (v for v in job.variants if v.placement_id == placement_id and v.perturbation_id == perturbation_id),
        None,
    )
    if variant is None:
        raise KeyError(f"the spec has no placement {placement_id} perturbation {perturbation_id}")
    src = job.sources[source_index].episode
    vao = job.spec.vao
    unsampled = dataclasses.replace(
        job,
        spec=job.spec.model_copy(
            update={"vao": vao.model_copy(update={"enabled": False}), "points": src.num_points}
        ),
    )
    (moved,) = unsampled.generate(source_index, [variant])
    labels = source_labels(job, source_index)
    T, N = labels.shape
    real = np.arange(N)[None, :] < src.point_count[:, None]
    visible = real.copy()
    T_base_cam = pose7_to_matrix(moved.cam_pose.astype(np.float64)) if moved.cam_pose is not None else None
    if vao.enabled and T_base_cam is not None:
        view = View.of(job.spec, job.sources[source_index], job.spec_path)
        visible[:] = False
        T_cam_base = invert(T_base_cam)
        xyz = moved.point_cloud[..., :3].astype(np.float64)
        for t in range(T):
            m = int(src.point_count[t])
            (idx,) = view.sees(apply(T_cam_base[t], xyz[t, :m])[None], None)
            visible[t, idx] = True
    return VariantPoints(moved.point_cloud[..., :3], labels, real, visible, T_base_cam)
