"""Ingest one handheld session folder: parse it, apply its calibration, return the calibrated episode."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from prefect import task

from schemas.episode import Episode
from tasks.caching import cached, code_digest
from tasks.logs import say, timed
from tasks.progress import report
from umigen.calibration import IngestOptions, calibrate_session
from umigen.io.file_hash import file_sha256
from umigen.io.session_folder import read_manifest, read_session


def warm_up() -> None:
    """Do the first-use work of the task's cache key ahead (its code digest), e.g. while the API starts."""
    code_digest(__name__)


def calibration_record(session: Path, calibration: Path | None = None) -> dict[str, str]:
    """The calibration file ``session`` is ingested with (``calibration``, else its own) and its SHA-256,
    for the commit's lineage."""
    path = Path(calibration) if calibration else Path(session) / read_manifest(Path(session))[1].calibration
    return {"path": str(path), "sha256": file_sha256(path)}


@task(name="ingest-session", task_run_name="ingest-{session.name}", **cached())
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
