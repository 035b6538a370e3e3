"""The annotation of each source episode from a generation spec's hand-given stages and boxes."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from pydantic import ValidationError

from schemas.annotation import Annotation, Box, ObjectLabel, Stage
from schemas.errors import InputError
from schemas.generation import GenerationSpec
from umigen.generation.segments import attach_frames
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
            objects.append(ObjectLabel(name=obj.name, role=obj.role, box=Box.from_corners(corners)))
        except ValidationError as err:
            raise InputError.from_validation(spec_path, err, prefix=f"objects.{i}.bbox") from None
        except ValueError as err:
            raise InputError(spec_path, f"objects.{i}.bbox", str(err)) from None
    try:
        ann = Annotation(episode_id=ep.meta.episode_id, length=T, stages=stages, objects=objects)
    except ValidationError as err:
        raise InputError.from_validation(spec_path, err, prefix="stages") from None
    _check_boxes_hold_points(ann, ep, spec.rest, spec_path)
    return ann


def _check_boxes_hold_points(ann: Annotation, ep, rest: str, spec_path: Path | str) -> None:
    """Each box must hold a point of the frames its object is labelled from at rest: the first
    (``rest: robot``, a fixed camera segments it there), or every frame before it moves with the
    end-effector (``rest: static``: a wrist camera may come upon the object only during the approach)."""
    attach = attach_frames(ann, rest)
    valid = np.arange(ep.num_points)[None, :] < ep.point_count[:, None]
    for i, obj in enumerate(ann.objects):
        frames = max(1, attach.get(obj.name, ann.length)) if rest == "static" else 1
        if not (in_box(ep.point_cloud[:frames, :, :3], obj.box) & valid[:frames]).any():
            where = "first frame" if frames == 1 else f"frames before the grasp (0-{frames - 1})"
            raise InputError(
                spec_path, f"objects.{i}.bbox", f"holds no point of episode {ep.meta.episode_id}'s {where}"
            )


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
