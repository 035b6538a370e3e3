"""Run LeRobot's and DP3's own readers, each in its own environment (see their tool scripts)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
LEROBOT = ROOT / ".venv-lerobot"
DEMOGEN_PYTHON = ROOT / ".venv-demogen" / "bin" / "python"
HERE = Path(__file__).parent

needs_lerobot = pytest.mark.skipif(
    not (LEROBOT / "lerobot").is_dir(), reason="scripts/setup.sh makes .venv-lerobot"
)
needs_dp3 = pytest.mark.skipif(not DEMOGEN_PYTHON.is_file(), reason="scripts/setup.sh makes .venv-demogen")


def _run(cmd: list[str], env: dict[str, str] | None = None) -> dict:
    done = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=300)
    assert done.returncode == 0, done.stderr[-3000:]
    return json.loads(done.stdout.strip().splitlines()[-1])


def lerobot(verb: str, root: Path) -> dict:
    """``LeRobotDataset`` on ``root`` (``read``), or LeRobot making a dataset there (``write``)."""
    env = {
        **os.environ,
        "PYTHONPATH": str(LEROBOT),
        "HF_HUB_OFFLINE": "1",
        "HF_LEROBOT_HOME": str(root.parent),
    }
    return _run([sys.executable, str(HERE / "lerobot_tool.py"), verb, str(root)], env)


def dp3(path: Path) -> dict:
    """DP3's ``ReplayBuffer.copy_from_path`` on ``path``."""
    return _run([str(DEMOGEN_PYTHON), str(HERE / "dp3_tool.py"), "read", str(path)])
