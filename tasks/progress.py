"""Progress of long steps, shown by whoever listens (the CLI's rich display); silent by default.

A listener is set per context (``listening``); Prefect runs thread-pool tasks in a copy of the caller's
context, so tasks of a flow the CLI runs in-process report to it. On other workers (Dask) nobody
listens and reports are dropped.
"""

from __future__ import annotations

import contextlib
import contextvars
from collections.abc import Callable, Iterator

Listener = Callable[[str, int, int], None]
"""``(step, done, total)``: ``done`` of ``total`` units of ``step`` are finished."""

_listener: contextvars.ContextVar[Listener | None] = contextvars.ContextVar("umigen_progress", default=None)


def report(step: str, done: int, total: int) -> None:
    listener = _listener.get()
    if listener is not None:
        listener(step, done, total)


@contextlib.contextmanager
def listening(listener: Listener) -> Iterator[None]:
    token = _listener.set(listener)
    try:
        yield
    finally:
        _listener.reset(token)
