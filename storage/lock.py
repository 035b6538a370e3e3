"""One writer at a time per dataset: a lease held while a materialisation reads, writes and commits.

Lance merges two concurrent commits that insert the same new keys as compatible (lance#8949): two runs
writing the same episodes into one dataset would each add every frame. So every write (materialise,
restore, repair) first takes the dataset's writer lease, and reads what the dataset holds only once it
has it: the second of two concurrent runs then finds the first one's episodes stored and writes nothing.

The lease is a config entry (``umigen.writer``) of a small Lance table beside the dataset's two tables,
``<uri>/_writer.lance``, taken and given back with ``UpdateConfig`` commits. Lance refuses an
``UpdateConfig`` that raced another one (the commit names the version it read), so taking the lease is
a compare-and-swap on the object store itself, local folders and S3 alike. The holder names its host,
process (id and start time) and an expiry that a thread renews while it writes. A lease is free when it
was given back, when its holder's process on this host is gone (a killed writer frees it at once), or
when a holder on another host let it expire (``LEASE_S`` after its last renewal).
"""

from __future__ import annotations

import contextlib
import dataclasses
import json
import os
import socket
import threading
import time
import uuid
from pathlib import Path

import lance
import pyarrow as pa
from lance.commit import CommitConflictError

from schemas.errors import ConflictError
from storage.lance_api import create_transaction, open_table
from storage.location import storage_options, table_uri

WRITER = "_writer.lance"
KEY = "umigen.writer"
LEASE_S = 120.0
WAIT_S = 600.0
POLL_S = (0.02, 1.0)
"""First and longest wait between two looks at a held lease (doubling: few requests to a store)."""


class DatasetBusyError(ConflictError):
    """Another writer held the dataset for longer than this one would wait."""


class LeaseLostError(ConflictError):
    """The lease expired and another writer took it: this writer commits nothing more."""


@dataclasses.dataclass(frozen=True)
class Holder:
    """Who holds a lease: a token per taking, the host and process (id, start time), its expiry."""

    token: str
    host: str
    pid: int
    started: str
    expires: float

    @classmethod
    def me(cls, token: str) -> Holder:
        pid = os.getpid()
        return cls(token, socket.gethostname(), pid, _start_time(pid), time.time() + LEASE_S)

    def alive(self) -> bool:
        """Whether the lease still binds others: its process runs (on this host), or it has not expired."""
        if self.host == socket.gethostname():
            return _start_time(self.pid) == self.started
        return time.time() < self.expires

    def __str__(self) -> str:
        return f"process {self.pid} on {self.host}"


def _start_time(pid: int) -> str:
    """The start time of process ``pid`` (clock ticks since boot; '' if no such process), so a reused
    process id does not pass for the holder."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        try:
            os.kill(pid, 0)
        except ProcessLookupError:
            return ""
        except PermissionError:
            pass
        return "alive"  # no /proc: only whether it runs
    return stat.rsplit(")", 1)[1].split()[19]


def _holder(ds: lance.LanceDataset) -> Holder | None:
    text = ds.config().get(KEY)
    return Holder(**json.loads(text)) if text else None


def _open_or_create(uri: str) -> lance.LanceDataset:
    """The lease table at ``uri``, created (one row, no lease) if absent; a lost creation race opens
    the winner's."""
    with contextlib.suppress(FileNotFoundError, ValueError, OSError):
        return open_table(uri)
    txn = create_transaction(uri, pa.Table.from_pylist([{"lease": 0}]))
    try:
        return lance.LanceDataset.commit(uri, txn, max_retries=0, storage_options=storage_options(uri))
    except OSError:
        return open_table(uri)


class WriterLease:
    """``with WriterLease(uri):`` holds dataset ``uri``'s writer lease for the block (see the module).

    Waits up to ``wait_s`` for another holder (``DatasetBusyError`` then); ``check()`` raises
    ``LeaseLostError`` when the lease expired and another writer took it: call it before each commit.
    """

    def __init__(self, uri: str, wait_s: float = WAIT_S) -> None:
        self.uri = table_uri(uri, WRITER)
        self.dataset = uri
        self.wait_s = wait_s
        self.token = uuid.uuid4().hex
        self._version = 0
        self._lost: str | None = None
        self._commit_lock = threading.Lock()
        self._stop = threading.Event()
        self._renewer: threading.Thread | None = None

    def __enter__(self) -> WriterLease:
        self._take()
        self._renewer = threading.Thread(target=self._renew, name="umigen-writer-lease", daemon=True)
        self._renewer.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self._stop.set()
        if self._renewer is not None:
            self._renewer.join()
        with self._commit_lock, contextlib.suppress(CommitConflictError):
            if self._lost is None:
                self._set(None)

    def check(self) -> None:
        if self._lost is not None:
            raise LeaseLostError(
                f"{self.dataset}: writer lease lost to {self._lost}: nothing more was committed"
            )

    def _set(self, holder: Holder | None) -> None:
        """Commit the lease entry (None: give it back) on top of the version this lease last saw."""
        value = json.dumps(dataclasses.asdict(holder)) if holder is not None else None
        op = lance.LanceOperation.UpdateConfig(
            config_updates=lance.LanceOperation.UpdateMap(updates={KEY: value})
        )
        ds = lance.LanceDataset.commit(
            self.uri, op, read_version=self._version, storage_options=storage_options(self.uri)
        )
        self._version = ds.version

    def _take(self) -> None:
        deadline, wait = time.monotonic() + self.wait_s, POLL_S[0]
        while True:
            ds = _open_or_create(self.uri)
            holder = _holder(ds)
            if holder is None or not holder.alive():
                self._version = ds.version
                with contextlib.suppress(CommitConflictError):  # another writer moved first: look again
                    self._set(Holder.me(self.token))
                    return
            elif time.monotonic() > deadline:
                raise DatasetBusyError(f"{self.dataset}: another writer ({holder}) holds it; try again later")
            else:
                time.sleep(wait)
                wait = min(2 * wait, POLL_S[1])

    def _renew(self) -> None:
        while not self._stop.wait(LEASE_S / 3) and self.renew():
            pass

    def renew(self) -> bool:
        """Push the expiry on; False (and ``check`` raises from now on) when another writer took the
        lease meanwhile."""
        with self._commit_lock:
            try:
                self._set(Holder.me(self.token))
            except CommitConflictError:
                self._lost = str(_holder(open_table(self.uri)) or "another writer")
                return False
        return True
