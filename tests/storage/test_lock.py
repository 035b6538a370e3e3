"""The writer lease: a live holder makes others wait, a killed one frees it at once, an expired one on
another host is taken over, and a holder that lost it commits nothing more."""

from __future__ import annotations

import dataclasses
import json
import os
import signal
import subprocess
import sys
import time

import lance
import pytest

from schemas.errors import ConflictError
from storage.lock import KEY, WRITER, DatasetBusyError, Holder, LeaseLostError, WriterLease
from tests.flows.support import ROOT

HOLD = """
import sys, time
from pathlib import Path
from storage.lock import WriterLease
with WriterLease(sys.argv[1]):
    Path(sys.argv[2]).touch()
    time.sleep(600)
"""


@pytest.fixture
def holder(tmp_path):
    """Another process holding the lease of dataset ``tmp_path / "ds"``."""
    uri, ready = str(tmp_path / "ds"), tmp_path / "holding"
    proc = subprocess.Popen([sys.executable, "-c", HOLD, uri, str(ready)], cwd=ROOT)
    deadline = time.monotonic() + 120
    while not ready.exists():
        assert proc.poll() is None and time.monotonic() < deadline
        time.sleep(0.05)
    yield uri, proc
    if proc.poll() is None:
        proc.kill()
        proc.wait()


def test_a_live_holder_makes_another_writer_wait_then_refuse_in_one_line(holder):
    uri, proc = holder
    with pytest.raises(DatasetBusyError, match=rf"ds: another writer \(process {proc.pid} on .*\) holds it"):
        WriterLease(uri, wait_s=0.5).__enter__()
    assert issubclass(DatasetBusyError, ConflictError)  # the command's exit 4


def test_a_killed_holder_frees_the_lease_at_once(holder):
    uri, proc = holder
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    start = time.monotonic()
    with WriterLease(uri, wait_s=5):
        assert time.monotonic() - start < 5


def _take_over(uri: str, holder: Holder) -> None:
    """Commit ``holder`` as the lease's holder, as a writer on another host would."""
    path = f"{uri}/{WRITER}"
    ds = lance.dataset(path)
    op = lance.LanceOperation.UpdateConfig(
        config_updates=lance.LanceOperation.UpdateMap(updates={KEY: json.dumps(dataclasses.asdict(holder))})
    )
    lance.LanceDataset.commit(path, op, read_version=ds.version)


def test_an_expired_lease_of_another_host_is_taken_over_and_its_holder_commits_nothing_more(tmp_path):
    uri = str(tmp_path / "ds")
    with WriterLease(uri) as mine:
        _take_over(uri, Holder("theirs", "elsewhere", 1, "", time.time() + 60))  # after mine expired
        assert not mine.renew()
        with pytest.raises(LeaseLostError, match="writer lease lost to process 1 on elsewhere"):
            mine.check()
    with pytest.raises(DatasetBusyError, match="process 1 on elsewhere"):
        WriterLease(uri, wait_s=0.2).__enter__()  # theirs has not expired
    _take_over(uri, Holder("theirs", "elsewhere", 1, "", time.time() - 1))
    with WriterLease(uri, wait_s=1) as again:
        again.check()
