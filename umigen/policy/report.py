"""Evaluation reports on disk and as the paper's tables.

``eval_report.json`` is the ``EvalReport`` itself; ``eval_report.md`` its task × arm table of success
counts (Table 2's layout). ``comparison_table`` puts several checkpoints side by side as success rates on
one arm (Table 1's layout: W-DP3 | G-DP3 | W-IDP3).
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

from schemas.policy import EvalReport
from umigen.io.atomic import write_atomic

REPORT_JSON = "eval_report.json"
REPORT_MD = "eval_report.md"


def write_report(report: EvalReport, out_dir: Path) -> Path:
    """Write ``eval_report.json`` and ``eval_report.md`` into ``out_dir`` (each whole: a temporary
    sibling renamed over the old); returns the JSON path."""
    write_atomic(out_dir / REPORT_MD, report.to_markdown() + "\n")
    return write_atomic(out_dir / REPORT_JSON, report.model_dump_json(indent=2))


def read_report(path: Path) -> EvalReport:
    return EvalReport.model_validate_json(path.read_text())


def comparison_table(reports: Mapping[str, EvalReport], robot: str) -> str:
    """Success rates (%) per task (rows) of each named report (columns) on ``robot``."""
    names = list(reports)
    tasks = list(dict.fromkeys(t for r in reports.values() for t in r.tasks))
    head = "| Task | " + " | ".join(names) + " |"
    rule = "|---|" + "---|" * len(names)
    rows = []
    for task in tasks:
        cells = []
        for name in names:
            report = reports[name]
            cells.append(f"{100 * report.cell(task, robot).rate:.1f}%" if task in report.tasks else "–")
        rows.append(f"| {task} | " + " | ".join(cells) + " |")
    return "\n".join([head, rule, *rows])
