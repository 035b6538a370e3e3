"""Prefect artifacts of a run: fan-out progress, a table of what was generated, a markdown summary."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any
from uuid import UUID

from prefect.artifacts import (
    create_markdown_artifact,
    create_progress_artifact,
    create_table_artifact,
    update_progress_artifact,
)


class FanoutProgress:
    """A progress artifact (percent of ``total`` branches done), updated as each finishes."""

    def __init__(self, key: str, total: int, description: str) -> None:
        self.total, self.done = max(total, 1), 0
        self.id: UUID = create_progress_artifact(progress=0.0, key=key, description=description)

    def advance(self) -> None:
        self.done += 1
        update_progress_artifact(self.id, progress=100.0 * self.done / self.total)


def table(key: str, rows: Sequence[dict[str, Any]], description: str) -> None:
    create_table_artifact(key=key, table=list(rows), description=description)


def summary(key: str, title: str, fields: dict[str, Any], extra: str = "") -> None:
    """A markdown artifact: ``title`` then a two-column table of ``fields`` (and ``extra`` below)."""
    lines = [f"# {title}", "", "| | |", "|---|---|"]
    lines += [f"| {k} | `{v}` |" for k, v in fields.items()]
    create_markdown_artifact(
        key=key, markdown="\n".join([*lines, "", extra]).strip() + "\n", description=title
    )
