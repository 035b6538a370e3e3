"""The ``umigen`` command: help on every verb, one-line errors that write nothing, and a real run."""

from __future__ import annotations

import dataclasses
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml
from PIL import Image
from typer.testing import CliRunner

from flows.cli import _names, app
from schemas.annotation import AnnotationSet
from storage import list_versions, materialise, read_episodes
from tests.flows.support import QUIET, ROOT, example_sessions, toy_sources, toy_spec
from tests.generation.synthetic import GRASP, synthetic_episode
from tests.generation.test_annotation import unseen_cube
from umigen.generation import load_job
from umigen.generation.job import read_annotations

VERBS = [
    [],
    ["ingest"],
    ["annotate"],
    ["generate"],
    ["train"],
    ["eval"],
    ["pipeline"],
    ["serve"],
    ["sim", "collect"],
    ["check"],
    ["calibrate"],
    ["record"],
    ["deploy"],
    ["policy", "export"],
    ["cache", "clean"],
    *[["data", v] for v in ("versions", "tags", "show", "diff", "export", "restore", "check")],
]


def umigen(
    *args: str, env: dict[str, str] | None = None, timeout: float = 300
) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "flows.cli", *args],
        env={**os.environ, **QUIET, "PYTHONPATH": str(ROOT), **(env or {})},
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=timeout,
    )


@pytest.mark.parametrize("verb", VERBS, ids=lambda v: " ".join(v) or "umigen")
def test_every_verb_has_help(verb):
    r = CliRunner().invoke(app, [*verb, "--help"])
    assert r.exit_code == 0 and "Usage" in r.output


def test_help_is_fast_and_imports_no_prefect():
    code = "import sys\nfrom flows.cli import app\nprint('prefect' in sys.modules, 'lance' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, check=True)
    assert out.stdout.split() == ["False", "False"]


@pytest.fixture(scope="module")
def inputs(tmp_path_factory):
    root = tmp_path_factory.mktemp("cli")
    toy_sources(str(root / "src"))
    materialise(str(root / "src"), [synthetic_episode(seed=5)], tag="old")  # version 2 (then 3)
    materialise(str(root / "src"), [synthetic_episode(seed=6)])
    session = example_sessions(root / "sessions")[0]
    no_cal = root / "no-cal"
    no_cal.mkdir()
    for f in session.rglob("*"):
        if f.is_file() and f.name != "calibration.yaml":
            (no_cal / f.relative_to(session)).parent.mkdir(parents=True, exist_ok=True)
            (no_cal / f.relative_to(session)).write_bytes(f.read_bytes())
    good = toy_spec(root / "t.yaml", str(root / "src")).read_text()
    bad = root / "bad.yaml"
    bad.write_text(good.replace("points: 256", "points: -5"))
    missing_zarr = root / "missing-zarr.yaml"
    data = yaml.safe_load(good)
    missing_zarr.write_text(yaml.safe_dump({**data, "source": {"uri": "no.zarr", "format": "dp3-zarr"}}))
    (root / "at-unknown.yaml").write_text(
        yaml.safe_dump({**data, "placements": [{"mug": {"at": [0.5, 0.1]}}]})
    )
    fused = {"enabled": True, "camera": {"mount": "wrist"}, "fill": "fused"}
    (root / "fused-alone.yaml").write_text(yaml.safe_dump({**data, "vao": fused}))
    blind = synthetic_episode()
    blind = dataclasses.replace(
        blind, cam_pose=None, point_cloud_cam=None, meta=blind.meta.model_copy(update={"T_ee_cam": None})
    )
    materialise(str(root / "blind"), [blind])
    no_gripper = {**data, "source": {"uri": str(root / "blind"), "format": "lance"}}
    no_gripper["vao"] = {"enabled": False, "camera": {"mount": "wrist"}}
    (root / "no-gripper.yaml").write_text(yaml.safe_dump(no_gripper))
    unseen = root / "unseen.yaml"  # its only source never shows the cube before the grasp
    materialise(str(root / "unseen"), [unseen_cube(frames=GRASP)])
    auto = {"annotation": {"auto": True}, "source": {"uri": str(root / "unseen"), "format": "lance"}}
    unseen.write_text(
        yaml.safe_dump({k: v for k, v in data.items() if k not in ("objects", "stages")} | auto)
    )
    return {
        "root": root,
        "session": session,
        "no_cal": no_cal,
        "bad": bad,
        "missing_zarr": missing_zarr,
        "unseen": unseen,
        **bad_inputs(root, session, data),
    }


def bad_inputs(root: Path, session: Path, spec: dict) -> dict[str, Path]:
    """Inputs out of bounds (#14): huge or NaN values, reversed ranges, a repeated YAML key, a negative
    gripper width, a PNG declaring a huge image, a zarr whose array needs the pickle codec."""
    out = {}
    cal = yaml.safe_load((session / "calibration.yaml").read_text())
    cal["T_base_odom"][0][3] = 1e300
    out["huge_cal"] = root / "huge-calibration.yaml"
    out["huge_cal"].write_text(yaml.safe_dump(cal))
    for name, change in {
        "reversed": {"vao": {"enabled": False, "depth_range_m": [2.0, 0.1]}},
        "nan": {"placements": [{"cube": [float("nan"), 0.0, 0.0]}]},
        "spacing": {"perturbations": {"count": 9, "spacing_m": float("inf")}},
    }.items():
        out[f"spec_{name}"] = root / f"spec-{name}.yaml"
        out[f"spec_{name}"].write_text(yaml.safe_dump({**spec, **change}))
    out["spec_twice"] = root / "spec-twice.yaml"
    out["spec_twice"].write_text(yaml.safe_dump(spec) + "points: 128\n")
    out["gripper"] = _session_copy(session, root / "gripper")
    rows = (out["gripper"] / "gripper.csv").read_text().splitlines()
    rows[3] = rows[3].split(",")[0] + ",-5"
    (out["gripper"] / "gripper.csv").write_text("\n".join(rows) + "\n")
    out["pose"] = _session_copy(session, root / "pose")
    rows = (out["pose"] / "poses.csv").read_text().splitlines()
    cells = rows[1].split(",")
    rows[1] = ",".join([cells[0], "1e300", *cells[2:]])
    (out["pose"] / "poses.csv").write_text("\n".join(rows) + "\n")
    out["bomb"] = _session_copy(session, root / "bomb")
    Image.new("1", (30000, 30000)).save(out["bomb"] / "depth" / "000001.png")
    out["pickle_zarr"] = root / "pickle.yaml"
    out["pickle_zarr"].write_text(
        yaml.safe_dump({**spec, "source": {"uri": str(pickle_zarr(root / "p.zarr")), "format": "dp3-zarr"}})
    )
    return out


def _session_copy(session: Path, to: Path) -> Path:
    shutil.copytree(session, to)
    return to


def pickle_zarr(path: Path) -> Path:
    """A DP3 zarr whose ``data/action`` is an object array only the pickle codec would decode."""
    import numcodecs
    import zarr

    root = zarr.open_group(str(path), mode="w", zarr_format=2)
    root.require_group("data")["point_cloud"] = np.zeros((4, 8, 6), np.float32)
    root["data"]["state"] = np.zeros((4, 3), np.float32)
    root.require_group("meta")["episode_ends"] = np.array([4], np.int64)
    action = path / "data" / "action"
    action.mkdir()
    meta = {"zarr_format": 2, "shape": [4], "chunks": [4], "dtype": "|O", "compressor": None}
    meta |= {"fill_value": 0, "filters": [{"id": "pickle", "protocol": 5}], "order": "C"}
    (action / ".zarray").write_text(json.dumps(meta))
    (action / "0").write_bytes(numcodecs.Pickle().encode(np.array([1, 2, 3, 4], dtype=object)))
    return path


BAD = {
    "annotate-spec-field": (
        ["annotate", "{bad}", "--out", "{out}"],
        "{bad}: points: Input should be greater than 0",
    ),
    "annotate-out-folder": (
        ["annotate", "{root}/t.yaml", "--out", "{root}"],
        "{root}: --out: is a folder, expected a file to write",
    ),
    "annotate-out-nowhere": (
        ["annotate", "{root}/t.yaml", "--out", "{out}/a.json"],
        "{out}/a.json: --out: folder {out} not found",
    ),
    "annotate-no-object": (
        ["annotate", "{unseen}", "--out", "{out}"],
        "{unseen}: annotation.auto: episode toy: no object within 0.06 m of the end-effector when the "
        "gripper closes (frame 10): the nearest one seen in the frames before the grasp (0-9) is 0.220 m",
    ),
    "spec-field": (
        ["generate", "{bad}", "--out", "{out}"],
        "{bad}: points: Input should be greater than 0",
    ),
    "spec-missing": (
        ["generate", "{root}/nope.yaml", "--out", "{out}"],
        "{root}/nope.yaml: <file>: spec not found",
    ),
    "spec-source": (
        ["generate", "{missing_zarr}", "--out", "{out}"],
        "{missing_zarr}: source.uri: {root}/no.zarr",
    ),
    "runner": (
        ["generate", "{root}/t.yaml", "--out", "{out}", "--runner", "mpi"],
        "<command line>: --runner: expected thread or dask",
    ),
    "tag-taken": (
        ["generate", "{root}/t.yaml", "--out", "{root}/src", "--tag", "old"],
        "{root}/src: --tag: 'old' already names version 2",
    ),
    "session-missing": (
        ["ingest", "{root}/nope", "--out", "{out}"],
        "{root}/nope: <folder>: session folder not found",
    ),
    "calibration": (
        ["ingest", "{no_cal}", "--out", "{out}"],
        "{no_cal}/calibration.yaml: <file>: no calibration",
    ),
    "dataset-missing": (["data", "show", "{out}"], "{out}: <file>: no dataset (folder not found)"),
    "train-missing-version": (
        ["train", "--dataset", "{root}/src@7", "--out", "{out}"],
        "{root}/src: version: no version 7 (versions 1–3; tags: old, sources)",
    ),
    "train-missing-tag": (
        ["train", "--dataset", "{root}/src@kiwi", "--out", "{out}"],
        "{root}/src: version: no tag kiwi (versions 1–3; tags: old, sources)",
    ),
    "train-on-a-session-folder": (
        ["train", "--dataset", "{session}", "--out", "{out}"],
        "{session}: <file>: a session folder, not a dataset: ingest it first "
        "(umigen ingest {session} --out URI)",
    ),
    "point-count-clash": (
        ["generate", "{root}/t.yaml", "--out", "{root}/src"],
        "{root}/t.yaml: points: 256 points per frame, the dataset {root}/src holds 600: "
        "one dataset holds one point count",
    ),
    "export-episode": (
        ["data", "export", "{root}/src", "{root}/x.zarr", "--episode", "zz"],
        "{root}/src: --episode: ",
    ),
    "bad-ref": (["data", "show", "{root}/src@"], "{root}/src@: version: expected URI@<number|tag|latest>"),
    "train-obs": (
        ["train", "--dataset", "{root}/src", "--out", "{out}", "--obs", "side"],
        "<command line>: --obs: expected one of wrist, front, got 'side'",
    ),
    "train-policy": (
        ["train", "--dataset", "{root}/src", "--out", "{out}", "--policy", "act"],
        "<command line>: --policy: expected one of dp3, idp3, got 'act'",
    ),
    "train-front-in-cam": (
        ["train", "--dataset", "{root}/src", "--out", "{out}", "--obs", "front", "--frame", "cam"],
        "<command line>: <root>: the front camera's cloud exists in the base frame only",
    ),
    "eval-checkpoint": (
        ["eval", "--checkpoint", "{out}", "--task", "Lift", "--robots", "Panda,UR5e"],
        "{out}: <file>: checkpoint folder not found",
    ),
    "sim-task": (
        ["sim", "collect", "--task", "Door", "--robot", "Panda", "-n", "1", "--out", "{out}"],
        "<command line>: --task: expected one of Lift, Stack, PickPlaceCan, NutAssemblySquare, CloseDrawer",
    ),
    "eval-robot": (
        ["eval", "--checkpoint", "{root}", "--task", "Lift", "--robots", "Panda,Sawyer"],
        "<command line>: --robots: expected one of Panda, UR5e, Kinova3, IIWA, got 'Sawyer'",
    ),
    "spec-twice": (
        ["generate", "{root}/t.yaml", "{root}/t.yaml", "--out", "{out}"],
        "{root}/t.yaml: name: toy of {root}/src ['toy-0', 'toy-1'] again (also {root}/t.yaml)",
    ),
    "session-twice": (
        ["ingest", "{session}", "{session}", "--out", "{out}"],
        "{session}: session_id: ",
    ),
    "out-under-a-file": (
        ["generate", "{root}/t.yaml", "--out", "{root}/t.yaml/ds"],
        "{root}/t.yaml/ds: --out: lies under the file {root}/t.yaml, expected a dataset folder",
    ),
    "numeric-tag": (
        ["generate", "{root}/t.yaml", "--out", "{out}", "--tag", "7"],
        "{out}: --tag: '7' is a number: URI@7 reads version 7, choose a name",
    ),
    "diff-missing-version": (
        ["data", "diff", "{root}/src", "1", "99"],
        "{root}/src: version: no version 99 (versions 1–3; tags: old, sources)",
    ),
    "pipeline-spec-alone": (
        ["pipeline", "--spec", "{root}/t.yaml", "--work-dir", "{out}"],
        "<command line>: --spec: only with --session",
    ),
    "serve-cron": (
        ["serve", "{root}/t.yaml", "--recorded", "{root}/src", "--out", "{out}", "--cron", "every day"],
        "<command line>: --cron: ",
    ),
    "sim-episodes": (
        ["sim", "collect", "--task", "Lift", "--robot", "Panda", "-n", "0", "--out", "{out}"],
        "<command line>: --episodes: ",
    ),
    "flag-out-of-range": (
        ["generate", "{root}/t.yaml", "--out", "{out}", "--min-episodes-per-task", "0"],
        "<command line>: --min-episodes-per-task: Input should be greater than or equal to 1",
    ),
    "ingest-points": (
        ["ingest", "{session}", "--out", "{out}", "--points", "0"],
        "<command line>: --points: Input should be greater than 0",
    ),
    "absolute-placement-of-an-unknown-object": (
        ["generate", "{root}/at-unknown.yaml", "--out", "{out}"],
        "{root}/at-unknown.yaml: placements.0: unknown object 'mug' (known: ['cube', 'bin'])",
    ),
    "fused-fill-without-occlusion": (
        ["generate", "{root}/fused-alone.yaml", "--out", "{out}"],
        "{root}/fused-alone.yaml: vao.fill: 'fused' needs vao.occlusion: zbuffer",
    ),
    "wrist-spec-without-a-way-to-find-the-gripper": (
        ["generate", "{root}/no-gripper.yaml", "--out", "{out}"],
        "{root}/no-gripper.yaml: gripper_box_cam: rest: static with a wrist camera needs the gripper",
    ),
    "export-over-a-folder": (
        ["data", "export", "{root}/src", "{no_cal}"],
        "{no_cal}: <out>: exists and is not a DP3 zarr",
    ),
    "unknown-scheme": (
        ["ingest", "{session}", "--out", "ftp://host/ds"],
        "ftp://host/ds: --out: cannot reach the object store: Invalid user input: No object store provider",
    ),
    "at-in-a-new-name": (
        ["generate", "{root}/t.yaml", "--out", "{root}/my@data"],
        "{root}/my@data: --out: '@' in a new dataset's name",
    ),
    "version-past-64-bits": (
        ["data", "show", "{root}/src@18446744073709551616"],
        "{root}/src@18446744073709551616: version: 18446744073709551616 is past the largest version",
    ),
    "diff-version-past-64-bits": (
        ["data", "diff", "{root}/src", "1", "99999999999999999999"],
        "{root}/src@99999999999999999999: version: 99999999999999999999 is past",
    ),
    "negative-workers": (
        ["generate", "{root}/t.yaml", "--out", "{out}", "--workers", "-3"],
        "<command line>: --workers: expected at least 1, got -3",
    ),
    "huge-calibration": (
        ["ingest", "{session}", "--out", "{out}", "--calibration", "{huge_cal}"],
        "{huge_cal}: T_base_odom.matrix: translation: 1e+300 is not a translation within ±1000 m",
    ),
    "spec-depth-range-reversed": (
        ["generate", "{spec_reversed}", "--out", "{out}"],
        "{spec_reversed}: vao: depth_range_m: [2.0, 0.1] must satisfy 0 <= near < far",
    ),
    "spec-nan-placement": (
        ["generate", "{spec_nan}", "--out", "{out}"],
        "{spec_nan}: placements.0.cube.0: nan is not a finite number",
    ),
    "spec-infinite-spacing": (
        ["generate", "{spec_spacing}", "--out", "{out}"],
        "{spec_spacing}: perturbations.spacing_m: Input should be a finite number",
    ),
    "spec-key-twice": (
        ["generate", "{spec_twice}", "--out", "{out}"],
        "{spec_twice}: <yaml>: key 'points' given twice (lines ",
    ),
    "negative-gripper-width": (
        ["ingest", "{gripper}", "--out", "{out}"],
        "{gripper}/gripper.csv: line 4.width_m: -5 is outside [0, 1]",
    ),
    "huge-pose": (
        ["ingest", "{pose}", "--out", "{out}"],
        "{pose}/poses.csv: line 2.tx: 1e300 is outside [-1000, 1000]",
    ),
    "png-decompression-bomb": (
        ["ingest", "{bomb}", "--out", "{out}"],
        "{bomb}/depth/000001.png: depth: unreadable image (Image size (900000000 pixels) exceeds limit",
    ),
    "zarr-pickle-codec": (
        ["generate", "{pickle_zarr}", "--out", "{out}"],
        "{root}/p.zarr: data/action: unreadable array (",
    ),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_input_prints_one_line_exits_2_and_writes_nothing(case, inputs, prefect_api):
    args, expected = BAD[case]
    values = {k: str(v) for k, v in inputs.items()} | {"out": str(inputs["root"] / f"out-{case}")}
    before = list_versions(str(inputs["root"] / "src"))
    r = umigen(*(a.format(**values) for a in args), env={"PREFECT_API_URL": prefect_api})
    lines = r.stderr.strip().splitlines()
    assert r.returncode == 2 and len(lines) == 1, r.stderr
    assert lines[0].startswith("error: " + expected.format(**values)), lines[0]
    assert r.stdout == "" and not Path(values["out"]).exists()
    assert not (inputs["root"] / "x.zarr").exists()
    assert list_versions(str(inputs["root"] / "src")) == before


def test_generate_then_every_data_verb(inputs, prefect_api, tmp_path):
    spec = toy_spec(tmp_path / "spec.yaml", str(inputs["root"] / "src"))
    out = str(tmp_path / "ds")
    r = umigen(
        "generate",
        str(spec),
        "--out",
        out,
        "--results",
        str(tmp_path / "res"),
        env={"PREFECT_API_URL": prefect_api},
    )
    assert r.returncode == 0, r.stderr
    assert r.stdout.startswith(f"{out}@1 (tag toy-") and "54 episodes, 54 written" in r.stdout
    tag = r.stdout.split("(tag ")[1].split(")")[0]
    cli = CliRunner()
    versions = cli.invoke(app, ["data", "versions", out])
    assert versions.exit_code == 0 and versions.output.startswith("1\t") and tag in versions.output
    assert cli.invoke(app, ["data", "tags", out]).output == f"{tag}\t1\n"
    show = cli.invoke(app, ["data", "show", f"{out}@{tag}"])
    assert show.output.startswith(f"{out}@1: 54 episodes, 1836 frames") and "from toy-0 p0 q0" in show.output
    export = cli.invoke(
        app, ["data", "export", out, str(tmp_path / "x.zarr"), "--episode", "toy-toy-0-p000-q0"]
    )
    assert export.exit_code == 0 and export.output.endswith(": 1 episodes\n")
    restore = cli.invoke(app, ["data", "restore", out, "1"])
    assert restore.output == f"{out}@2\n"
    assert cli.invoke(app, ["data", "diff", out, "1", "2"]).output == ""


def test_annotate_writes_the_annotation_generation_uses_for_a_spec_to_name(inputs, prefect_api, tmp_path):
    spec, out = inputs["root"] / "t.yaml", tmp_path / "annotations.json"
    r = umigen(
        "annotate", str(spec), "--out", str(out), "--results", str(tmp_path / "res"),
        env={"PREFECT_API_URL": prefect_api},
    )  # fmt: skip
    assert r.returncode == 0, r.stderr
    assert r.stdout == f"{out}: 2 episodes annotated\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["annotations.json", "res"]  # no temporary left
    used = load_job(spec, read_episodes=read_episodes).annotations
    assert read_annotations(out) == AnnotationSet(annotations=used)
    named = yaml.safe_load(spec.read_text())
    named = {k: v for k, v in named.items() if k not in ("objects", "stages")}
    (tmp_path / "named.yaml").write_text(yaml.safe_dump(named | {"annotation": {"file": out.name}}))
    assert load_job(tmp_path / "named.yaml", read_episodes=read_episodes).annotations == used


def test_list_options_take_commas_and_repeats():
    assert _names(["Panda,UR5e", "Kinova3", " IIWA ,"]) == ["Panda", "UR5e", "Kinova3", "IIWA"]


def _servers() -> int:
    ps = subprocess.run(["ps", "-eo", "args"], capture_output=True, text=True).stdout
    return ps.count("prefect.server.api.server:create_app")


def test_without_a_server_the_command_starts_a_temporary_one_and_leaves_nothing_running(inputs, tmp_path):
    spec = toy_spec(tmp_path / "spec.yaml", str(inputs["root"] / "src"))
    before = _servers()
    env = {k: v for k, v in os.environ.items() if k != "PREFECT_API_URL"} | {
        "PREFECT_HOME": str(tmp_path / "home")
    }
    r = subprocess.run(
        [sys.executable, "-m", "flows.cli", "generate", str(spec), "--out", str(tmp_path / "ds")],
        env={**env, **QUIET, "PYTHONPATH": str(ROOT), "UMIGEN_RESULTS_DIR": str(tmp_path / "res")},
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert r.returncode == 0, r.stderr
    assert "54 episodes" in r.stdout and (tmp_path / "res" / "keys").is_dir()
    assert _servers() == before


@pytest.mark.slow
def test_the_bundled_example_pipeline_runs_end_to_end(prefect_api, tmp_path):
    """``umigen pipeline`` as the README runs it (two demos instead of three, to be quicker: two specs of
    one name, one per source, share the dataset and its pictures find each episode's own spec)."""
    r = umigen(
        "pipeline",
        "--work-dir",
        str(tmp_path / "example"),
        "--n-demos",
        "2",
        "--results",
        str(tmp_path / "r"),
        env={"PREFECT_API_URL": prefect_api},
        timeout=900,
    )
    assert r.returncode == 0, r.stderr
    lines = r.stdout.splitlines()
    assert lines[0].startswith(f"collected: {tmp_path / 'example' / 'recorded'}@1 (tag ")
    assert (
        lines[1].startswith(f"generated: {tmp_path / 'example'}@1 (tag kiwi-")
        and "144 episodes, 144 written" in lines[1]
    )


def test_sim_collect_train_and_eval_from_the_command_line(prefect_api, tmp_path):
    """The policy workflow as a user types it: expert demos → W-DP3 → success counts on two arms."""
    env = {"PREFECT_API_URL": prefect_api, "UMIGEN_RESULTS_DIR": str(tmp_path / "res")}
    data, run = str(tmp_path / "lift"), tmp_path / "run"
    collect = ["sim", "collect", "--task", "Lift", "--robot", "Panda", "--episodes", "1", "--out", data]
    r = umigen(*collect, "--points", "128", "--tag", "demo", env=env)
    assert r.returncode == 0, r.stderr
    assert r.stdout.startswith(f"{data}@1 (tag demo): 1 episodes")
    assert "robosuite" not in r.stderr and "Finished in state" not in r.stderr  # quiet unless --verbose
    train = ["train", "--dataset", f"{data}@demo", "--out", str(run), "--obs", "wrist", "--frame", "base"]
    r = umigen(*train, "--steps", "2", "--batch-size", "4", env=env)
    assert r.returncode == 0, r.stderr
    checkpoint = run / "checkpoints" / "000002"
    assert r.stdout.strip() == f"checkpoint: {checkpoint}"
    evaluate = ["eval", "--checkpoint", str(checkpoint), "--task", "Lift", "--robots", "Panda,UR5e"]
    r = umigen(*evaluate, "--trials", "1", "--workers", "1", env=env)
    assert r.returncode == 0, r.stderr
    assert r.stdout.splitlines()[:2] == ["| Task | Panda | UR5e |", "|---|---|---|"]
    assert r.stdout.splitlines()[2].startswith("| Lift | ") and r.stdout.count("/1") == 2


def test_robosuite_s_console_logger_is_off_unless_verbose():
    import logging
    import logging.config

    from flows.runtime import QUIET_LOGGERS, configure_prefect

    logger, environ = logging.getLogger(QUIET_LOGGERS[0]), dict(os.environ)
    record = logger.makeRecord(
        logger.name, logging.WARNING, "robosuite", 1, "No private macro file", (), None
    )
    try:
        configure_prefect(verbose=False)
        logging.config.dictConfig({"version": 1, "disable_existing_loggers": False})  # as Prefect does
        assert not logger.filter(record)
        configure_prefect(verbose=True)
        assert logger.filter(record)
    finally:
        configure_prefect(verbose=True)
        os.environ.clear()
        os.environ.update(environ)


def test_a_failing_command_prints_only_its_error_line_and_a_passing_one_its_warnings_one_line_each(capsys):
    import warnings

    import typer

    from flows.cli_support import user_errors
    from schemas import InputError

    with pytest.raises(typer.Exit), user_errors():
        np.float64(1e300) * np.float64(1e300)  # numpy's RuntimeWarning: overflow
        warnings.warn("a warning\nover two lines", UserWarning, stacklevel=1)
        raise InputError("calibration.yaml", "T_base_odom", "too far")
    assert capsys.readouterr().err == "error: calibration.yaml: T_base_odom: too far\n"
    with user_errors():
        warnings.warn("a cached result was computed again\n(truncated)", UserWarning, stacklevel=1)
    assert capsys.readouterr().err == "warning: a cached result was computed again (truncated)\n"
