"""Prefect artifacts of a run: fan-out progress, a table of what was generated, a markdown summary, the
annotation generation used, pictures, and on failure the input at fault."""

from __future__ import annotations

import base64
import contextlib
import re
from collections.abc import Iterator, Sequence
from typing import Any
from uuid import UUID

from prefect.artifacts import (
    create_markdown_artifact,
    create_progress_artifact,
    create_table_artifact,
    update_progress_artifact,
)

from flows.runtime import synchronous
from schemas.annotation import Annotation, AnnotationSet
from schemas.errors import InputError


class FanoutProgress:
    """A progress artifact (percent of ``total`` branches done), updated as each finishes."""

    def __init__(self, key: str, total: int, description: str) -> None:
        self.total, self.done = max(total, 1), 0
        self.id: UUID = synchronous(create_progress_artifact(progress=0.0, key=key, description=description))

    def advance(self) -> None:
        self.done += 1
        update_progress_artifact(self.id, progress=100.0 * self.done / self.total)


def table(key: str, rows: Sequence[dict[str, Any]], description: str) -> None:
    create_table_artifact(key=key, table=list(rows), description=description)


def key(*parts: str) -> str:
    """An artifact key from ``parts``: lowercase letters, digits and dashes only, as Prefect requires."""
    return re.sub(r"[^a-z0-9-]+", "-", "-".join(parts).lower()).strip("-")


def markdown(key: str, text: str, description: str) -> None:
    create_markdown_artifact(key=key, markdown=text, description=description)


def summary(key: str, title: str, fields: dict[str, Any], extra: str = "") -> None:
    """A markdown artifact: ``title`` then a two-column table of ``fields`` (and ``extra`` below)."""
    lines = [f"# {title}", "", "| | |", "|---|---|"]
    lines += [f"| {k} | `{v}` |" for k, v in fields.items()]
    create_markdown_artifact(
        key=key, markdown="\n".join([*lines, "", extra]).strip() + "\n", description=title
    )


def annotation(spec_name: str, annotations: list[Annotation]) -> None:
    """A markdown artifact ``annotation-<spec name>``: each episode's stages, then the annotation as the
    ``AnnotationSet`` JSON ``umigen annotate`` writes (to save, edit and give as ``annotation: {file}``)."""
    lines = [f"# Annotation of spec {spec_name}", "", "| episode | stages |", "|---|---|"]
    for ann in annotations:
        stages = ", ".join(
            f"{s.kind}{f' {s.object}' if s.object else ''} [{s.start}, {s.end})" for s in ann.stages
        )
        lines.append(f"| {ann.episode_id} | {stages} |")
    text = AnnotationSet(annotations=annotations).model_dump_json(indent=2)
    key = "annotation-" + re.sub(r"[^a-z0-9-]+", "-", spec_name.lower())
    create_markdown_artifact(
        key=key,
        markdown="\n".join([*lines, "", "```json", text, "```", ""]),
        description=f"the annotation of spec {spec_name}",
    )


def picture(key: str, title: str, png: bytes, caption: str = "") -> None:
    """A markdown artifact showing one PNG (embedded, so the dashboard needs no file server)."""
    data = base64.b64encode(png).decode("ascii")
    markdown = f"# {title}\n\n![{title}](data:image/png;base64,{data})\n\n{caption}\n"
    create_markdown_artifact(key=key, markdown=markdown, description=title)


@contextlib.contextmanager
def failure(key: str, what: str) -> Iterator[None]:
    """On an error, a markdown artifact naming the input at fault (file, field, message for bad input),
    then the error goes on."""
    try:
        yield
    except Exception as err:
        fields = (
            {"input at fault": err.file, "field": err.field, "problem": err.message}
            if isinstance(err, InputError)
            else {"error": type(err).__name__, "problem": str(err).splitlines()[0] if str(err) else ""}
        )
        summary(key, f"{what} failed", fields)
        raise
