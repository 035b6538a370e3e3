"""``umigen check`` and ``umigen calibrate``, and the health check ``ingest`` runs first: a failing session
is refused with its reasons (nothing written) unless told to go on; the report is the run's artifact."""

from __future__ import annotations

import json

import numpy as np
import pytest
import yaml
from typer.testing import CliRunner

from flows.cli import app
from flows.collect import collect
from flows.models import CollectParams
from schemas.errors import InputError
from storage import list_versions
from tests.calibration.test_calibrate_solves import pose_error, write_touch_session
from tests.flows.support import example_sessions
from tests.health import faults
from umigen.example import rig
from umigen.example.trajectory import T_base_odom
from umigen.io.file_hash import file_sha256
from umigen.io.session_folder import read_calibration


@pytest.fixture(scope="module")
def clean(tmp_path_factory):
    (session,) = example_sessions(tmp_path_factory.mktemp("field"))
    return session


@pytest.fixture(scope="module")
def offset(clean, tmp_path_factory):
    session = faults.copy_session(clean, tmp_path_factory.mktemp("offset") / "demo_0")
    faults.stream_offset(session, 0.040)
    return session


def test_check_prints_the_report_and_exits_1_on_a_failing_session(clean, offset, tmp_path):
    ok = CliRunner().invoke(app, ["check", str(clean)])
    assert ok.exit_code == 0 and "— PASS" in ok.output
    bad = CliRunner().invoke(app, ["check", str(offset), "--json", str(tmp_path / "r.json")])
    assert bad.exit_code == 1 and "| time offset | -40" in bad.output
    assert json.loads((tmp_path / "r.json").read_text())["measurements"]["time_offset_ms"] == pytest.approx(
        -40, abs=2
    )


def test_check_takes_thresholds_from_a_file(offset, tmp_path):
    (tmp_path / "t.yaml").write_text("max_time_offset_ms: 50\n")
    assert (
        CliRunner().invoke(app, ["check", str(offset), "--thresholds", str(tmp_path / "t.yaml")]).exit_code
        == 0
    )
    (tmp_path / "t.yaml").write_text("max_time_ofset_ms: 50\n")
    r = CliRunner().invoke(app, ["check", str(offset), "--thresholds", str(tmp_path / "t.yaml")])
    assert r.exit_code == 2 and "t.yaml: max_time_ofset_ms: Extra inputs are not permitted" in r.output


def test_ingest_refuses_a_failing_session_and_writes_nothing(offset, prefect_api, tmp_path):
    out = tmp_path / "ds"
    params = CollectParams(sessions=[offset], out=str(out), points=256, results=tmp_path / "results")
    with pytest.raises(InputError, match=r"demo_0: health: failed: time offset: poses at t -40"):
        collect(params)
    assert not out.exists()


def test_ingest_goes_on_when_told_and_attaches_the_report(offset, prefect_api, tmp_path):
    from prefect.client.orchestration import get_client
    from prefect.client.schemas.filters import ArtifactFilter, ArtifactFilterFlowRunId

    out = str(tmp_path / "ds")
    params = CollectParams(
        sessions=[offset], out=out, points=256, results=tmp_path / "results", allow_unhealthy=True
    )
    r = collect(params)
    assert r.written == 1 and any("ingested although its health failed (time offset" in n for n in r.notes)
    flt = ArtifactFilter(flow_run_id=ArtifactFilterFlowRunId(any_=[r.flow_run_id]))
    with get_client(sync_client=True) as client:
        reports = {a.key: a.data for a in client.read_artifacts(artifact_filter=flt) if a.type == "markdown"}
    assert reports["health-umigen-example-seed0-demo0"].startswith(
        "# Session health: umigen-example-seed0-demo0 — FAIL"
    )
    lineage = list_versions(out)[-1].lineage
    calibration = offset / "calibration.yaml"
    assert json.loads(lineage["calibrations"]) == {
        str(offset.resolve()): {"path": str(calibration.resolve()), "sha256": file_sha256(calibration)}
    }


def test_calibrate_solves_and_keeps_the_rest_from_an_older_file(clean, tmp_path):
    touches, poses = write_touch_session(tmp_path, 0)
    mount = tmp_path / "mount.yaml"
    mount.write_text(yaml.safe_dump({"translation_m": [0.0, -0.035, -0.18], "rpy_deg": [180.0, 0.0, 0.0]}))
    out = tmp_path / "calibration.yaml"
    args = ["calibrate", "--out", str(out), "--mount", str(mount), "--touches", str(touches)]
    r = CliRunner().invoke(
        app, [*args, "--touch-poses", str(poses), "--from", str(clean / "calibration.yaml")]
    )
    assert r.exit_code == 0, r.output
    assert "T_base_odom: touched points, rigid fit (Kabsch); rms_mm" in r.output
    cal = read_calibration(out)
    assert pose_error(T_base_odom(), cal.T_base_odom.as_array())[0] < 1.0
    np.testing.assert_allclose(cal.T_tracker_ee.as_array(), rig.T_tracker_ee(), atol=1e-12)
    assert cal.T_tracker_cam == read_calibration(clean / "calibration.yaml").T_tracker_cam
    assert cal.solves["T_tracker_cam"].method == "kept from calibration.yaml"
    assert cal.depth_range_m == read_calibration(clean / "calibration.yaml").depth_range_m


def test_calibrate_refuses_a_bad_fit_and_writes_nothing(clean, tmp_path):
    touches, poses = write_touch_session(tmp_path, 0, corrupt=3)
    mount = tmp_path / "mount.yaml"
    mount.write_text(yaml.safe_dump({"T_tracker_ee": rig.T_tracker_ee().tolist()}))
    out = tmp_path / "calibration.yaml"
    r = CliRunner().invoke(
        app,
        ["calibrate", "-o", str(out), "--mount", str(mount), "--touches", str(touches), "--touch-poses",
         str(poses), "--from", str(clean / "calibration.yaml")],
    )  # fmt: skip
    assert r.exit_code == 2 and "touches.csv: T_base_odom: refused: rms_mm" in r.output
    assert not out.exists()


def test_calibrate_names_what_is_missing(tmp_path):
    r = CliRunner().invoke(app, ["calibrate", "-o", str(tmp_path / "c.yaml")])
    assert r.exit_code == 2 and "<command line>: --mount: needed for T_tracker_ee" in r.output


def test_record_plays_a_bag_into_a_session_and_ingests_it(clean, prefect_api, tmp_path, monkeypatch):
    """``umigen record --bag``: the recorder fed by a played-back recording; with ``--dataset`` the
    session is ingested (the fixture's depth is no real scene, so the health check fails and
    ``--allow-unhealthy`` goes on)."""
    from tests.io.test_realsense_record import BAG

    monkeypatch.setenv("PREFECT_API_URL", prefect_api)  # the harness's API, not a server per command
    with np.load(BAG.with_suffix(".npz")) as truth:
        t = truth["depth_timestamp_ms"] / 1000.0
    gripper = tmp_path / "gripper.csv"
    gripper.write_text(f"timestamp_s,width_m\n{t[0] - 0.1!r},0.08\n{t[-1] + 0.1!r},0.02\n")
    args = [
        "record",
        "--bag",
        str(BAG),
        "--gripper",
        f"file:{gripper}",
        "--calibration",
        str(clean / "calibration.yaml"),
    ]
    r = CliRunner().invoke(app, [*args, "--out", str(tmp_path / "s"), "--task", "pick"])
    assert r.exit_code == 0, r.output
    manifest = json.loads((tmp_path / "s" / "session.json").read_text())
    assert manifest["recording"]["complete"] and manifest["session_id"] == "s"
    assert (tmp_path / "s" / "calibration.yaml").read_bytes() == (clean / "calibration.yaml").read_bytes()
    out = tmp_path / "ds"
    refused = CliRunner().invoke(app, [*args, "--out", str(tmp_path / "s2"), "--dataset", str(out)])
    assert refused.exit_code == 2 and "s2: health: failed" in refused.output and not out.exists()
    ok = CliRunner().invoke(
        app, [*args, "--out", str(tmp_path / "s3"), "--dataset", str(out), "--allow-unhealthy"]
    )
    assert ok.exit_code == 0 and f"{out}@1" in ok.output


def test_record_needs_an_out_folder_unless_listing(tmp_path):
    r = CliRunner().invoke(app, ["record"])
    assert r.exit_code == 2 and "--out: required" in r.output
    listed = CliRunner().invoke(app, ["record", "--list"])
    assert listed.exit_code == 0 and listed.output.startswith("librealsense (pyrealsense2) ")
