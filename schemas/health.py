"""A session's health report (``umigen check``): what was measured, against which thresholds, verdicts."""

from __future__ import annotations

from pydantic import BaseModel, ConfigDict, Field


class HealthThresholds(BaseModel):
    """The limits a healthy session stays within (``umigen check --thresholds FILE`` overrides them)."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    max_dropped_frames: int = Field(default=0, ge=0, description="depth frames missing from the stream")
    max_duplicated_frames: int = Field(default=0, ge=0, description="depth frames repeated or too close")
    min_confidence: int = Field(default=2, ge=0, le=3, description="tracker confidence (T265: 0–3) kept")
    max_low_confidence_fraction: float = Field(default=0.0, ge=0, le=1)
    jump_m: float = Field(default=0.005, gt=0, description="a step this far off the local motion is a jump")
    jump_deg: float = Field(default=2.0, gt=0)
    max_pose_gap_s: float = Field(default=0.1, gt=0, description="longest time without a pose")
    max_drift_mm: float = Field(default=5.0, gt=0, description="table plane offset range in odom")
    max_tilt_deg: float = Field(default=1.0, gt=0, description="table plane normal spread in odom")
    max_time_offset_ms: float = Field(default=15.0, gt=0, description="depth vs pose stream offset")
    search_offset_ms: float = Field(default=80.0, gt=0, description="offsets searched, ±")
    max_gripper_hole_fraction: float = Field(
        default=0.5, gt=0, le=1, description="median share of no-return pixels around the TCP's image"
    )
    gripper_radius_m: float = Field(default=0.04, gt=0, description="ball around the TCP that is looked at")


class HealthCheck(BaseModel):
    """One check: its ``value`` (in ``unit``) against ``threshold``; ``passed`` None = not run (``detail``
    says why)."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    name: str
    passed: bool | None
    value: float | None = None
    threshold: float | None = None
    unit: str = ""
    detail: str = ""


class HealthReport(BaseModel):
    """Every check of one session; ``passed`` when none failed."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    session: str
    session_id: str
    frames: int
    duration_s: float
    checks: list[HealthCheck]
    notes: list[str] = Field(default_factory=list)
    measurements: dict[str, float] = Field(default_factory=dict, description="raw estimates, e.g. offset")

    @property
    def passed(self) -> bool:
        return not self.failures()

    def failures(self) -> list[HealthCheck]:
        return [c for c in self.checks if c.passed is False]

    def reasons(self) -> str:
        """The failed checks, as one line."""
        return "; ".join(f"{c.name}: {c.detail}" for c in self.failures())

    def to_markdown(self) -> str:
        """A one-page summary: verdict, a table of checks, notes."""
        verdict = "PASS" if self.passed else "FAIL"
        lines = [
            f"# Session health: {self.session_id} — {verdict}",
            "",
            f"{self.session} · {self.frames} depth frames over {self.duration_s:.2f} s",
            "",
            "| check | value | threshold | result | detail |",
            "|---|---|---|---|---|",
        ]
        for c in self.checks:
            value = "—" if c.value is None else f"{c.value:.3g} {c.unit}".strip()
            limit = "—" if c.threshold is None else f"{c.threshold:g} {c.unit}".strip()
            result = {True: "pass", False: "**FAIL**", None: "not run"}[c.passed]
            lines.append(f"| {c.name} | {value} | {limit} | {result} | {c.detail} |")
        if self.notes:
            lines += ["", *(f"- {n}" for n in self.notes)]
        return "\n".join(lines) + "\n"
