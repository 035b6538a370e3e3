"""Interleaved rounds of two tools' timings, their medians and ratios, and the record of each run in
``docs/results/bench.md`` (rendered from ``docs/results/bench.json``, which keeps every recorded run).

A bench script measures its figures with ``interleaved`` (each round runs every side once, alternating
which goes first), makes one ``Figure`` per comparison and, with ``--record``, calls ``record``: the
run is appended to its bench's history (commit, date, machine load, rounds), and ``bench.md`` shows each
bench's latest run in full beside its earlier ones, so a regression between commits is visible.
"""

from __future__ import annotations

import dataclasses
import datetime
import json
import os
import platform
import subprocess
from collections.abc import Callable
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
RECORD_JSON = ROOT / "docs" / "results" / "bench.json"
RECORD = ROOT / "docs" / "results" / "bench.md"


def interleaved(rounds: int, sides: dict[str, Callable[[], float]]) -> dict[str, list[float]]:
    """Each side's seconds over ``rounds`` rounds; a side is called once per round and returns the
    seconds it measured. Round ``r`` runs the sides in turn, reversed on odd rounds, so a load that
    drifts during the run weighs on every side alike."""
    names = list(sides)
    times: dict[str, list[float]] = {n: [] for n in names}
    for r in range(rounds):
        for name in names if r % 2 == 0 else reversed(names):
            times[name].append(sides[name]())
    return times


@dataclasses.dataclass(frozen=True)
class Figure:
    """One measured figure: UMIGen's median beside DemoGen's (None: no DemoGen counterpart), in
    ``unit``; ``speedup`` is DemoGen's median over UMIGen's. Its goal, if any: a speed-up of at least
    ``speedup_goal``, or a value of at most ``max_value`` or at least ``min_value``."""

    name: str
    unit: str
    umigen: float
    demogen: float | None = None
    speedup_goal: float | None = None
    max_value: float | None = None
    min_value: float | None = None

    @property
    def speedup(self) -> float | None:
        return self.demogen / self.umigen if self.demogen is not None else None

    @property
    def met(self) -> bool | None:
        if self.speedup_goal is not None and self.speedup is not None:
            return self.speedup >= self.speedup_goal
        if self.max_value is not None:
            return self.umigen <= self.max_value
        if self.min_value is not None:
            return self.umigen >= self.min_value
        return None

    def goal_text(self) -> str:
        if self.speedup_goal is not None:
            return f"speed-up ≥ {self.speedup_goal:g}×"
        if self.max_value is not None:
            return f"≤ {self.max_value:g} {self.unit}".rstrip()
        return f"≥ {self.min_value:g} {self.unit}".rstrip() if self.min_value is not None else ""

    def line(self) -> str:
        """The figure as one printed line."""
        peer = f"DemoGen {self.demogen:8.3f} {self.unit:9s} " if self.demogen is not None else " " * 27
        ratio = f"×{self.speedup:5.2f} " if self.speedup is not None else " " * 7
        verdict = {True: "met", False: "NOT met", None: ""}[self.met]
        goal = f"(goal {self.goal_text()}: {verdict})" if self.goal_text() else ""
        return f"  {self.name:48s} UMIGen {self.umigen:8.3f} {self.unit:9s} {peer}{ratio}{goal}"


def commit() -> str:
    """The short commit of the working tree, ``+dirty`` when tracked files differ from it."""
    git = ["git", "-C", str(ROOT)]
    head = subprocess.run(
        [*git, "rev-parse", "--short", "HEAD"], capture_output=True, text=True
    ).stdout.strip()
    dirty = subprocess.run([*git, "status", "--porcelain", "-uno"], capture_output=True, text=True).stdout
    return head + ("+dirty" if dirty.strip() else "")


def machine() -> str:
    """The machine in a few words: cores and the 1-minute load when the run started."""
    return f"{platform.machine()}, {os.cpu_count()} cores, load {os.getloadavg()[0]:.1f}"


def write_atomic(path: Path, text: str) -> None:
    """``text`` into ``path``, written whole beside it and then renamed over the old."""
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.write_text(text)
    tmp.replace(path)


def record(bench: str, command: str, about: str, figures: list[Figure], rounds: int, load: str) -> None:
    """Append this run of ``bench`` (its ``command`` line, what it measures: ``about``) to the JSON
    record and render ``bench.md`` from it."""
    runs = json.loads(RECORD_JSON.read_text()) if RECORD_JSON.is_file() else {}
    entry = runs.setdefault(bench, {"command": command, "about": about, "runs": []})
    entry["command"], entry["about"] = command, about
    now = datetime.datetime.now(datetime.UTC)
    entry["runs"].append(
        {
            "commit": commit(),
            "date": now.strftime("%Y-%m-%d %H:%M UTC"),
            "machine": load,
            "rounds": rounds,
            "figures": [dataclasses.asdict(f) for f in figures],
        }
    )
    write_atomic(RECORD_JSON, json.dumps(runs, indent=1, ensure_ascii=False) + "\n")
    write_atomic(RECORD, render(runs))
    print(f"recorded in {RECORD.relative_to(ROOT)}")


def _cell(value: float | None, unit: str = "") -> str:
    return "" if value is None else f"{value:.3g}{' ' + unit if unit else ''}"


def render(runs: dict[str, dict]) -> str:
    """The markdown of every bench's record: its latest run in full, then its history, newest first."""
    out = [
        "# Benchmarks\n",
        "Written by the bench scripts run with `--record` (from `docs/results/bench.json`, which keeps every "
        "recorded run). Each figure is the median of the run's interleaved rounds, UMIGen and DemoGen "
        "measured side by side in the same run on the same machine; `speed-up` is DemoGen's median over "
        "UMIGen's (above 1: UMIGen is faster). `load` is the machine's 1-minute load when the run began.\n",
    ]
    for bench, entry in runs.items():
        last = entry["runs"][-1]
        figures = [Figure(**f) for f in last["figures"]]
        out += [
            f"## {bench}\n",
            f"`{entry['command']}`: {entry['about']}\n",
            f"Latest: commit `{last['commit']}`, {last['date']}, {last['machine']}, "
            f"{last['rounds']} rounds.\n",
            "| figure | UMIGen | DemoGen | speed-up | goal | met |",
            "|---|---|---|---|---|---|",
        ]
        for f in figures:
            met = {True: "yes", False: "**no**", None: ""}[f.met]
            speedup = f"×{f.speedup:.2f}" if f.speedup is not None else ""
            out.append(
                f"| {f.name} | {_cell(f.umigen, f.unit)} | {_cell(f.demogen, f.unit)} | {speedup} | "
                f"{f.goal_text()} | {met} |"
            )
        names = [f.name for f in figures]
        out += ["", "History (UMIGen's figure, speed-up over DemoGen in brackets):\n"]
        out += ["| date | commit | load | " + " | ".join(names) + " |", "|---|---|---|" + "---|" * len(names)]
        for run in reversed(entry["runs"]):
            by_name = {f["name"]: Figure(**f) for f in run["figures"]}
            cells = []
            for n in names:
                f = by_name.get(n)
                cells.append(
                    ""
                    if f is None
                    else _cell(f.umigen) + (f" (×{f.speedup:.2f})" if f.speedup is not None else "")
                )
            load = run["machine"].rsplit("load ", 1)[-1]
            out.append(f"| {run['date']} | `{run['commit']}` | {load} | " + " | ".join(cells) + " |")
        out.append("")
    return "\n".join(out)
