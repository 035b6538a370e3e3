"""``umigen eval --placements``: a grid file or ``x,y;x,y`` inside the task's workspace; anything else is
one line naming the file (or flag) and field, and nothing runs."""

from __future__ import annotations

from pathlib import Path

import pytest

from tests.flows.test_cli import umigen


def _eval(tmp_path: Path, *args: str):
    checkpoint = tmp_path / "ckpt"
    checkpoint.mkdir(exist_ok=True)
    out = tmp_path / "report"
    r = umigen(
        "eval",
        "--checkpoint",
        str(checkpoint),
        "--task",
        "Lift",
        "--robot",
        "Panda",
        "--out",
        str(out),
        *args,
    )
    assert r.returncode == 2, r.stderr
    assert len(r.stderr.strip().splitlines()) == 1 and r.stdout == ""
    assert not out.exists()  # nothing ran, nothing written
    return r.stderr.strip()


def test_a_point_outside_the_workspace_names_the_flag_and_the_workspace(tmp_path: Path) -> None:
    line = _eval(tmp_path, "--placements", "0,0;0.2,0.05")
    assert line == (
        "error: <command line>: --placements: point 1 (0.2, 0.05) is outside Lift's workspace "
        "(cube: x in [-0.12, 0.12], y in [-0.12, 0.12] m)"
    )


def test_a_grid_file_point_outside_the_workspace_names_the_file(tmp_path: Path) -> None:
    grid = tmp_path / "grid.yaml"
    grid.write_text("points:\n  - [0.0, 0.0]\n  - [0.05, -0.3]\n")
    assert _eval(tmp_path, "--placements", str(grid)) == (
        f"error: {grid}: points: point 1 (0.05, -0.3) is outside Lift's workspace "
        "(cube: x in [-0.12, 0.12], y in [-0.12, 0.12] m)"
    )


@pytest.mark.parametrize(
    ("text", "field"),
    [
        ("points:\n  - [0.0, 0.0]\n  - [0.1]\n", "points.1: expected [x, y] in metres, got [0.1]"),
        ("points:\n  - [0.0, zero]\n", "points.0.1"),
        ("points: []\n", "points"),
        ("pts:\n  - [0.0, 0.0]\n", "points"),
        ("points: [[0, 0]\n", "<file>"),
    ],
)
def test_a_malformed_grid_file_names_its_field(tmp_path: Path, text: str, field: str) -> None:
    grid = tmp_path / "grid.json"
    grid.write_text(text)
    assert _eval(tmp_path, "--placements", str(grid)).startswith(f"error: {grid}: {field}")


def test_malformed_points_a_missing_file_or_a_task_without_a_workspace(tmp_path: Path) -> None:
    assert _eval(tmp_path, "--placements", "0,0;0.1").startswith(
        "error: <command line>: --placements: point 1: expected x,y in metres, got '0.1'"
    )
    missing = tmp_path / "nowhere.yaml"
    assert (
        _eval(tmp_path, "--placements", str(missing))
        == f"error: {missing}: <file>: placement grid file not found"
    )
    assert _eval(tmp_path, "--placements", "0,0", "--placement-radius", "-0.01").startswith(
        "error: <command line>: --placement-radius: expected metres >= 0"
    )
