"""The annotation of each source episode from a generation spec's hand-given stages and boxes."""

from __future__ import annotations

from pathlib import Path

from pydantic import ValidationError

from schemas.annotation import Annotation, Box, ObjectLabel, Stage
from schemas.errors import InputError
from schemas.generation import GenerationSpec
from umigen.generation.sources import SourceEpisode
from umigen.segmentation.auto import gripper_events
from umigen.segmentation.boxes import in_box


def annotation_from_spec(
    spec: GenerationSpec, index: int, n_sources: int, src: SourceEpisode, spec_path: Path | str
) -> Annotation:
    """Stages and first-frame boxes of source ``index`` of ``n_sources``, checked."""
    ep = src.episode
    T = ep.length
    stages, start = [], 0
    for i, st in enumerate(spec.stages):
        end = st.until if st.until is not None else T
        if end > T:
            raise InputError(
                spec_path, f"stages.{i}.until", f"{end} exceeds episode {ep.meta.episode_id}'s {T} frames"
            )
        if end <= start:
            raise InputError(
                spec_path, f"stages.{i}.until", f"{end} does not follow the previous stage's end {start}"
            )
        grasp = st.grasp
        manipulated = st.kind == "skill" and any(
            o.name == st.object and o.role == "manipulated" for o in spec.objects
        )
        if grasp is None and manipulated and spec.rest == "static":
            grasp = _grasp_frame(ep, start, end, spec_path, i)
        try:
            stages.append(Stage(kind=st.kind, start=start, end=end, object=st.object, grasp_frame=grasp))
        except ValidationError as err:
            raise InputError.from_validation(spec_path, err, prefix=f"stages.{i}") from None
        start = end
    if start != T:
        raise InputError(
            spec_path, "stages", f"end at frame {start}, but episode {ep.meta.episode_id} has {T} frames"
        )
    objects = []
    for i, obj in enumerate(spec.objects):
        try:
            corners = obj.boxes(n_sources)[index]
            box = Box.from_corners(corners)
        except (ValueError, ValidationError) as err:
            raise InputError(spec_path, f"objects.{i}.bbox", str(err).splitlines()[-1]) from None
        if not in_box(ep.point_cloud[0, : ep.point_count[0], :3], box).any():
            raise InputError(
                spec_path,
                f"objects.{i}.bbox",
                f"holds no point of episode {ep.meta.episode_id}'s first frame",
            )
        objects.append(ObjectLabel(name=obj.name, role=obj.role, box=box))
    try:
        return Annotation(episode_id=ep.meta.episode_id, length=T, stages=stages, objects=objects)
    except ValidationError as err:
        raise InputError.from_validation(spec_path, err, prefix="stages") from None


def _grasp_frame(ep, start: int, end: int, spec_path: Path | str, i: int) -> int:
    """The first frame of ``[start, end)`` at which the gripper is closed (``rest: static`` needs it)."""
    if ep.gripper is None:
        raise InputError(
            spec_path, f"stages.{i}.grasp", "required with rest: static (the source has no gripper signal)"
        )
    try:
        close, _ = gripper_events(ep.gripper[start:end])
    except ValueError as err:
        raise InputError(
            spec_path, f"stages.{i}.grasp", f"cannot find the grasp in frames [{start}, {end}): {err}"
        ) from None
    return start + close
