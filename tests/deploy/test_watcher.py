"""The inbox watcher: settled session folders are ingested once (collect flow), bad ones reported."""

from __future__ import annotations

import shutil

import deploy.watcher
from deploy.watcher import Inbox, ingest_ready
from flows.models import CollectResult
from schemas.errors import InputError
from tests.flows.support import example_sessions


def test_a_session_is_taken_once_settled_and_once_per_content(tmp_path):
    inbox = Inbox(tmp_path)
    (tmp_path / "s1").mkdir()
    (tmp_path / "s1" / "session.json").write_text("{}")
    (tmp_path / "not-a-session").mkdir()
    assert inbox.ready() == []  # first sight: maybe still being written
    [(folder, digest)] = inbox.ready()
    assert folder == tmp_path / "s1"
    inbox.mark(folder, digest)
    assert inbox.ready() == [] and Inbox(tmp_path).ready(settle=False) == []  # remembered on disk
    (tmp_path / "s1" / "poses.csv").write_text("changed")
    assert [f for f, _ in inbox.ready(settle=False)] == [tmp_path / "s1"]


def test_ready_sessions_are_ingested_and_a_broken_one_is_reported(tmp_path, prefect_api):
    inbox_dir = tmp_path / "inbox"
    good = example_sessions(inbox_dir)[0]
    broken = inbox_dir / "broken"
    shutil.copytree(good, broken)
    (broken / "frames.csv").write_text("frame,timestamp_s\n0,1.0\n0,2.0\n")
    out = ingest_ready(
        Inbox(inbox_dir), str(tmp_path / "recorded"), results=tmp_path / "results", settle=False
    )
    errors = [o for o in out if isinstance(o, InputError)]
    done = [o for o in out if isinstance(o, CollectResult)]
    assert len(errors) == 1 and "broken/frames.csv: frame:" in str(errors[0])
    assert [r.episode_ids for r in done] == [["umigen-example-seed0-demo0"]]
    assert ingest_ready(Inbox(inbox_dir), str(tmp_path / "recorded"), settle=False) == []


def test_a_session_failing_for_another_reason_is_reported_and_the_watcher_goes_on(tmp_path, monkeypatch):
    (tmp_path / "s1").mkdir()
    (tmp_path / "s1" / "session.json").write_text("{}")

    def disk_full(params):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(deploy.watcher, "collect", disk_full)
    (out,) = ingest_ready(Inbox(tmp_path), str(tmp_path / "recorded"), settle=False)
    assert isinstance(out, OSError) and out.errno == 28
    assert ingest_ready(Inbox(tmp_path), str(tmp_path / "recorded"), settle=False) == []  # not retried


def test_a_session_folder_linked_from_outside_the_inbox_is_refused_and_not_ingested(tmp_path, prefect_api):
    outside = example_sessions(tmp_path / "elsewhere")[0]  # a good session, but not in the inbox
    inbox_dir = tmp_path / "inbox"
    inbox_dir.mkdir()
    (inbox_dir / "linked").symlink_to(outside, target_is_directory=True)
    recorded = tmp_path / "recorded"
    (out,) = ingest_ready(Inbox(inbox_dir), str(recorded), results=tmp_path / "results", settle=False)
    assert isinstance(out, InputError)
    assert (
        str(out) == f"{inbox_dir / 'linked'}: <folder>: a link to {outside}, outside the inbox: not ingested"
    )
    assert not recorded.exists()
    assert ingest_ready(Inbox(inbox_dir), str(recorded), settle=False) == []  # reported once
