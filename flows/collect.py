"""The ``collect`` flow: session folder(s) → health check → calibrated episodes → ONE tagged Lance
commit → events.

Each session's health report (``umigen.health``) is attached to the run as a markdown artifact; a
failing session stops the flow before anything is written unless ``allow_unhealthy``. After the
commit, each session emits ``umigen.session.collected`` (flows.events), which the
collection-triggered deployment (deploy/) reacts to. A session's calibration file is named in the
commit's lineage by its SHA-256 (``calibrations``: session folder -> {path, sha256}).
"""

from __future__ import annotations

import json

from prefect import flow
from prefect.runtime import flow_run

from flows import artifacts
from flows.events import emit_session_collected
from flows.models import CollectParams, CollectResult
from flows.runtime import claim_run
from tasks.caching import bind, code_version, episode_hash, fingerprint, remembering_hashes
from tasks.health import check_session_health, refuse_unhealthy
from tasks.ingest import IngestOptions, calibration_record, ingest_session
from tasks.materialise import commit_episodes


@flow(name="collect", persist_result=False)
def collect(params: CollectParams) -> CollectResult:
    """Ingest ``params.sessions`` and materialise their episodes into ``params.out``; on failure an
    artifact names the input at fault."""
    with artifacts.failure("collect-failure", "collect"):
        return _collect(params)


def _collect(params: CollectParams) -> CollectResult:
    claim_run()
    ingest_t = bind(ingest_session, params.results)
    options = IngestOptions(points=params.points, voxel_m=params.voxel_m)
    sessions = [s.resolve() for s in params.sessions]
    calibration = params.calibration.resolve() if params.calibration else None
    health_t = bind(check_session_health, params.results)
    checks = [health_t.submit(s, calibration) for s in sessions]  # alongside the ingests: refused
    futures = [ingest_t.submit(s, calibration, options) for s in sessions]  # before the commit
    reports = [f.result() for f in checks]
    for report in reports:
        artifacts.markdown(
            artifacts.key("health", report.session_id), report.to_markdown(), f"health of {report.session_id}"
        )
    if not params.allow_unhealthy:
        for report in reports:
            refuse_unhealthy(report)
    episodes = [f.result() for f in futures]
    ids = [e.meta.episode_id for e in episodes]
    name = ids[0] if len(ids) == 1 else "collected"
    with remembering_hashes():  # the tag's hashes serve the commit too
        written = commit_episodes(
            params.results,
            params.out,
            episodes,
            tag=params.tag,
            default_tag=f"{name}-{fingerprint([episode_hash(e) for e in episodes])[:8]}",
            lineage={
                "flow": "collect",
                "sessions": json.dumps([str(s) for s in sessions]),
                "calibrations": json.dumps({str(s): calibration_record(s, calibration) for s in sessions}),
                "code_version": code_version(ingest_session),
            },
            flow_run_id=str(flow_run.id),
        ).result
    if params.emit_events:
        for session, eid in zip(sessions, ids, strict=True):
            emit_session_collected(str(session), eid, params.out, written.frames_version)
    artifacts.summary(
        "collect-summary",
        f"Collected {len(ids)} session(s) into {params.out}@{written.frames_version}",
        {
            "dataset version": f"{params.out}@{written.frames_version}",
            "tag": written.tag,
            "episodes": ", ".join(ids),
            "frames": sum(e.length for e in episodes),
            "written / unchanged": f"{written.episodes_written} / {written.episodes_unchanged}",
        },
    )
    if written.episodes_written:
        from tasks.viz import box_picking_png

        ref = f"{params.out}@{written.frames_version}"
        artifacts.picture(
            "collect-boxes",
            f"{ids[0]}: first frame on a grid",
            box_picking_png(ref, ids[0]),
            "Read object boxes (base frame, metres) off this grid for a generation spec's objects[].bbox.",
        )
    return CollectResult(
        flow_run_id=str(flow_run.id),
        dataset=params.out,
        version=written.frames_version,
        tag=written.tag,
        episode_ids=ids,
        sessions=[str(s) for s in sessions],
        written=written.episodes_written,
        notes=[f"{r.session_id}: {note}" for r in reports for note in r.notes]
        + [
            f"{r.session_id}: ingested although its health failed ({r.reasons()})"
            for r in reports
            if not r.passed
        ],
    )
