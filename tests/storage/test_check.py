"""``umigen data check``: it finds what writers without the writer lease left behind (duplicate keys,
as two concurrent runs of the code before it wrote them), and ``--repair`` fixes it."""

from __future__ import annotations

import dataclasses

import lance
import pyarrow as pa
import pyarrow.compute as pc
from typer.testing import CliRunner

from flows.cli import app
from storage import materialise, read_episodes
from storage.arrow_codec import EPISODES_SCHEMA, episode_row, frames_table
from storage.write import EPISODE_KEY, FRAME_KEYS, FRAMES_VERSION_KEY, content_hash, stored_hashes
from tests.storage.test_materialise import make_episode


def _racing_merges(uri: str, tables: list[pa.Table], keys: list[str], props: list[dict[str, str]]) -> None:
    """Merge-inserts of ``tables`` all planned on the same version, then committed in order: what
    concurrent writers of the protocol before the writer lease did (``storage.write.merge_commit`` as it
    was), which Lance accepts as compatible when they insert the same new keys (lance#8949)."""
    ds = lance.dataset(uri)
    txns = []
    for table, p in zip(tables, props, strict=True):
        builder = ds.merge_insert(keys).when_matched_update_all().when_not_matched_insert_all()
        txn, _ = builder.execute_uncommitted(table)
        txns.append(dataclasses.replace(txn, transaction_properties={**txn.transaction_properties, **p}))
    for txn in txns:
        lance.LanceDataset.commit(uri, txn, read_version=ds.version)


def race(uri: str, writers: list[list], episodes_order: list[int]) -> None:
    """Writers (each a list of episodes) whose frames commits race in order, then whose episodes
    commits race in ``episodes_order``, each naming its own frames version."""
    base = lance.dataset(f"{uri}/frames.lance").version
    frames = [pa.concat_tables([frames_table(e) for e in eps]) for eps in writers]
    _racing_merges(f"{uri}/frames.lance", frames, FRAME_KEYS, [{}] * len(writers))
    rows = [
        pa.Table.from_pylist(
            [episode_row(e, None, base + 1 + w, content_hash(e)) for e in writers[w]], schema=EPISODES_SCHEMA
        )
        for w in episodes_order
    ]
    props = [{FRAMES_VERSION_KEY: str(base + 1 + w)} for w in episodes_order]
    _racing_merges(f"{uri}/episodes.lance", rows, [EPISODE_KEY], props)


def _keys(uri: str) -> list[tuple[str, int]]:
    t = lance.dataset(f"{uri}/frames.lance").to_table(columns=FRAME_KEYS)
    return list(zip(t["episode_id"].to_pylist(), t["frame"].to_pylist(), strict=True))


def test_check_finds_the_duplicates_two_racing_writers_left_and_repair_removes_them(tmp_path):
    uri = str(tmp_path / "ds")
    materialise(uri, [make_episode("a")])
    new = [make_episode("b", seed=1), make_episode("c", T=7, seed=2)]
    race(uri, [new, new], episodes_order=[0, 1])  # two runs of the same spec
    assert len(_keys(uri)) == 5 + 2 * (5 + 7)  # every frame of b and c twice
    cli = CliRunner()
    found = cli.invoke(app, ["data", "check", uri])
    assert found.exit_code == 1
    assert found.output.splitlines() == [
        "duplicate keys: b: 5 extra frame rows",
        "duplicate keys: c: 7 extra frame rows",
        "duplicate episode rows: b: 1 extra",
        "duplicate episode rows: c: 1 extra",
    ]
    repaired = cli.invoke(app, ["data", "check", uri, "--repair"])
    assert repaired.exit_code == 0, repaired.output
    assert repaired.output.splitlines()[:2] == ["deduplicated: b", "deduplicated: c"]
    keys = _keys(uri)
    assert len(keys) == len(set(keys)) == 5 + 5 + 7
    assert cli.invoke(app, ["data", "check", uri]).output.startswith("ok: version ")
    back = {e.meta.episode_id: e for e in read_episodes(uri)}
    assert sorted(back) == ["a", "b", "c"]
    for e in new:
        assert (
            content_hash(back[e.meta.episode_id]) == content_hash(e) == stored_hashes(uri)[e.meta.episode_id]
        )
    assert materialise(uri, new).episodes_written == 0  # what is stored is trusted again


def test_repair_rolls_back_frames_committed_without_their_episodes(tmp_path):
    uri = str(tmp_path / "ds")
    first = make_episode("a")
    materialise(uri, [first])
    killed = make_episode("a", seed=9)  # a writer killed after its frames commit
    _racing_merges(f"{uri}/frames.lance", [frames_table(killed)], FRAME_KEYS, [{"umigen.episodes": '["a"]'}])
    cli = CliRunner()
    found = cli.invoke(app, ["data", "check", uri])
    assert found.exit_code == 1
    assert found.output == "unpaired version: 2: frames committed without their episodes\n"
    repaired = cli.invoke(app, ["data", "check", uri, "--repair"])
    assert repaired.output.splitlines() == [
        "rolled back: version 2 (frames without their episodes)",
        "repaired: version 3",
    ]
    assert lance.dataset(f"{uri}/frames.lance").latest_version == 3
    assert cli.invoke(app, ["data", "check", uri]).output == "ok: version 3\n"
    assert content_hash(read_episodes(uri)[0]) == content_hash(first)


def test_an_episode_whose_frames_cannot_be_rebuilt_is_marked_for_rewriting(tmp_path):
    """A complete version whose frames of ``b`` miss frame 3 (as a faulty writer could commit them):
    the dataset cannot rebuild ``b``, so the next write of ``b`` replaces it whatever it brings."""
    uri = str(tmp_path / "ds")
    materialise(uri, [make_episode("a")])
    b = make_episode("b", seed=1)
    frames = frames_table(b)
    _racing_merges(f"{uri}/frames.lance", [frames.filter(pc.not_equal(frames["frame"], 3))], FRAME_KEYS, [{}])
    version = lance.dataset(f"{uri}/frames.lance").version
    row = pa.Table.from_pylist([episode_row(b, None, version, content_hash(b))], schema=EPISODES_SCHEMA)
    _racing_merges(f"{uri}/episodes.lance", [row], [EPISODE_KEY], [{FRAMES_VERSION_KEY: str(version)}])
    cli = CliRunner()
    found = cli.invoke(app, ["data", "check", uri])
    assert found.output == "frames do not match the episode: b: length 5, 4 distinct frames 0..4 in 4 rows\n"
    repaired = cli.invoke(app, ["data", "check", uri, "--repair"])
    assert repaired.exit_code == 1
    assert "left: b: length 5, 4 distinct frames; marked for rewriting by its next write" in repaired.output
    assert materialise(uri, [b]).episodes_written == 1  # its stored hash is not trusted any more
    assert cli.invoke(app, ["data", "check", uri]).exit_code == 0
    assert content_hash(read_episodes(uri, ["b"])[0]) == content_hash(b)
