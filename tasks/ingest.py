"""Ingest one handheld session folder: parse it, apply its calibration, return the calibrated episode."""

from __future__ import annotations

from pathlib import Path

from prefect import task

from schemas.episode import Episode
from tasks.caching import cached, code_digest
from tasks.progress import report
from umigen.calibration import IngestOptions, calibrate_session
from umigen.io.file_hash import file_sha256
from umigen.io.session_folder import read_manifest, read_session


def warm_up() -> None:
    """Do the first-use work of the task's cache key ahead (its code digest), e.g. while the API starts."""
    code_digest(__name__)


@task(name="ingest-session", task_run_name="ingest-{session.name}", **cached())
def ingest_session(
    session: Path, calibration: Path | None = None, options: IngestOptions | None = None
) -> Episode:
    """The calibrated episode of ``session`` (calibration: ``calibration`` or the session's own)."""
    rec = read_session(session, calibration)
    step = f"ingest {session.name}"
    return calibrate_session(
        rec, None, options or IngestOptions(), progress=lambda i: report(step, i, rec.num_frames)
    )


def calibration_sha256(session: Path, calibration: Path | None = None) -> str:
    """SHA-256 of the calibration file ``session`` is ingested with (``calibration``, else its own)."""
    if calibration is None:
        calibration = Path(session) / read_manifest(Path(session))[1].calibration
    return file_sha256(calibration)
