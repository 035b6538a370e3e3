"""Questions a person asks of a dataset version, as Lance SQL filters over its tables (docs/datasets.md)."""

from __future__ import annotations

import pyarrow as pa

from schemas.errors import InputError
from storage.read import DatasetRef, open_episodes, open_frames

EPISODE_COLUMNS = (
    "episode_id",
    "length",
    "generated",
    "source_episode_id",
    "placement_id",
    "perturbation_id",
    "vao",
    "spec_hash",
)
FRAME_COLUMNS = ("episode_id", "frame", "point_count", "gripper", "timestamp_s")
HEAVY = ("point_cloud", "point_cloud_cam", "meta_json")


def query(
    ref: str, where: str | None = None, columns: list[str] | None = None, frames: bool = False
) -> pa.Table:
    """Rows of the episodes table (or, with ``frames``, the frames table) of version ``ref`` that match
    the SQL filter ``where`` (e.g. ``generated AND placement_id = 3``), with ``columns`` (default: the
    readable ones; clouds only when asked for)."""
    parsed = DatasetRef.parse(ref)
    ds = open_frames(parsed) if frames else open_episodes(parsed)
    names = ds.schema.names
    wanted = columns or [c for c in (FRAME_COLUMNS if frames else EPISODE_COLUMNS) if c in names]
    unknown = [c for c in wanted if c not in names]
    if unknown:
        light = ", ".join(n for n in names if n not in HEAVY)
        raise InputError("<command line>", "--columns", f"no column {unknown[0]!r} (columns: {light})")
    try:
        return ds.to_table(columns=wanted, filter=where or None)
    except (ValueError, OSError) as err:
        first = (
            str(err).strip().splitlines()[0].removeprefix("Invalid user input: ")
            if str(err).strip()
            else type(err).__name__
        )
        raise InputError("<command line>", "--where", f"{where!r}: {first}") from None
