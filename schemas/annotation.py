"""An episode's annotation: its stages and its labelled objects, a saved artefact a person can edit.

Stages are consecutive half-open frame ranges ``[start, end)`` covering the whole episode. Object boxes
are axis-aligned, in the base frame, over the episode's FIRST frame.
"""

from __future__ import annotations

from typing import Literal

from pydantic import BaseModel, ConfigDict, Field, model_validator

Vec3 = tuple[float, float, float]


class Box(BaseModel):
    """An axis-aligned box ``[min, max]`` (metres, base frame); membership is strict on every axis."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    min: Vec3
    max: Vec3

    @model_validator(mode="after")
    def _ordered(self) -> Box:
        if any(lo >= hi for lo, hi in zip(self.min, self.max, strict=True)):
            raise ValueError(f"box min {list(self.min)} must be below max {list(self.max)} on every axis")
        return self

    @classmethod
    def from_corners(cls, corners: list[list[float]]) -> Box:
        return cls.model_validate({"min": corners[0], "max": corners[1]})


class ObjectLabel(BaseModel):
    """A labelled object: ``manipulated`` (grasped and carried) or ``target`` (acted upon in place)."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    name: str = Field(min_length=1)
    role: Literal["manipulated", "target"]
    box: Box
    yaw_rad: float | None = Field(default=None, description="its yaw about base z at frame 0, when known")


class Stage(BaseModel):
    """``motion`` (free-space, replanned) or ``skill`` (contact-rich, moves with ``object``)."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    kind: Literal["motion", "skill"]
    start: int = Field(ge=0)
    end: int = Field(gt=0)
    object: str | None = None
    contact: Literal["grasp", "push"] | None = Field(
        default=None,
        description="skill on a manipulated object: 'grasp' (carried from grasp_frame to release_frame) "
        "or 'push' (never carried); unset: carried from grasp_frame, or from the stage's start",
    )
    grasp_frame: int | None = Field(
        default=None, description="skill on a manipulated object: the frame the gripper closes on it"
    )
    release_frame: int | None = Field(
        default=None,
        description="the frame the gripper lets the object go again (may lie in a later stage); "
        "unset: carried to the end",
    )

    @model_validator(mode="after")
    def _consistent(self) -> Stage:
        if self.end <= self.start:
            raise ValueError(f"stage [{self.start}, {self.end}) is empty")
        if self.kind == "skill" and not self.object:
            raise ValueError("a skill stage names its object")
        held = (self.contact, self.grasp_frame, self.release_frame)
        if self.kind == "motion" and (self.object or any(v is not None for v in held)):
            raise ValueError("a motion stage names no object, contact, grasp or release")
        if self.grasp_frame is not None and not self.start <= self.grasp_frame < self.end:
            raise ValueError(f"grasp_frame {self.grasp_frame} lies outside [{self.start}, {self.end})")
        if self.contact == "push" and (self.grasp_frame is not None or self.release_frame is not None):
            raise ValueError("a 'push' skill has no grasp_frame or release_frame")
        held_from = self.grasp_frame if self.grasp_frame is not None else self.start
        if self.release_frame is not None and self.release_frame <= held_from:
            raise ValueError(f"release_frame {self.release_frame} must come after the grasp ({held_from})")
        return self

    @property
    def skill_object(self) -> str:
        """The object a skill stage moves with (every skill stage names one)."""
        if self.object is None:
            raise ValueError(f"stage [{self.start}, {self.end}) is a motion stage: it moves with no object")
        return self.object


class Annotation(BaseModel):
    """Stages and objects of one source episode."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    episode_id: str
    length: int = Field(gt=0)
    stages: list[Stage] = Field(min_length=1)
    objects: list[ObjectLabel] = Field(min_length=1)
    gripper_box_cam: Box | None = Field(
        default=None,
        description="camera-frame box of the gripper's own points (a wrist camera sees them fixed)",
    )

    @model_validator(mode="after")
    def _cover(self) -> Annotation:
        expected = 0
        for i, stage in enumerate(self.stages):
            if stage.start != expected:
                what = "overlap" if stage.start < expected else "leave a gap"
                pair = f"stages {i - 1} and {i} {what}" if i else "stage 0 must start at frame 0"
                raise ValueError(f"{pair}: stage {i} starts at {stage.start}, expected {expected}")
            expected = stage.end
        if expected != self.length:
            raise ValueError(f"stages end at frame {expected} but the episode has {self.length} frames")
        for i in range(1, len(self.stages)):
            before, stage = self.stages[i - 1], self.stages[i]
            if stage.kind == before.kind == "motion":
                raise ValueError(f"stages {i - 1} and {i} are both motion: join them into one")
            if stage.kind == before.kind == "skill" and stage.object != before.object:
                raise ValueError(
                    f"stages {i - 1} and {i}: a skill on {stage.object!r} follows one on {before.object!r} "
                    "with no motion stage between them to replan the move"
                )
        names = [o.name for o in self.objects]
        if len(set(names)) != len(names):
            raise ValueError(f"object names must be unique, got {names}")
        for i, stage in enumerate(self.stages):
            if stage.object is not None and stage.object not in names:
                raise ValueError(f"stages.{i}.object: unknown object {stage.object!r} (known: {names})")
            if stage.release_frame is not None and stage.release_frame >= self.length:
                raise ValueError(
                    f"stages.{i}.release_frame: {stage.release_frame} lies past the episode's "
                    f"{self.length} frames"
                )
        return self

    def object(self, name: str) -> ObjectLabel:
        return next(o for o in self.objects if o.name == name)


class AnnotationSet(BaseModel):
    """The saved artefact: one annotation per source episode (a JSON file a person can edit)."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    annotations: list[Annotation]

    def for_episode(self, episode_id: str) -> Annotation | None:
        return next((a for a in self.annotations if a.episode_id == episode_id), None)
