"""The health check a session passes before it is ingested (``umigen.health``), as a task and as a plain
call for ``umigen check``."""

from __future__ import annotations

from pathlib import Path

from prefect import task

from schemas.errors import InputError
from schemas.health import HealthReport, HealthThresholds
from tasks.caching import cached
from umigen.health import check_session
from umigen.io.session_folder import read_calibration, read_session
from umigen.io.yaml_model import read_yaml_model


def session_health(
    session: Path, calibration: Path | None = None, thresholds: Path | HealthThresholds | None = None
) -> HealthReport:
    """The health report of ``session`` (``calibration``: else the session's own; ``thresholds``: a YAML
    file of ``HealthThresholds`` fields, or the model)."""
    rec = read_session(Path(session), calibration)
    limits = (
        read_yaml_model(thresholds, HealthThresholds, "thresholds")
        if isinstance(thresholds, Path)
        else thresholds
    )
    cal = read_calibration(calibration) if calibration else None
    return check_session(rec, cal, limits)


@task(name="check-session", task_run_name="check-{session.name}", **cached())
def check_session_health(session: Path, calibration: Path | None = None) -> HealthReport:
    """``session_health`` as a cached task (a re-ingest of unchanged files reuses its report)."""
    return session_health(session, calibration)


def refuse_unhealthy(report: HealthReport) -> None:
    """InputError naming the session and its failed checks, unless it passed."""
    if not report.passed:
        raise InputError(
            report.session,
            "health",
            f"failed: {report.reasons()} (the report: umigen check {report.session}; "
            "ingest it anyway with --allow-unhealthy)",
        )
