"""Ingest one handheld session folder: parse it, apply its calibration, return the calibrated episode."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from prefect import task

from schemas.episode import Episode
from tasks.caching import cached
from tasks.logs import say, timed
from tasks.progress import report
from umigen.calibration import IngestOptions, calibrate_session
from umigen.io.session_folder import read_session

INGEST_CODE = ("umigen.calibration", "umigen.io.session_folder", "umigen.io.csv_tables", "umigen.geometry")


def calibration_record(session: Path, calibration: Path | None) -> dict[str, str | None]:
    """The calibration file a session is ingested with (given, or its own) and its SHA-256 (first 16
    hex digits), for the commit's lineage."""
    from tasks.lineage import file_hash

    path = calibration or session / "calibration.yaml"
    return {"path": str(path), "sha256": file_hash(path)}


@task(name="ingest-session", task_run_name="ingest-{session.name}", **cached(code=INGEST_CODE))
def ingest_session(
    session: Path, calibration: Path | None = None, options: IngestOptions | None = None
) -> Episode:
    """The calibrated episode of ``session`` (calibration: ``calibration`` or the session's own)."""
    rec = read_session(session, calibration)
    step = f"ingest {session.name}"
    options = options or IngestOptions()
    with timed() as clock:
        episode = calibrate_session(rec, None, options, progress=lambda i: report(step, i, rec.num_frames))
    holes = depth_holes(rec)
    say(
        f"ingest {session.name}: {episode.length} frames, depth holes {100 * holes:.0f} % (median), "
        f"{options.points} points, {clock['s']:.1f} s"
    )
    return episode


def depth_holes(rec, every: int = 10) -> float:
    """Median fraction of pixels without depth, over every ``every``-th frame."""
    return float(np.median([np.mean(rec.depth_m(i) == 0) for i in range(0, rec.num_frames, every)]))
