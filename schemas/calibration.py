"""Extrinsic calibration of a Cloud-UMI device (DESIGN.md §3, §4.1 ``calibration.yaml``), and the inputs
of ``umigen calibrate``: a ChArUco board, the mount's CAD offsets.
"""

from __future__ import annotations

from typing import cast

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, model_validator
from scipy.spatial.transform import Rotation

from schemas.arrays import F64Array
from schemas.bounds import check_depth_range
from schemas.transform import Transform

DEFAULT_DEPTH_RANGE_M = (0.1, 2.0)
TRANSFORMS = ("T_tracker_cam", "T_base_odom", "T_tracker_ee")


def wrap_matrices(data: object, keys: tuple[str, ...]) -> object:
    """``data`` with each of ``keys`` given as a bare 4×4 list of lists (as the YAML files write them)
    wrapped into a ``Transform``'s fields."""
    if not isinstance(data, dict):
        return data
    out = dict(cast("dict[str, object]", data))
    for key in keys:
        if isinstance(out.get(key), list):
            out[key] = {"matrix": out[key]}
    return out


class Solve(BaseModel):
    """How one transform of a calibration was obtained: the method, how many samples it used, its
    residuals next to the thresholds it had to meet, and the SHA-256 of every input file."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    method: str = Field(min_length=1)
    samples: int = Field(default=0, ge=0)
    residuals: dict[str, float] = Field(default_factory=dict)
    thresholds: dict[str, float] = Field(default_factory=dict)
    inputs: dict[str, str] = Field(default_factory=dict, description="input file -> sha256 hex")


class Calibration(BaseModel):
    """``T_tracker_cam``: depth camera in tracker body; ``T_base_odom``: tracker origin in the robot base;
    ``T_tracker_ee``: tool centre point in tracker body; ``depth_range_m``: kept depth [near, far];
    ``solves`` (optional, written by ``umigen calibrate``): transform name -> how it was obtained."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    T_tracker_cam: Transform
    T_base_odom: Transform
    T_tracker_ee: Transform
    depth_range_m: tuple[float, float] = Field(default=DEFAULT_DEPTH_RANGE_M)
    solves: dict[str, Solve] | None = None

    @model_validator(mode="before")
    @classmethod
    def _wrap_matrices(cls, data: object) -> object:
        """Accept each transform as a bare 4×4 list of lists, as calibration.yaml writes it."""
        return wrap_matrices(data, TRANSFORMS)

    @model_validator(mode="after")
    def _range(self) -> Calibration:
        check_depth_range(*self.depth_range_m)
        unknown = sorted(set(self.solves or {}) - set(TRANSFORMS))
        if unknown:
            raise ValueError(f"solves: unknown transform {unknown[0]!r}, expected one of {list(TRANSFORMS)}")
        return self

    def to_yaml_dict(self) -> dict[str, object]:
        out: dict[str, object] = {
            "T_tracker_cam": self.T_tracker_cam.matrix,
            "T_base_odom": self.T_base_odom.matrix,
            "T_tracker_ee": self.T_tracker_ee.matrix,
            "depth_range_m": list(self.depth_range_m),
        }
        if self.solves:
            out["solves"] = {name: solve.model_dump() for name, solve in self.solves.items()}
        return out


class CharucoBoard(BaseModel):
    """A ChArUco board (``board.yaml``): squares per row and column, square and marker sides in metres,
    the ArUco dictionary's OpenCV name (e.g. ``DICT_5X5_100``); ``legacy``: boards printed by OpenCV
    before 4.6 (an even row count starts with a marker there)."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    squares_x: int = Field(ge=2)
    squares_y: int = Field(ge=2)
    square_m: float = Field(gt=0, allow_inf_nan=False)
    marker_m: float = Field(gt=0, allow_inf_nan=False)
    dictionary: str = Field(default="DICT_5X5_100", pattern=r"^DICT_\w+$")
    legacy: bool = False

    @model_validator(mode="after")
    def _marker_fits(self) -> CharucoBoard:
        if self.marker_m >= self.square_m:
            raise ValueError(f"marker_m: {self.marker_m} must be smaller than square_m {self.square_m}")
        return self


class MountOffsets(BaseModel):
    """The device's CAD offsets (``mount.yaml``): the tool centre point in the tracker body frame, as a
    4×4 ``T_tracker_ee``, or as ``translation_m`` plus ``rpy_deg`` (roll, pitch, yaw about the tracker's
    fixed x, y, z axes, applied in that order)."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    T_tracker_ee: Transform | None = None
    translation_m: tuple[float, float, float] | None = None
    rpy_deg: tuple[float, float, float] = (0.0, 0.0, 0.0)

    @model_validator(mode="before")
    @classmethod
    def _wrap_matrix(cls, data: object) -> object:
        return wrap_matrices(data, ("T_tracker_ee",))

    @model_validator(mode="after")
    def _one_form(self) -> MountOffsets:
        if (self.T_tracker_ee is None) == (self.translation_m is None):
            raise ValueError("T_tracker_ee: give either T_tracker_ee or translation_m (+ rpy_deg), not both")
        return self

    def as_array(self) -> F64Array:
        """``T_tracker_ee`` (4, 4)."""
        if self.T_tracker_ee is not None:
            return self.T_tracker_ee.as_array()
        T = np.eye(4)
        T[:3, :3] = Rotation.from_euler("xyz", self.rpy_deg, degrees=True).as_matrix()
        T[:3, 3] = self.translation_m
        return T


class BoardPose(BaseModel):
    """``board_pose.yaml``: where the calibration board lies in the robot base frame."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    T_base_board: Transform

    @model_validator(mode="before")
    @classmethod
    def _wrap_matrix(cls, data: object) -> object:
        return wrap_matrices(data, ("T_base_board",))
