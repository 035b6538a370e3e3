"""A generation job: a parsed spec, its source episodes and their annotations, ready to fan out.

``load_job`` does every check that can fail on bad input before anything is generated or written.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
from pathlib import Path

import numpy as np
from pydantic import ValidationError

from schemas.annotation import Annotation, AnnotationSet, Box
from schemas.episode import Episode
from schemas.errors import InputError
from schemas.generation import AnnotationSource, GenerationSpec
from umigen.generation.annotate import annotation_from_spec
from umigen.generation.plan import frame_steps, robot_motions, source_steps
from umigen.generation.sources import ReadEpisodes, SourceEpisode, load_sources
from umigen.generation.synthesize import generate_variants
from umigen.generation.vao import View
from umigen.generation.variants import Variant, expand_variants, object_motions, object_offsets
from umigen.io.atomic import write_atomic
from umigen.io.yaml_model import read_yaml_model
from umigen.segmentation.auto import auto_annotation
from umigen.segmentation.gripper import gripper_box_from_views


@dataclasses.dataclass(frozen=True)
class GenerationJob:
    """Everything needed to generate: the spec, its hash, sources, annotations and variants."""

    spec: GenerationSpec
    spec_path: Path
    spec_hash: str
    sources: list[SourceEpisode]
    annotations: list[Annotation]
    variants: list[Variant]

    @property
    def num_episodes(self) -> int:
        return len(self.sources) * len(self.variants)

    def generate(self, source_index: int, variants: list[Variant] | None = None) -> list[Episode]:
        """Generated episodes of one source for ``variants`` (default: all of them); each carries the
        ``variant_hash`` of its source and placement as its ``spec_hash``."""
        variants = variants if variants is not None else self.variants
        hashes = {
            p: variant_hash(self.spec, len(self.sources), source_index, p, self.annotations[source_index])
            for p in {v.placement_id for v in variants}
        }
        return generate_variants(
            self.sources[source_index], self.annotations[source_index], variants, self.spec, hashes
        )


def variant_hash(
    spec: GenerationSpec, n_sources: int, source_index: int, placement_id: int, annotation: Annotation
) -> str:
    """Hash of what one source × placement's episodes depend on in the job: the spec less its other
    placements, its source list and the other sources' boxes, plus this source's annotation. So an
    episode's bytes do not change when another placement is edited (nor depend on what was cached)."""
    rest = spec.model_dump(mode="json", exclude={"placements", "source", "episodes", "objects"})
    boxes = [(o.name, o.role, o.boxes(n_sources)[source_index]) for o in spec.objects]
    mine = {
        name: p if isinstance(p, list) else p.model_dump(mode="json")
        for name, p in spec.placements[placement_id].items()
    }
    text = json.dumps([rest, boxes, mine, annotation.model_dump(mode="json")], sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def read_spec(path: Path) -> GenerationSpec:
    """Parse a YAML or JSON generation spec; errors name the file and the field."""
    return read_yaml_model(path, GenerationSpec, "spec")


def spec_hash(spec: GenerationSpec) -> str:
    return hashlib.sha256(spec.model_dump_json().encode()).hexdigest()[:16]


def load_job(
    spec_path: Path | str, spec: GenerationSpec | None = None, read_episodes: ReadEpisodes | None = None
) -> GenerationJob:
    """Parse and check a generation spec and everything it refers to (a Lance source is read with
    ``read_episodes``: ``storage.read_episodes``, or ``tasks.generate.load_job`` that passes it)."""
    spec_path = Path(spec_path)
    spec = spec or read_spec(spec_path)
    sources = load_sources(spec, spec_path, read_episodes)
    if not sources:
        raise InputError(spec_path, "source", "no source episodes selected")
    annotations = annotate_sources(spec, sources, spec_path)
    names = [o.name for o in annotations[0].objects]
    for ann in annotations[1:]:
        if [o.name for o in ann.objects] != names:
            raise InputError(
                spec_path, "annotation", f"episode {ann.episode_id} labels other objects than {names}"
            )
    for i, placement in enumerate(spec.placements):
        unknown = [n for n in placement if n not in names]
        if unknown:
            raise InputError(spec_path, f"placements.{i}", f"unknown object {unknown[0]!r} (known: {names})")
    job = GenerationJob(spec, spec_path, spec_hash(spec), sources, annotations, expand_variants(spec))
    _check_generable(job)
    _check_steps(job)
    return job


def annotate_sources(spec: GenerationSpec, sources: list[SourceEpisode], spec_path: Path) -> list[Annotation]:
    """One annotation per source (by hand, from a saved file, or automatic), with the gripper's
    camera-frame box where generation needs it (``with_gripper``)."""
    annotations = _annotations(spec, sources, spec_path)
    return [with_gripper(spec, s, a, spec_path) for s, a in zip(sources, annotations, strict=True)]


def with_gripper(spec: GenerationSpec, src: SourceEpisode, ann: Annotation, spec_path: Path) -> Annotation:
    """``ann`` holding the gripper's camera-frame box when ``rest: static`` meets a wrist camera (there the
    gripper's points stay fixed in the camera frame): the spec's ``gripper_box_cam``, else the
    annotation's, else found in the source (``umigen.segmentation.gripper``)."""
    if spec.rest != "static" or not src.wrist:
        return ann
    if spec.gripper_box_cam is not None:
        return ann.model_copy(update={"gripper_box_cam": Box.from_corners(spec.gripper_box_cam)})
    if ann.gripper_box_cam is not None:
        return ann
    ep = src.episode
    if src.T_base_cam is None:
        raise InputError(
            spec_path,
            "gripper_box_cam",
            f"rest: static with a wrist camera needs the gripper's points: give gripper_box_cam (camera "
            f"frame), or a source whose camera poses are known (episode {ep.meta.episode_id} has none)",
        )
    try:
        box = gripper_box_from_views(src.points_cam(), ep.point_count, src.T_base_cam, ep.gripper)
    except ValueError as err:
        raise InputError(
            spec_path,
            "gripper_box_cam",
            f"not given, and the gripper cannot be found in episode {ep.meta.episode_id}: {err}",
        ) from None
    return ann.model_copy(update={"gripper_box_cam": box})


def _annotations(spec: GenerationSpec, sources: list[SourceEpisode], spec_path: Path) -> list[Annotation]:
    src = spec.annotation
    if src is None:
        return [annotation_from_spec(spec, i, len(sources), s, spec_path) for i, s in enumerate(sources)]
    if src.file is None:  # auto: true (the spec gives exactly one of the two)
        return _auto_annotations(src, sources, spec_path)
    path = Path(src.file) if Path(src.file).is_absolute() else spec_path.parent / src.file
    return _saved_annotations(path, sources)


def _auto_annotations(
    src: AnnotationSource, sources: list[SourceEpisode], spec_path: Path
) -> list[Annotation]:
    out: list[Annotation] = []
    for s in sources:
        try:
            out.append(auto_annotation(s.episode, threshold_m=src.threshold_m, closed_when=src.closed_when))
        except ValueError as err:
            raise InputError(
                spec_path, "annotation.auto", f"episode {s.episode.meta.episode_id}: {err}"
            ) from None
    return out


def _saved_annotations(path: Path, sources: list[SourceEpisode]) -> list[Annotation]:
    saved = read_annotations(path)
    out: list[Annotation] = []
    for s in sources:
        ann = saved.for_episode(s.episode.meta.episode_id)
        if ann is None:
            raise InputError(path, "annotations", f"no annotation of episode {s.episode.meta.episode_id}")
        if ann.length != s.episode.length:
            raise InputError(
                path,
                "annotations",
                f"{ann.episode_id} is annotated for {ann.length} frames, has {s.episode.length}",
            )
        out.append(ann)
    return out


def read_annotations(path: Path) -> AnnotationSet:
    """Parse a saved annotation file; errors name the file and the field."""
    if not path.is_file():
        raise InputError(path, "<file>", "annotation file not found")
    try:
        return AnnotationSet.model_validate_json(path.read_text())
    except ValidationError as err:
        raise InputError.from_validation(path, err) from None


def write_annotations(path: Path, annotations: list[Annotation]) -> Path:
    """Save annotations as the editable JSON artefact, whole (``write_atomic``)."""
    return write_atomic(Path(path), AnnotationSet(annotations=annotations).model_dump_json(indent=2))


def _check_generable(job: GenerationJob) -> None:
    spec, path = job.spec, job.spec_path
    yawed = False
    for ann in job.annotations:
        for v in job.variants:
            try:
                offsets = object_offsets(spec, v, ann)
            except ValueError as err:
                raise InputError(path, f"placements.{v.placement_id}", str(err)) from None
            yawed |= any(abs(off[3]) > 0 for off in offsets.values())
    if yawed and spec.action.kind == "delta":
        raise InputError(
            path, "placements", "a yawed placement needs absolute actions (action.kind: absolute)"
        )
    if yawed and not all(s.oriented for s in job.sources):
        raise InputError(path, "placements", "a yawed placement needs source end-effector orientations")
    if spec.vao.enabled:
        for src in job.sources:
            View.of(spec, src, path)


def _check_steps(job: GenerationJob) -> None:
    """With ``max_step_m`` (any replan) or ``replan: stepwise-reach`` (default limit: each source's
    largest step), no generated frame may move the end-effector farther than the limit."""
    spec = job.spec
    if spec.max_step_m is None and spec.replan != "stepwise-reach":
        return
    for src, ann in zip(job.sources, job.annotations, strict=True):
        limit = spec.max_step_m if spec.max_step_m is not None else float(source_steps(src).max())
        for pid in range(len(spec.placements)):
            variants = [v for v in job.variants if v.placement_id == pid]
            object_motion = object_motions(ann, [object_offsets(spec, v, ann) for v in variants])
            steps = frame_steps(robot_motions(ann, src, object_motion, spec.replan), src)
            if steps.max() > limit + 1e-9:
                b, t = np.unravel_index(np.argmax(steps), steps.shape)
                k, stage = next((k, s) for k, s in enumerate(ann.stages) if s.start <= t < s.end)
                allowed = "max_step_m" if spec.max_step_m is not None else "the source's largest step"
                raise InputError(
                    job.spec_path,
                    f"placements.{pid}",
                    f"episode {src.episode.meta.episode_id}, perturbation {variants[b].perturbation_id}: "
                    f"stage {k} ({stage.kind}) moves the end-effector {steps[b, t] * 1000:.1f} mm into "
                    f"frame {t}, more than the {limit * 1000:.1f} mm allowed ({allowed})",
                )
