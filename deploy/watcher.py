"""Watch an inbox folder for finished session folders and ingest each once (``collect`` flow, which
emits ``umigen.session.collected``).

A subfolder with a ``session.json`` is taken as finished when its digest (every file's name, size
and modification time: cheap enough to take for every folder on every poll) is the same on two polls
in a row (a recorder still writing changes it). What was ingested is remembered, by digest, in
``<inbox>/.umigen-ingested.json``; a session whose files change is ingested again (the ingest task's
content-hash cache then skips a session whose bytes did not change). A folder that is a link to
somewhere outside the inbox is refused (reported once, never ingested); inside a session, the reader
refuses any file that a link takes outside the session folder.
"""

from __future__ import annotations

import hashlib
import json
import time
from pathlib import Path

from flows.collect import collect
from flows.models import CollectParams, CollectResult
from schemas.errors import InputError

STATE_FILE = ".umigen-ingested.json"


def folder_digest(folder: Path) -> str:
    """Hex digest of the name, size and modification time of every file under ``folder``."""
    h = hashlib.sha256()
    for f in sorted(p for p in folder.rglob("*") if p.is_file()):
        st = f.stat()
        h.update(f"{f.relative_to(folder).as_posix()}\0{st.st_size}\0{st.st_mtime_ns}\n".encode())
    return h.hexdigest()


class Inbox:
    """The inbox folder and what of it was ingested already."""

    def __init__(self, root: Path) -> None:
        self.root = root
        self.state_path = root / STATE_FILE
        self.done: dict[str, str] = (
            json.loads(self.state_path.read_text()) if self.state_path.is_file() else {}
        )
        self._last_seen: dict[str, str] = {}

    def ready(self, settle: bool = True) -> list[tuple[Path, str]]:
        """Session folders not ingested yet in their current content (and settled, with ``settle``)."""
        out = []
        for folder in sorted(p for p in self.root.iterdir() if (p / "session.json").is_file()):
            digest = folder_digest(folder)
            previous, self._last_seen[folder.name] = self._last_seen.get(folder.name), digest
            if self.done.get(folder.name) != digest and (not settle or previous == digest):
                out.append((folder, digest))
        return out

    def holds(self, folder: Path) -> bool:
        """Whether ``folder`` lies inside the inbox once links are followed."""
        return folder.resolve().is_relative_to(self.root.resolve())

    def refusal(self, folder: Path) -> InputError:
        return InputError(
            folder, "<folder>", f"a link to {folder.resolve()}, outside the inbox: not ingested"
        )

    def mark(self, folder: Path, digest: str) -> None:
        self.done[folder.name] = digest
        tmp = self.state_path.with_suffix(".tmp")
        tmp.write_text(json.dumps(self.done, indent=1, sort_keys=True))
        tmp.replace(self.state_path)


def ingest_ready(
    inbox: Inbox, out: str, calibration: Path | None = None, results: Path | None = None, settle: bool = True
) -> list[CollectResult | Exception]:
    """Ingest every ready session of ``inbox`` into ``out``, one ``collect`` run each. A session that
    fails (bad input, or any other error: the watcher must outlive one bad session) is reported (its
    exception in the list) and not retried until its files change."""
    out_list: list[CollectResult | Exception] = []
    for folder, digest in inbox.ready(settle):
        params = CollectParams(sessions=[folder], out=out, calibration=calibration, results=results)
        try:
            out_list.append(collect(params) if inbox.holds(folder) else inbox.refusal(folder))
        except Exception as err:  # reported by ``watch``; the next session still runs
            out_list.append(err)
        inbox.mark(folder, digest)
    return out_list


def watch(
    root: Path, out: str, calibration: Path | None = None, results: Path | None = None, poll_s: float = 5.0
) -> None:
    """Poll ``root`` forever, ingesting sessions into ``out`` as they finish."""
    inbox = Inbox(root)
    while True:
        for item in ingest_ready(inbox, out, calibration, results):
            if isinstance(item, InputError):
                print(f"error: {item}", flush=True)
            elif isinstance(item, Exception):
                print(f"error: {type(item).__name__}: {item}", flush=True)
        time.sleep(poll_s)
