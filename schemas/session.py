"""The manifest of a handheld session folder (DESIGN.md §4.1, ``session.json``)."""

from __future__ import annotations

from datetime import datetime

from pydantic import BaseModel, ConfigDict, Field

from schemas.bounds import MAX_DEPTH_SCALE
from schemas.camera import Intrinsics


class RecordingStatus(BaseModel):
    """Written by ``umigen record``: ``complete`` is false while it records and turns true on a clean stop,
    so a session whose recorder died says so (``ingest`` then reads it up to its last complete frame)."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    recorder: str = Field(min_length=1, description="program and SDK that recorded, with versions")
    complete: bool
    devices: list[str] = Field(default_factory=list, description="device names and serial numbers")
    stopped_by: str | None = Field(default=None, description="what ended a complete recording")


class SessionManifest(BaseModel):
    """``session.json``: what was recorded, with which depth camera, at what depth scale."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    session_id: str = Field(min_length=1, pattern=r"^[A-Za-z0-9._-]+$")
    created_at: datetime
    task: str = Field(min_length=1)
    intrinsics: Intrinsics
    depth_scale: float = Field(
        gt=0, le=MAX_DEPTH_SCALE, allow_inf_nan=False, description="metres per depth unit"
    )
    notes: str | None = None
    recording: RecordingStatus | None = Field(default=None, description="absent: not from umigen record")
