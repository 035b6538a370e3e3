"""Extrinsic calibration of a Cloud-UMI device (DESIGN.md §3, §4.1 ``calibration.yaml``)."""

from __future__ import annotations

from pydantic import BaseModel, ConfigDict, Field, model_validator

from schemas.bounds import check_depth_range
from schemas.transform import Transform

DEFAULT_DEPTH_RANGE_M = (0.1, 2.0)


class Calibration(BaseModel):
    """``T_tracker_cam``: depth camera in tracker body; ``T_base_odom``: tracker origin in the robot base;
    ``T_tracker_ee``: tool centre point in tracker body; ``depth_range_m``: kept depth [near, far]."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    T_tracker_cam: Transform
    T_base_odom: Transform
    T_tracker_ee: Transform
    depth_range_m: tuple[float, float] = Field(default=DEFAULT_DEPTH_RANGE_M)

    @model_validator(mode="before")
    @classmethod
    def _wrap_matrices(cls, data: object) -> object:
        """Accept each transform as a bare 4×4 list of lists, as calibration.yaml writes it."""
        if isinstance(data, dict):
            data = dict(data)
            for key in ("T_tracker_cam", "T_base_odom", "T_tracker_ee"):
                if isinstance(data.get(key), list):
                    data[key] = {"matrix": data[key]}
        return data

    @model_validator(mode="after")
    def _range(self) -> Calibration:
        check_depth_range(*self.depth_range_m)
        return self

    def to_yaml_dict(self) -> dict:
        return {
            "T_tracker_cam": self.T_tracker_cam.matrix,
            "T_base_odom": self.T_base_odom.matrix,
            "T_tracker_ee": self.T_tracker_ee.matrix,
            "depth_range_m": list(self.depth_range_m),
        }
