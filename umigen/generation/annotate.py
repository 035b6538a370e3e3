"""The annotation of each source episode from a generation spec's hand-given stages and boxes."""

from __future__ import annotations

from pathlib import Path
from typing import Literal, TypedDict

import numpy as np
from pydantic import ValidationError

from schemas.annotation import Annotation, Box, ObjectLabel, Stage
from schemas.arrays import F32Array
from schemas.episode import Episode
from schemas.errors import InputError
from schemas.generation import GenerationSpec, Rest, StageSpec
from umigen.generation.segments import carries, real_points
from umigen.generation.sources import SourceEpisode
from umigen.segmentation.auto import closed_frames, closing_events
from umigen.segmentation.boxes import in_box


class Contact(TypedDict, total=False):
    """How a skill holds its object: the ``contact``, ``grasp_frame`` and ``release_frame`` of its
    ``Stage`` (left out: the stage's default)."""

    contact: Literal["grasp", "push"]
    grasp_frame: int
    release_frame: int | None


def annotation_from_spec(
    spec: GenerationSpec, index: int, n_sources: int, src: SourceEpisode, spec_path: Path | str
) -> Annotation:
    """Stages and first-frame boxes of source ``index`` of ``n_sources``, checked."""
    ep = src.episode
    T = ep.length
    stages: list[Stage] = []
    start = 0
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
        manipulated = st.kind == "skill" and any(
            o.name == st.object and o.role == "manipulated" for o in spec.objects
        )
        held: Contact = {}
        if manipulated and spec.rest == "static":
            held = _contact(ep, st, start, end, spec_path, i)
        try:
            stages.append(Stage(kind=st.kind, start=start, end=end, object=st.object, **held))
        except ValidationError as err:
            raise InputError.from_validation(spec_path, err, prefix=f"stages.{i}") from None
        start = end
    if start != T:
        raise InputError(
            spec_path, "stages", f"end at frame {start}, but episode {ep.meta.episode_id} has {T} frames"
        )
    objects = [_object_label(spec, i, index, n_sources, spec_path) for i in range(len(spec.objects))]
    grip = Box.from_corners(spec.gripper_box_cam) if spec.gripper_box_cam is not None else None
    try:
        ann = Annotation(
            episode_id=ep.meta.episode_id, length=T, stages=stages, objects=objects, gripper_box_cam=grip
        )
    except ValidationError as err:
        raise InputError.from_validation(spec_path, err, prefix="stages") from None
    _check_boxes_hold_points(ann, ep, spec.rest, spec_path)
    return ann


def _object_label(
    spec: GenerationSpec, i: int, index: int, n_sources: int, spec_path: Path | str
) -> ObjectLabel:
    """Object ``i`` of the spec as labelled in source ``index`` of ``n_sources``."""
    obj = spec.objects[i]
    try:
        corners = obj.boxes(n_sources)[index]
        box = Box.from_corners(corners)
    except ValidationError as err:
        raise InputError.from_validation(spec_path, err, prefix=f"objects.{i}.bbox") from None
    except ValueError as err:
        raise InputError(spec_path, f"objects.{i}.bbox", str(err)) from None
    try:
        yaw = obj.yaws(n_sources)[index]
    except ValueError as err:
        raise InputError(spec_path, f"objects.{i}.yaw_rad", str(err)) from None
    return ObjectLabel(name=obj.name, role=obj.role, box=box, yaw_rad=yaw)


def _check_boxes_hold_points(ann: Annotation, ep: Episode, rest: Rest, spec_path: Path | str) -> None:
    """Each box must hold a point of the frames its object is labelled from at rest: the first
    (``rest: robot``, a fixed camera segments it there), or every frame before it moves with the
    end-effector (``rest: static``: a wrist camera may come upon the object only during the approach)."""
    held = carries(ann, rest)
    valid = real_points(ep)
    for i, obj in enumerate(ann.objects):
        frames = max(1, held[obj.name].start if obj.name in held else ann.length) if rest == "static" else 1
        if not (in_box(ep.point_cloud[:frames, :, :3], obj.box) & valid[:frames]).any():
            where = "first frame" if frames == 1 else f"frames before the grasp (0-{frames - 1})"
            raise InputError(
                spec_path, f"objects.{i}.bbox", f"holds no point of episode {ep.meta.episode_id}'s {where}"
            )


def _contact(ep: Episode, st: StageSpec, start: int, end: int, spec_path: Path | str, i: int) -> Contact:
    """How a ``rest: static`` skill on a manipulated object holds it: ``contact``, ``grasp_frame`` and
    ``release_frame`` of its ``Stage``. Given ones are kept; a missing grasp is the first frame of the
    stage the gripper is closed (none: a push), a missing release the first frame after the grasp it is
    open again (none: carried to the end). Closed and open are judged on the whole episode's signal
    range, so a grasp and its release are found by one threshold."""
    if st.contact == "push":
        return {"contact": "push"}
    grasp, release = st.grasp, st.release
    if grasp is None:
        if ep.gripper is None:
            raise InputError(
                spec_path,
                f"stages.{i}.grasp",
                "required with rest: static (the source has no gripper signal): give grasp: <frame>, "
                "or contact: push for a skill that does not grasp",
            )
        try:
            grasp = start + closing_events(closed_frames(ep.gripper)[start:end])[0]
        except ValueError as err:
            if st.contact == "grasp":
                raise InputError(
                    spec_path, f"stages.{i}.grasp", f"cannot find the grasp in frames [{start}, {end}): {err}"
                ) from None
            return {"contact": "push"}
    if release is None and ep.gripper is not None:
        release = _reopens(ep.gripper, grasp)
    return {"contact": "grasp", "grasp_frame": grasp, "release_frame": release}


def _reopens(gripper: F32Array, grasp: int) -> int | None:
    """The first frame after ``grasp`` at which the gripper is open again (None: it never is)."""
    opened = np.flatnonzero(~closed_frames(gripper)[grasp:])
    return grasp + int(opened[0]) if opened.size else None
