"""The paper's Tables 1 and 2 (its simulation benchmark): what each cell is, the paper's numbers, and
the results file every finished cell is written to at once (``docs/results/tables.{json,md}``).

Table 1: on the Panda, W-DP3 (wrist cloud, base frame), G-DP3 (front cloud, base frame) and W-IDP3
(wrist camera's own view, camera frame), each trained on the paper's number of scripted-expert
demonstrations of the task. Table 2: the W-DP3 policy evaluated unchanged on four arms. Recording a cell
rewrites both files atomically under a lock, so runs of disjoint cells may share them.
"""

from __future__ import annotations

import contextlib
import datetime
import fcntl
import os
from collections.abc import Callable, Iterator
from pathlib import Path

from prefect import task

from schemas.experiment import Cell, Table, TablesFile
from umigen.io.atomic import write_atomic

TASKS = ("Lift", "CloseDrawer", "PickPlaceCan", "Stack", "NutAssemblySquare")
"""The paper's tasks, in the order a run takes them (cheapest and most telling first)."""
DEMOS = {"Lift": 50, "CloseDrawer": 50, "Stack": 80, "PickPlaceCan": 150, "NutAssemblySquare": 150}
"""Demonstrations per task (the paper: 50 for Lift and Close Drawer, 80 for Stack, 150 for Can, Square)."""
CONFIGS: dict[str, tuple[str, str, str]] = {
    "W-DP3": ("dp3", "wrist", "base"),
    "G-DP3": ("dp3", "front", "base"),
    "W-IDP3": ("idp3", "wrist", "cam"),
}
"""Table 1's columns: (policy, camera, frame)."""
TRAINED_ON = "Panda"
ARMS = ("Panda", "UR5e", "Kinova3", "IIWA")
"""Table 2's columns; its policy is Table 1's W-DP3, trained on the Panda."""
CROSS_ARM_CONFIG = "W-DP3"
PAPER_TABLE1 = {  # success rate (%) of 30 trials
    "Lift": {"W-DP3": 100.0, "G-DP3": 100.0, "W-IDP3": 100.0},
    "CloseDrawer": {"W-DP3": 100.0, "G-DP3": 100.0, "W-IDP3": 93.3},
    "PickPlaceCan": {"W-DP3": 93.3, "G-DP3": 90.0, "W-IDP3": 86.7},
    "Stack": {"W-DP3": 86.7, "G-DP3": 80.0, "W-IDP3": 83.3},
    "NutAssemblySquare": {"W-DP3": 66.7, "G-DP3": 73.3, "W-IDP3": 66.7},
}
PAPER_TABLE2 = {  # successes of 30
    "Lift": {"Panda": 30, "UR5e": 21, "Kinova3": 28, "IIWA": 30},
    "CloseDrawer": {"Panda": 30, "UR5e": 24, "Kinova3": 24, "IIWA": 29},
    "PickPlaceCan": {"Panda": 27, "UR5e": 17, "Kinova3": 25, "IIWA": 24},
    "Stack": {"Panda": 25, "UR5e": 16, "Kinova3": 14, "IIWA": 22},
    "NutAssemblySquare": {"Panda": 21, "UR5e": 13, "Kinova3": 17, "IIWA": 19},
}
PAPER_TRIALS = 30
COLUMNS: dict[Table, tuple[str, ...]] = {"table1": tuple(CONFIGS), "table2": ARMS}
JSON_FILE, MD_FILE, LOCK_FILE = "tables.json", "tables.md", ".tables.lock"
MISSING_NOTE = "not run yet"


def cell_key(table: Table, task_name: str, column: str) -> str:
    return f"{table}/{task_name}/{column}"


def machine_description(device: str) -> str:
    """``<CPU model>, <n> cores`` (and the device, when it is not the CPU)."""
    model = "unknown CPU"
    with contextlib.suppress(OSError):
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                model = line.split(":", 1)[1].strip()
                break
    cpu = f"{model}, {os.cpu_count()} cores"
    return cpu if device == "cpu" else f"{device} on {cpu}"


def now_utc() -> str:
    return datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds")


@contextlib.contextmanager
def locked(path: Path) -> Iterator[None]:
    """Hold an exclusive lock on the file ``path`` (made if missing) for the block: runs of the tables
    in other processes wait for it (the results files; a task's collection)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    with path.open("a") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(lock, fcntl.LOCK_UN)


def read_tables(out_dir: Path) -> TablesFile:
    """The results recorded under ``out_dir`` (empty tables when there are none yet)."""
    path = out_dir / JSON_FILE
    return TablesFile.model_validate_json(path.read_text()) if path.is_file() else TablesFile()


def _update(out_dir: Path, change: Callable[[TablesFile], None]) -> TablesFile:
    """Apply ``change(TablesFile)`` to the recorded results and rewrite both files, under the lock."""
    with locked(out_dir / LOCK_FILE):
        tables = read_tables(out_dir)
        change(tables)
        write_atomic(out_dir / JSON_FILE, tables.model_dump_json(indent=2) + "\n")
        write_atomic(out_dir / MD_FILE, to_markdown(tables))
    return tables


@task(name="record-cell", task_run_name="record-{table}-{task_name}-{column}")
def record_cell(out_dir: Path, table: Table, task_name: str, column: str, cell: Cell) -> None:
    """Write one finished cell into ``tables.json`` and ``tables.md`` (a missing-note on it is dropped)."""

    def change(tables: TablesFile) -> None:
        getattr(tables, table).setdefault(task_name, {})[column] = cell
        tables.missing.pop(cell_key(table, task_name, column), None)

    _update(out_dir, change)


@task(name="record-missing", task_run_name="record-missing-{task_name}")
def record_missing(out_dir: Path, keys: list[str], reason: str, task_name: str) -> None:
    """Note why the cells ``keys`` (``table/task/column``) have no result."""

    def change(tables: TablesFile) -> None:
        tables.missing.update(dict.fromkeys(keys, reason))

    _update(out_dir, change)


def paper_result(table: Table, task_name: str, column: str) -> str:
    if table == "table1":
        return f"{PAPER_TABLE1[task_name][column]:.1f}%"
    return f"{PAPER_TABLE2[task_name][column]}/{PAPER_TRIALS}"


def all_cells() -> Iterator[tuple[Table, str, str]]:
    """Every cell of both tables: (table, task, column)."""
    for table, columns in COLUMNS.items():
        for task_name in TASKS:
            for column in columns:
                yield table, task_name, column


def _entry(tables: TablesFile, table: Table, task_name: str, column: str) -> str:
    paper = paper_result(table, task_name, column)
    cell = tables.cell(table, task_name, column)
    if cell is None:
        return f"– ({paper})"
    ours = f"{cell.successes}/{cell.trials}"
    return f"**{100 * cell.rate:.1f}%** {ours} ({paper})" if table == "table1" else f"**{ours}** ({paper})"


def _table(tables: TablesFile, table: Table) -> list[str]:
    columns = COLUMNS[table]
    head = ["| Task | " + " | ".join(columns) + " |", "|---|" + "---|" * len(columns)]
    return head + [
        f"| {t} | " + " | ".join(_entry(tables, table, t, c) for c in columns) + " |" for t in TASKS
    ]


def _details(tables: TablesFile) -> list[str]:
    rows = [
        "| cell | result | paper | demos | preset | steps | batch | training (min) | machine | finished |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for table, task_name, column in all_cells():
        c = tables.cell(table, task_name, column)
        if c is not None:
            rows.append(
                f"| {cell_key(table, task_name, column)} | {c.successes}/{c.trials} "
                f"| {paper_result(table, task_name, column)} | {c.demos} | {c.preset} | {c.steps} "
                f"| {c.batch_size} | {c.train_minutes:.1f} | {c.machine} | {c.finished} |"
            )
    return rows


def _missing(tables: TablesFile) -> list[str]:
    lines = [
        f"- `{key}`: {tables.missing.get(key, MISSING_NOTE)}"
        for key in (cell_key(*c) for c in all_cells() if tables.cell(*c) is None)
    ]
    return lines or ["None: every cell is filled."]


def to_markdown(tables: TablesFile) -> str:
    """Both tables (ours in bold, the paper's in brackets), each cell's settings, the missing cells."""
    return "\n".join(
        [
            "# The paper's Tables 1 and 2: the simulation benchmark",
            "",
            "Written by `umigen experiment tables` as each cell finishes (`flows/tables.py`); the JSON",
            "beside this file holds the same cells. Ours in bold, the paper's in brackets; every policy",
            "is trained on scripted-expert Panda demonstrations and evaluated with seeded trials (trial i",
            "resets with seed + i: the same scenes on every arm and for every policy).",
            "",
            "## Table 1: success rate on the Panda",
            "",
            "W-DP3: DP3 on the wrist camera's cloud in the base frame; G-DP3: DP3 on the front camera's",
            "cloud in the base frame; W-IDP3: iDP3 on the wrist camera's own view in the camera frame.",
            "",
            *_table(tables, "table1"),
            "",
            "## Table 2: W-DP3 trained on the Panda, evaluated unchanged on four arms (successes)",
            "",
            *_table(tables, "table2"),
            "",
            "## Cells",
            "",
            *_details(tables),
            "",
            "## Missing cells",
            "",
            *_missing(tables),
            "",
        ]
    )
