"""``umigen experiment tables``: the paper's Tables 1 and 2, cell by cell, re-runs skipping what is done."""

from __future__ import annotations

import json
from pathlib import Path

from typer.testing import CliRunner

from flows.cli import app
from flows.models import TablesParams
from flows.tables import _left
from schemas.experiment import Cell, TablesFile
from tasks import tables
from tests.flows.test_cli import umigen

TINY = ["--tasks", "Lift", "--configs", "W-IDP3", "--demos", "3", "--steps", "20", "--trials", "1"]


def _cell(**kw: object) -> Cell:
    fields = {
        "demos": 50,
        "preset": "cpu",
        "steps": 3000,
        "batch_size": 64,
        "trials": 30,
        "seed": 0,
        "successes": 29,
        "policy": "dp3",
        "camera": "wrist",
        "frame": "base",
        "train_minutes": 17.5,
        "machine": "a CPU",
        "checkpoint": "runs/tables/Lift/W-DP3/checkpoints/003000",
        "dataset": "runs/tables/Lift@sim-Lift-Panda-n50-s0",
        "finished": "2026-12-18T12:00:00+00:00",
    }
    return Cell.model_validate({**fields, **kw})


def test_the_command_has_help_and_refuses_unknown_cells() -> None:
    runner = CliRunner()
    assert "Tables 1 and 2" in runner.invoke(app, ["experiment", "tables", "--help"]).output
    r = umigen("experiment", "tables", "--configs", "X-DP3")
    assert r.returncode == 2 and r.stderr.startswith("error: <command line>: --configs: ")
    assert "expected some of W-DP3, G-DP3, W-IDP3, got X-DP3" in r.stderr


def test_recorded_cells_are_the_json_layout_and_the_markdown_shows_them_beside_the_papers(
    tmp_path: Path,
) -> None:
    tables.record_cell.fn(tmp_path, "table1", "Lift", "W-DP3", _cell())
    tables.record_cell.fn(tmp_path, "table2", "Lift", "UR5e", _cell(successes=22))
    tables.record_missing.fn(tmp_path, ["table1/Stack/G-DP3"], "collection failed: only 3 of 80", "Stack")
    data = json.loads((tmp_path / "tables.json").read_text())
    assert (
        data["table1"]["Lift"]["W-DP3"]["successes"] == 29 and data["table1"]["Lift"]["W-DP3"]["trials"] == 30
    )
    assert data["table2"]["Lift"]["UR5e"]["successes"] == 22
    md = (tmp_path / "tables.md").read_text()
    assert "| Lift | **96.7%** 29/30 (100.0%) | – (100.0%) | – (100.0%) |" in md
    assert "| Lift | – (30/30) | **22/30** (21/30) | – (28/30) | – (30/30) |" in md
    assert "| table1/Lift/W-DP3 | 29/30 | 100.0% | 50 | cpu | 3000 | 64 | 17.5 | a CPU |" in md
    assert "- `table1/Stack/G-DP3`: collection failed: only 3 of 80" in md
    assert "- `table2/Lift/Panda`: not run yet" in md
    # recording the cell later drops its note
    tables.record_cell.fn(tmp_path, "table1", "Stack", "G-DP3", _cell(successes=24))
    assert tables.read_tables(tmp_path).missing == {}


def test_a_cell_is_redone_only_when_its_settings_changed() -> None:
    params = TablesParams(tasks=["Lift"], configs=["W-DP3", "G-DP3"], arms=["UR5e"], demos=50, steps=3000)
    done = TablesFile(
        table1={"Lift": {"W-DP3": _cell(), "G-DP3": _cell(steps=8000)}},
        table2={"Lift": {"Panda": _cell()}},
    )
    assert _left(params, "Lift", done) == {"W-DP3": [("table2", "UR5e")], "G-DP3": [("table1", "G-DP3")]}
    assert _left(params.model_copy(update={"arms": []}), "Lift", done)["W-DP3"] == []


def test_a_tiny_table_end_to_end_then_a_rerun_skips_the_finished_cell(
    prefect_api: str, tmp_path: Path
) -> None:
    """1 task, 1 configuration, 3 demos, 20 steps, 1 trial: collect → train → evaluate → the cell."""
    env = {"PREFECT_API_URL": prefect_api, "UMIGEN_RESULTS_DIR": str(tmp_path / "res")}
    where = ["--work-dir", str(tmp_path / "work"), "--out", str(tmp_path / "out"), "--batch-size", "8"]
    r = umigen("experiment", "tables", *TINY, *where, env=env, timeout=900)
    assert r.returncode == 0, r.stderr[-3000:]
    assert r.stdout.strip().endswith(f"{tmp_path / 'out' / 'tables.md'}: 1 cells recorded, 0 already there")
    recorded = tables.read_tables(tmp_path / "out")
    cell = recorded.cell("table1", "Lift", "W-IDP3")
    assert cell is not None and cell.trials == 1 and cell.successes in (0, 1)
    assert (cell.demos, cell.steps, cell.batch_size, cell.policy, cell.frame) == (3, 20, 8, "idp3", "cam")
    assert cell.checkpoint.endswith("W-IDP3-n3-s20-b8/checkpoints/000020") and cell.train_minutes > 0
    assert recorded.table2 == {}  # W-IDP3 fills no Table 2 cell
    md = (tmp_path / "out" / "tables.md").read_text()
    assert f"| table1/Lift/W-IDP3 | {cell.successes}/1 | 100.0% | 3 | cpu | 20 | 8 |" in md
    log = Path(cell.checkpoint).parents[1] / "train_log.jsonl"
    trained = log.read_text()

    again = umigen("experiment", "tables", *TINY, *where, env=env, timeout=900)
    assert again.returncode == 0, again.stderr[-3000:]
    assert "Lift: every cell recorded" in again.stdout
    assert again.stdout.strip().endswith("0 cells recorded, 1 already there")
    assert tables.read_tables(tmp_path / "out") == recorded and log.read_text() == trained
