"""A new user's first session, through the installed ``umigen`` command, from examples/: the
hand-written session → ingest → the quick spec → generate → a picture → export in both formats →
loaded by LeRobot's and DP3's own readers → query and lineage → (slow) train 20 steps → eval 1 trial
→ the checkpoint's lineage back to the session's calibration file. docs/README.md lists the same steps."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from PIL import Image

from tests.interop.readers import dp3, lerobot, needs_dp3, needs_lerobot

ROOT = Path(__file__).resolve().parents[2]
UMIGEN = Path(sys.executable).parent / "umigen"
GENERATED = "kiwi-quick-kiwi_demo-p000-q0"


class Checkout:
    """A copy of examples/ in a fresh folder, where every command runs."""

    def __init__(self, root: Path, api: str) -> None:
        self.root, self.api = root, api

    def umigen(self, *args: str) -> str:
        env = {**os.environ, "PREFECT_API_URL": self.api}
        done = subprocess.run(
            [str(UMIGEN), *args], cwd=self.root, env=env, capture_output=True, text=True, timeout=600
        )
        assert done.returncode == 0, f"umigen {' '.join(args)}: {done.stderr[-3000:]}"
        return done.stdout


@pytest.fixture(scope="module")
def user(tmp_path_factory, prefect_api) -> Checkout:
    root = tmp_path_factory.mktemp("user")
    shutil.copytree(ROOT / "examples", root / "examples")
    me = Checkout(root, prefect_api)
    out = me.umigen(
        "ingest",
        "examples/session/kiwi_demo",
        "--out",
        "runs/examples/recorded",
        "--points",
        "1024",
        "--no-events",
    )
    assert out.startswith("runs/examples/recorded@1 ") and "kiwi_demo (1 written)" in out
    out = me.umigen("generate", "examples/specs/kiwi_quick.yaml", "--out", "runs/examples/generated")
    assert out.startswith("runs/examples/generated@1 ") and "2 episodes, 2 written" in out
    return me


def test_the_generated_episode_can_be_seen(user):
    out = user.umigen(
        "viz", "episode", "runs/examples/generated", "--episode", GENERATED, "--out", "pictures/pair.png"
    )
    assert out.startswith("pictures/pair.png: ")
    assert Image.open(user.root / "pictures" / "pair.png").size == (960, 416)


@needs_lerobot
@needs_dp3
def test_both_exports_load_in_their_own_tools(user):
    user.umigen(
        "data", "export", "runs/examples/generated", "--format", "lerobot", "--out", "exports/lerobot"
    )
    user.umigen(
        "data",
        "export",
        "runs/examples/generated",
        "--format",
        "dp3-zarr",
        "--frame",
        "cam",
        "--out",
        "exports/kiwi.zarr",
    )
    seen = lerobot("read", user.root / "exports" / "lerobot")
    assert (
        seen["episodes"] == 2
        and seen["frames"] == 78
        and seen["shapes"]["observation.point_cloud"] == [1024, 6]
    )
    buffer = dp3(user.root / "exports" / "kiwi.zarr")
    assert buffer["episodes"] == 2 and buffer["episode_ends"] == [39, 78]
    assert buffer["attrs"]["umigen"]["frame"] == "cam"


def test_questions_and_lineage_of_the_generated_version(user):
    rows = json.loads(
        user.umigen("data", "query", "runs/examples/generated", "--where", "placement_id = 1", "--json")
    )
    assert [r["episode_id"] for r in rows] == ["kiwi-quick-kiwi_demo-p001-q0"]
    tree = json.loads(user.umigen("data", "lineage", "runs/examples/generated@1", "--json"))
    (spec,) = tree["from"]
    assert spec["name"].endswith("examples/specs/kiwi_quick.yaml") and spec["now"] == "unchanged"
    (session,) = spec["from"][0]["from"]
    assert session["name"].endswith("examples/session/kiwi_demo")
    assert session["from"][0]["name"].endswith("kiwi_demo/calibration.yaml")


@pytest.mark.slow
def test_train_20_steps_evaluate_one_trial_and_trace_the_policy_back(user):
    out = user.umigen(
        "train",
        "--dataset",
        "runs/examples/generated",
        "--out",
        "runs/policy",
        "--steps",
        "20",
        "--batch-size",
        "8",
    )
    assert out.strip() == "checkpoint: runs/policy/checkpoints/000020"
    report = user.umigen(
        "eval",
        "--checkpoint",
        "runs/policy/checkpoints/000020",
        "--task",
        "Lift",
        "--robots",
        "Panda",
        "--trials",
        "1",
    )
    assert "| Lift |" in report and "/1 |" in report
    lineage = user.umigen("data", "lineage", "runs/policy")
    assert lineage.splitlines()[0].startswith("checkpoint ") and "└ calibration " in lineage
