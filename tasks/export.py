"""Export a dataset version to the DP3 / DemoGen zarr layout (DESIGN.md §4.3)."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from schemas.errors import InputError
from storage import read_episodes


def export_dp3(ref: str, out: Path, episode_ids: Sequence[str] | None = None) -> tuple[Path, int]:
    """Write the episodes of ``ref`` (all, or those named) to ``out``; returns the path and the count."""
    from umigen.io.dp3_zarr import write_dp3_zarr

    try:
        episodes = read_episodes(ref, episode_ids)
    except KeyError as err:
        raise InputError(ref, "--episode", str(err.args[0]).rsplit(": ", 1)[-1]) from None
    return write_dp3_zarr(out, episodes), len(episodes)
