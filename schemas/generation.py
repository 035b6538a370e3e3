"""The generation spec (DESIGN.md §5): what to generate from which source episodes, and how."""

from __future__ import annotations

import math
from collections.abc import Iterator, Sequence
from typing import Any, Literal, cast

from pydantic import BaseModel, ConfigDict, Field, field_validator, model_validator

from schemas.bounds import (
    MAX_MAGNITUDE,
    MAX_POINTS,
    MAX_SPACING_M,
    MAX_TRANSLATION_M,
    MAX_VOXEL_M,
    check_depth_range,
)
from schemas.calibration import DEFAULT_DEPTH_RANGE_M
from schemas.camera import Intrinsics
from schemas.transform import Transform

Corners = list[list[float]]
ReplanStyle = Literal["linear", "stepwise", "stepwise-reach", "blend"]
Occlusion = Literal["none", "zbuffer"]
"""VAO's occlusion test: none (frustum and depth range only) or a z-buffer of the moved cloud."""
Rest = Literal["robot", "static"]
"""What the source cloud's unboxed points are: the robot (moved with it, DemoGen) or the static scene."""


class SourceSpec(BaseModel):
    """Where the source episodes come from: a DP3/DemoGen zarr or a UMIGen (Lance) dataset."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    uri: str = Field(min_length=1)
    format: Literal["dp3-zarr", "lance"] = "lance"
    episodes: list[str] | None = Field(default=None, description="episode ids of a Lance source")


class DimsSpec(BaseModel):
    """Which dims of a state/action vector hold the end-effector position (and rot6d orientation)."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    position: tuple[int, int] = (0, 3)
    rotation6d: tuple[int, int] | None = None

    @model_validator(mode="after")
    def _ranges(self) -> DimsSpec:
        lo, hi = self.position
        if not (lo >= 0 and hi - lo == 3):
            raise ValueError(f"position must be a 3-wide range [start, start+3), got {list(self.position)}")
        if self.rotation6d is not None and not (
            self.rotation6d[0] >= 0 and self.rotation6d[1] - self.rotation6d[0] == 6
        ):
            raise ValueError(f"rotation6d must be a 6-wide range, got {list(self.rotation6d)}")
        return self


class ActionSpec(DimsSpec):
    kind: Literal["delta", "absolute"] = "absolute"
    tracking: Literal["fitted", "none"] = Field(
        default="fitted",
        description="absolute targets: 'fitted' commands the motion generation adds with the lag the "
        "source's controller showed (a second-order tracking model fitted on the source), so the robot "
        "reaches the generated path; 'none' moves each target with the frame it leads to",
    )


class ObjectSpec(BaseModel):
    """An object labelled by an axis-aligned box over each episode's first frame (base frame)."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    name: str = Field(min_length=1, pattern=r"^[A-Za-z0-9_-]+$")
    role: Literal["manipulated", "target"]
    bbox: list[Any] = Field(
        description="[[x0,y0,z0],[x1,y1,z1]] for every episode, or one such box per episode"
    )
    yaw_rad: float | list[float] | None = Field(
        default=None,
        description="the object's yaw about base z in each source (one value, or one per episode); "
        "needed only by absolute placements that give a yaw",
    )

    def boxes(self, n_episodes: int) -> list[Corners]:
        """One box per source episode."""
        b = self.bbox
        if _is_corners(b):
            return [cast(Corners, b)] * n_episodes
        if all(_is_corners(x) for x in b):
            if len(b) != n_episodes:
                raise ValueError(f"gives {len(b)} boxes for {n_episodes} source episodes")
            return cast(list[Corners], b)
        raise ValueError("must be [[x0,y0,z0],[x1,y1,z1]] or a list of such boxes, one per source episode")

    def yaws(self, n_episodes: int) -> list[float | None]:
        """The object's source yaw per source episode (None: not given)."""
        y = self.yaw_rad
        if not isinstance(y, list):
            return [y] * n_episodes
        if len(y) != n_episodes:
            raise ValueError(f"gives {len(y)} yaws for {n_episodes} source episodes")
        return list(y)


def _is_corners(b: object) -> bool:
    if not isinstance(b, list):
        return False
    corners = cast("list[object]", b)
    return len(corners) == 2 and all(_is_point(c) for c in corners)


def _is_point(c: object) -> bool:
    return (
        isinstance(c, list)
        and len(cast("list[object]", c)) == 3
        and all(isinstance(v, int | float) for v in cast("list[object]", c))
    )


class StageSpec(BaseModel):
    """A stage ending (exclusively) at ``until``; omitted on the last stage = to the episode's end."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    kind: Literal["motion", "skill"]
    object: str | None = None
    until: int | None = Field(default=None, gt=0)
    contact: Literal["grasp", "push"] | None = Field(
        default=None,
        description="skill on a manipulated object: 'grasp' (carried from the grasp to the release) or "
        "'push' (never carried: it follows its placement throughout); default: 'grasp' when the gripper "
        "closes during the stage, else 'push'",
    )
    grasp: int | None = Field(
        default=None, ge=0, description="frame the gripper closes (skill on manipulated)"
    )
    release: int | None = Field(
        default=None,
        gt=0,
        description="frame the gripper opens again after the grasp, in this or a later stage (default: "
        "from the gripper signal; none: carried to the end)",
    )

    @model_validator(mode="after")
    def _contact(self) -> StageSpec:
        if self.contact == "push" and (self.grasp is not None or self.release is not None):
            raise ValueError("a 'push' skill has no grasp or release")
        if self.grasp is not None and self.release is not None and self.release <= self.grasp:
            raise ValueError(f"release {self.release} must come after grasp {self.grasp}")
        return self


class PerturbationSpec(BaseModel):
    """``count: 1`` = the placement itself; ``count: 9`` = a 3×3 xy grid of ``spacing_m`` around it,
    applied to ``objects`` (default: the manipulated ones) where a placement names them; every other
    object stays where its placement puts it."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    count: Literal[1, 9] = 1
    spacing_m: float = Field(default=0.015, gt=0, le=MAX_SPACING_M, allow_inf_nan=False)
    objects: list[str] | None = Field(
        default=None, description="objects the grid moves (default: the manipulated ones)"
    )


class AbsolutePlacement(BaseModel):
    """An object placed at an absolute spot of the base frame: ``at: [x, y]`` (its height kept),
    ``[x, y, z]`` or ``[x, y, z, yaw_rad]``. The point placed is the centre of the object's box in the
    source; a yaw is the object's absolute yaw about base z (its source yaw, ``objects[].yaw_rad``, must be
    known)."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    at: list[float] = Field(min_length=2, max_length=4)


Placement = list[float] | AbsolutePlacement
"""One object's placement: an offset ``[dx, dy, dz(, yaw_rad)]`` from where it is in each source, or an
absolute spot ``{at: [x, y(, z(, yaw_rad))]}`` converted per source."""


class CameraSpec(BaseModel):
    model_config = ConfigDict(frozen=True, extra="forbid")

    mount: Literal["wrist", "fixed"]
    T_ee_cam: Transform | None = None
    T_base_cam: Transform | None = None

    @model_validator(mode="before")
    @classmethod
    def _wrap(cls, data: object) -> object:
        if isinstance(data, dict):
            data = dict(cast("dict[str, object]", data))
            for key in ("T_ee_cam", "T_base_cam"):
                if isinstance(data.get(key), list):
                    data[key] = {"matrix": data[key]}
        return data

    @model_validator(mode="after")
    def _pose(self) -> CameraSpec:
        if self.mount == "fixed" and self.T_base_cam is None:
            raise ValueError("a fixed camera needs T_base_cam")
        return self


class VaoSpec(BaseModel):
    """Visibility-aware optimisation: keep what the camera sees at each generated frame, then FPS."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    enabled: bool = False
    intrinsics: Intrinsics | None = None
    camera: CameraSpec | None = None
    depth_range_m: tuple[float, float] = DEFAULT_DEPTH_RANGE_M
    occlusion: Occlusion = "none"
    zbuffer_cell_px: int = Field(
        default=1,
        ge=1,
        description="smallest depth-buffer cell, pixels (cells are sized from the cloud's density: half a "
        "point's median footprint)",
    )
    zbuffer_margin_m: float = Field(default=0.01, ge=0, description="depth behind the nearest that is hidden")
    fill: Literal["none", "fused"] = Field(
        default="none", description="'fused': add what the source camera saw in other frames, if visible now"
    )
    sampler: Literal["exact", "voxel", "ordered"] = Field(
        default="exact",
        description="'exact': FPS on each generated frame's visible points; 'voxel': thin each source frame "
        "once on a voxel grid shared by every variant, then FPS; 'ordered': one FPS ordering of each source "
        "frame shared by every variant, each keeping its first visible points in that order",
    )
    voxel_m: float = Field(
        default=0.004,
        gt=0,
        le=MAX_VOXEL_M,
        allow_inf_nan=False,
        description="voxel size of the 'voxel' sampler",
    )

    @model_validator(mode="after")
    def _range(self) -> VaoSpec:
        check_depth_range(*self.depth_range_m)
        return self


class AnnotationSource(BaseModel):
    """Where stages and object boxes come from when the spec does not give them by hand."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    file: str | None = Field(default=None, description="a saved AnnotationSet JSON (umigen annotate)")
    auto: bool = Field(default=False, description="find them from gripper events and the pre-grasp scene")
    threshold_m: float = Field(default=0.06, gt=0, description="auto: end-effector-to-object distance")
    closed_when: Literal["low", "high"] = Field(default="low", description="auto: gripper signal when closed")

    @model_validator(mode="after")
    def _one(self) -> AnnotationSource:
        if (self.file is None) == (not self.auto):
            raise ValueError("give exactly one of file or auto: true")
        return self


class GenerationSpec(BaseModel):
    """DESIGN.md §5."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    name: str = Field(
        default="gen", pattern=r"^[A-Za-z0-9_.-]+$", description="prefix of generated episode ids"
    )
    source: SourceSpec
    episodes: list[int] | None = None
    state: DimsSpec = DimsSpec()
    action: ActionSpec = ActionSpec()
    rest: Rest = "robot"
    gripper_box_cam: Corners | None = Field(
        default=None, description="rest: static — points in this camera-frame box are the gripper's own"
    )
    objects: list[ObjectSpec] = Field(default_factory=list[ObjectSpec])
    stages: list[StageSpec] = Field(default_factory=list[StageSpec])
    annotation: AnnotationSource | None = Field(
        default=None, description="instead of objects + stages: a saved annotation file, or automatic"
    )
    placements: list[dict[str, Placement]] = Field(min_length=1)
    perturbations: PerturbationSpec = PerturbationSpec()
    replan: ReplanStyle = "linear"
    max_step_m: float | None = Field(
        default=None,
        gt=0,
        description="no generated frame may move the end-effector farther (m); with replan: "
        "stepwise-reach it defaults to the source's largest step",
    )
    points: int = Field(default=1024, gt=0, le=MAX_POINTS)
    vao: VaoSpec = VaoSpec()
    seed: int = 0

    @field_validator("placements")
    @classmethod
    def _offsets(cls, value: list[dict[str, Placement]]) -> list[dict[str, Placement]]:
        for i, placement in enumerate(value):
            for name, offset in placement.items():
                if isinstance(offset, list) and len(offset) not in (3, 4):
                    raise ValueError(
                        f"placement {i}: {name}: expected [dx, dy, dz], [dx, dy, dz, yaw_rad] "
                        "or {at: [x, y(, z(, yaw_rad))]}"
                    )
        return value

    @model_validator(mode="after")
    def _finite(self) -> GenerationSpec:
        """Every number finite and of a sane size; placements within ``MAX_TRANSLATION_M``."""
        for path, value in _numbers(self.model_dump()):
            limit = MAX_TRANSLATION_M if path.startswith("placements.") else MAX_MAGNITUDE
            if not math.isfinite(value) or abs(value) > limit:
                raise ValueError(f"{path}: {value} is not a finite number within ±{limit:g}")
        return self

    @model_validator(mode="after")
    def _names(self) -> GenerationSpec:
        if self.annotation is not None:
            if self.objects or self.stages:
                raise ValueError("annotation: give either objects + stages or an annotation, not both")
            return self._common()
        if not self.objects:
            raise ValueError("objects: List should have at least 1 item (or give an annotation)")
        if not self.stages:
            raise ValueError("stages: List should have at least 1 item (or give an annotation)")
        names = [o.name for o in self.objects]
        if len(set(names)) != len(names):
            raise ValueError(f"objects: names must be unique, got {names}")
        for i, stage in enumerate(self.stages):
            if stage.object is not None and stage.object not in names:
                raise ValueError(f"stages.{i}.object: unknown object {stage.object!r} (known: {names})")
            if stage.until is None and i != len(self.stages) - 1:
                raise ValueError(f"stages.{i}.until: only the last stage may omit 'until'")
        for i, placement in enumerate(self.placements):
            for name in placement:
                if name not in names:
                    raise ValueError(f"placements.{i}: unknown object {name!r} (known: {names})")
        for name in self.perturbations.objects or []:
            if name not in names:
                raise ValueError(f"perturbations.objects: unknown object {name!r} (known: {names})")
        return self._common()

    def _common(self) -> GenerationSpec:
        if self.vao.enabled and self.vao.camera is None:
            raise ValueError("vao.camera: required when vao is enabled")
        if self.vao.fill == "fused" and self.vao.occlusion == "none":
            raise ValueError(
                "vao.fill: 'fused' needs vao.occlusion: zbuffer (fused points behind a surface would show "
                "through it)"
            )
        if (
            self.rest == "static"
            and self.gripper_box_cam is not None
            and not _is_corners(self.gripper_box_cam)
        ):
            raise ValueError("gripper_box_cam must be [[x0,y0,z0],[x1,y1,z1]]")
        return self


def _numbers(value: Any, path: str = "") -> Iterator[tuple[str, float]]:
    """(dotted path, value) of every float in a dumped model."""
    if isinstance(value, float):
        yield path, value
    elif isinstance(value, dict):
        for key, item in cast("dict[object, Any]", value).items():
            yield from _numbers(item, f"{path}.{key}" if path else str(key))
    elif isinstance(value, list | tuple):
        for i, item in enumerate(cast("Sequence[Any]", value)):
            yield from _numbers(item, f"{path}.{i}" if path else str(i))
