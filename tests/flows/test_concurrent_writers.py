"""Two real processes generating the same spec into one existing dataset at the same time (separate
results folders) never duplicate a frame: one writes, the other finds its episodes stored."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys

import lance

from flows.generate import generate
from flows.models import GenerateParams
from tests.flows.support import ROOT, child_env, toy_sources, toy_spec

TRIALS = 5
WRITER = """
import json, os, sys, time
from pathlib import Path
import tasks.materialise
from flows.generate import generate
from flows.models import GenerateParams

root, spec, results = Path(sys.argv[1]), Path(sys.argv[2]), Path(sys.argv[3])
materialise = tasks.materialise.materialise


def together(barrier):
    '''Both writers enter the commit at once (each waits for the other, at most 60 s).'''
    barrier.mkdir(exist_ok=True)
    (barrier / str(os.getpid())).touch()
    deadline = time.monotonic() + 60
    while len(list(barrier.iterdir())) < 2 and time.monotonic() < deadline:
        time.sleep(0.005)


out = []
for trial in range(int(sys.argv[4])):
    def synced(*args, _barrier=root / f"barrier-{trial}", **kwargs):
        together(_barrier)
        return materialise(*args, **kwargs)

    tasks.materialise.materialise = synced
    try:
        r = generate(GenerateParams(specs=[spec], out=str(root / f"ds-{trial}"), results=results))
        out.append({"written": r.written, "version": r.version})
    except Exception as err:
        out.append({"error": f"{type(err).__name__}: {err}"})
print(json.dumps(out))
"""


def _duplicates(uri: str) -> list[int]:
    """Duplicate (episode_id, frame) keys of every version of ``uri``'s frames table."""
    ds = lance.dataset(f"{uri}/frames.lance")
    out = []
    for info in ds.versions():
        keys = lance.dataset(f"{uri}/frames.lance", version=info["version"]).to_table(
            columns=["episode_id", "frame"]
        )
        out.append(keys.num_rows - keys.group_by(["episode_id", "frame"]).aggregate([]).num_rows)
    return out


def test_two_runs_of_one_spec_into_one_dataset_never_duplicate_a_frame(prefect_api, tmp_path):
    toy_sources(str(tmp_path / "src"))
    first = toy_spec(tmp_path / "first.yaml", str(tmp_path / "src"), name="first", placements=[{}])
    generate(GenerateParams(specs=[first], out=str(tmp_path / "ds-0"), results=tmp_path / "r"))
    for trial in range(1, TRIALS):  # existing datasets: each holds the first spec's episodes
        shutil.copytree(tmp_path / "ds-0", tmp_path / f"ds-{trial}")
    spec = toy_spec(tmp_path / "spec.yaml", str(tmp_path / "src"), placements=[{"cube": [0.03, 0.0, 0.0]}])
    writers = [
        subprocess.Popen(
            [sys.executable, "-c", WRITER, str(tmp_path), str(spec), str(tmp_path / f"r{w}"), str(TRIALS)],
            env=child_env(prefect_api),
            cwd=ROOT,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        for w in range(2)
    ]
    runs = []
    for w in writers:
        stdout, stderr = w.communicate(timeout=600)
        assert w.returncode == 0, stderr[-3000:]
        runs.append(json.loads(stdout.strip().splitlines()[-1]))
    episodes = 2 * 9  # two sources × one placement × 9 perturbations
    for trial in range(TRIALS):
        uri = str(tmp_path / f"ds-{trial}")
        assert _duplicates(uri) == [0] * len(_duplicates(uri)), f"trial {trial}"
        one, other = sorted((r[trial] for r in runs), key=lambda r: -r.get("written", -1))
        assert one == {"written": episodes, "version": 2}, f"trial {trial}: {runs}"
        assert other == {"written": 0, "version": 2} or "\n" not in other.get("error", "\n"), runs
        lengths = lance.dataset(f"{uri}/episodes.lance").to_table(columns=["length"])["length"]
        assert len(lengths) == 2 * episodes  # the first spec's and this one's, once each
        assert lance.dataset(f"{uri}/frames.lance").count_rows() == sum(lengths.to_pylist())
