"""Check a dataset for what a writer without the writer lease (or killed mid-write) can leave behind,
and repair it: duplicate ``(episode_id, frame)`` keys, episodes whose frames do not match their length,
and frames versions committed without their episodes (``umigen data check URI [--repair]``).

The repair holds the writer lease (``storage.lock``) and commits like any write (frames, then episodes
naming that frames version), so readers never see it half done:

- an unpaired latest frames version (a killed writer's) is rolled back: the latest complete version is
  restored on both tables;
- of each duplicated key the last written row is kept (the rows of the episodes concerned are deleted
  and written back once each, two frames commits paired by one episodes commit);
- an episode whose kept frames still do not match its length or its stored content hash cannot be
  rebuilt from the dataset: it is marked for rewriting, so the next write of it replaces it whatever
  it brings (``storage.write``'s untrusted episodes), and reported as left.
"""

from __future__ import annotations

import dataclasses
import json

import lance
import pyarrow as pa
import pyarrow.compute as pc

from schemas.arrow import Order, column_list, sort_by
from storage.arrow_codec import EPISODES_SCHEMA, episode_from_tables
from storage.lance_api import merge_transaction
from storage.location import EPISODES, FRAMES, storage_options, table_uri
from storage.lock import WriterLease
from storage.read import FRAMES_VERSION_KEY, DatasetRef, Version, open_version, sql_strings
from storage.versions import restore_pair
from storage.write import (
    EPISODE_KEY,
    EPISODES_PROP,
    FRAME_KEYS,
    LINEAGE_PREFIX,
    UNPAIRED_PROP,
    content_hash,
    merge_commit,
    open_stored,
    untrusted_episodes,
)

ROW_ADDRESS = "_rowaddr"


@dataclasses.dataclass(frozen=True)
class CheckReport:
    """What is wrong with a dataset's latest version.

    ``duplicates``: episode id → frame rows beyond one per ``(episode_id, frame)``; ``duplicate_rows``:
    episode id → ``episodes.lance`` rows beyond one; ``mismatched``: episode id → what differs between
    its frames and its episodes row; ``unpaired``: frames versions newer than the latest complete one
    (``storage.read``); ``latest``: the latest complete version."""

    latest: int
    duplicates: dict[str, int]
    duplicate_rows: dict[str, int]
    mismatched: dict[str, str]
    unpaired: list[int]

    @property
    def ok(self) -> bool:
        return not (self.duplicates or self.duplicate_rows or self.mismatched or self.unpaired)

    def lines(self) -> list[str]:
        out = [f"duplicate keys: {eid}: {n} extra frame rows" for eid, n in sorted(self.duplicates.items())]
        out += [f"duplicate episode rows: {eid}: {n} extra" for eid, n in sorted(self.duplicate_rows.items())]
        out += [
            f"frames do not match the episode: {eid}: {why}" for eid, why in sorted(self.mismatched.items())
        ]
        out += [f"unpaired version: {v}: frames committed without their episodes" for v in self.unpaired]
        return out


def _frame_stats(frames: lance.LanceDataset) -> pa.Table:
    """Per episode id: frame rows, distinct frames, first and last frame."""
    keys = frames.to_table(columns=FRAME_KEYS)
    return keys.group_by(EPISODE_KEY).aggregate(
        [("frame", "count"), ("frame", "count_distinct"), ("frame", "min"), ("frame", "max")]
    )


def _mismatch(length: int, rows: int, distinct: int, first: int, last: int) -> str | None:
    if distinct == length and first == 0 and last == length - 1:
        return None
    return f"length {length}, {distinct} distinct frames {first}..{last} in {rows} rows"


@dataclasses.dataclass(frozen=True)
class _Findings:
    duplicates: dict[str, int]
    duplicate_rows: dict[str, int]
    mismatched: dict[str, str]

    @property
    def episodes(self) -> list[str]:
        return sorted(self.duplicates.keys() | self.duplicate_rows.keys() | self.mismatched.keys())


def _inspect(version: Version) -> _Findings:
    """Duplicated keys (of either table) and mismatched episodes of one complete version."""
    stats = _frame_stats(version.frames).to_pylist()
    episodes = version.episodes.to_table(columns=[EPISODE_KEY, "length"])
    counts = episodes.group_by(EPISODE_KEY).aggregate([("length", "count")]).to_pylist()
    ids, length_values = column_list(episodes, EPISODE_KEY, str), column_list(episodes, "length", int)
    lengths = dict(zip(ids, length_values, strict=True))
    duplicates = {
        s[EPISODE_KEY]: s["frame_count"] - s["frame_count_distinct"]
        for s in stats
        if s["frame_count"] > s["frame_count_distinct"]
    }
    found = {s[EPISODE_KEY]: s for s in stats}
    mismatched: dict[str, str] = {}
    for eid, length in lengths.items():
        s = found.get(eid)
        why = (
            f"length {length}, no frames"
            if s is None
            else _mismatch(
                length, s["frame_count"], s["frame_count_distinct"], s["frame_min"], s["frame_max"]
            )
        )
        if why is not None:
            mismatched[eid] = why
    rows = {c[EPISODE_KEY]: c["length_count"] - 1 for c in counts if c["length_count"] > 1}
    return _Findings(duplicates, rows, mismatched)


def check_dataset(uri: str) -> CheckReport:
    """What is wrong with the dataset at ``uri`` (see the module); reads only."""
    version = open_version(DatasetRef(uri))
    found = _inspect(version)
    unpaired = list(range(version.number + 1, version.frames.latest_version + 1))
    return CheckReport(version.number, found.duplicates, found.duplicate_rows, found.mismatched, unpaired)


@dataclasses.dataclass(frozen=True)
class RepairReport:
    """What a repair did: the version it left, the episodes rewritten without duplicates, the unpaired
    versions rolled back, and the episodes it could not rebuild (marked for rewriting)."""

    version: int
    deduplicated: list[str]
    rolled_back: list[int]
    left: dict[str, str]

    def lines(self) -> list[str]:
        out = [f"rolled back: version {v} (frames without their episodes)" for v in self.rolled_back]
        out += [f"deduplicated: {eid}" for eid in self.deduplicated]
        out += [
            f"left: {eid}: {why}; marked for rewriting by its next write" for eid, why in self.left.items()
        ]
        return out + [f"{'repaired' if not self.left else 'partly repaired'}: version {self.version}"]


def _last_copies(table: lance.LanceDataset, ids: list[str], keys: list[str]) -> pa.Table:
    """The rows of episodes ``ids`` in ``table``, one per ``keys``: the last written (highest row
    address)."""
    rows = table.to_table(filter=f"{EPISODE_KEY} IN ({sql_strings(ids)})", with_row_address=True)
    order: list[tuple[str, Order]] = [(k, "ascending") for k in keys]
    rows = sort_by(rows, [*order, (ROW_ADDRESS, "descending")])
    values = rows.select(keys).to_pylist()
    first = [i for i, k in enumerate(values) if i == 0 or k != values[i - 1]]
    return rows.take(pa.array(first, pa.int64())).drop_columns([ROW_ADDRESS])


def _rebuilt_differs(episodes: pa.Table, frames: pa.Table) -> dict[str, str]:
    """Episodes (one row each in ``episodes``) whose ``frames`` (one row per key) do not rebuild the
    episode their row describes."""
    out: dict[str, str] = {}
    for row in episodes.to_pylist():
        mine = frames.filter(pc.field(EPISODE_KEY) == row[EPISODE_KEY])
        if mine.num_rows != row["length"]:
            out[row[EPISODE_KEY]] = f"length {row['length']}, {mine.num_rows} distinct frames"
        elif content_hash(episode_from_tables(row["meta_json"], mine)) != row["content_hash"]:
            out[row[EPISODE_KEY]] = "its frames differ from its stored content hash"
    return out


def _rewrite(uri: str, frames: pa.Table, episodes: pa.Table, untrusted: set[str], lease: WriterLease) -> int:
    """Replace the rows of the episodes in ``episodes`` by ``frames`` and ``episodes`` (one row per
    key), marking ``untrusted`` for rewriting; returns the new complete frames version."""
    ids = sorted(column_list(episodes, EPISODE_KEY, str))
    props = {f"{LINEAGE_PREFIX}flow": "repair", EPISODES_PROP: json.dumps(ids)}
    frames_uri = table_uri(uri, FRAMES)
    lease.check()
    _commit_merge(frames_uri, frames.slice(0, 0), FRAME_KEYS, ids, props)  # delete every copy
    lease.check()
    fds = merge_commit(frames_uri, frames, FRAME_KEYS, props)
    column = episodes.schema.get_field_index("frames_version")
    episodes = episodes.set_column(column, "frames_version", pa.array([fds.version] * len(ids), pa.int64()))
    eds_props = props | {FRAMES_VERSION_KEY: str(fds.version)}
    if untrusted:
        eds_props[UNPAIRED_PROP] = json.dumps(sorted(untrusted))
    lease.check()  # keyed on the new frames version too: every old row of these ids is replaced
    _commit_merge(table_uri(uri, EPISODES), episodes, [EPISODE_KEY, "frames_version"], ids, eds_props)
    return fds.version


def _commit_merge(uri: str, rows: pa.Table, keys: list[str], ids: list[str], props: dict[str, str]) -> None:
    """One commit inserting ``rows`` (matched on ``keys``) and deleting every row of episodes ``ids``
    they do not match, with ``props``."""
    latest = open_stored(uri)
    assert latest is not None
    builder = (
        latest.merge_insert(keys)
        .when_matched_update_all()
        .when_not_matched_insert_all()
        .when_not_matched_by_source_delete(f"{EPISODE_KEY} IN ({sql_strings(ids)})")
    )
    txn = merge_transaction(builder, rows, props)
    lance.LanceDataset.commit(uri, txn, read_version=txn.read_version, storage_options=storage_options(uri))


def repair_dataset(uri: str) -> RepairReport:
    """Repair what ``check_dataset`` finds (see the module), holding the writer lease."""
    with WriterLease(uri) as lease:
        version = open_version(DatasetRef(uri))
        rolled_back = list(range(version.number + 1, version.frames.latest_version + 1))
        if rolled_back:
            restore_pair(uri, version, {f"{LINEAGE_PREFIX}flow": "repair"}, lease)
            version = open_version(DatasetRef(uri))
        ids = _inspect(version).episodes
        if not ids:
            return RepairReport(version.number, [], rolled_back, {})
        frames = _last_copies(version.frames, ids, FRAME_KEYS)
        episodes = _last_copies(version.episodes, ids, [EPISODE_KEY]).cast(EPISODES_SCHEMA)
        left = _rebuilt_differs(episodes, frames)
        suspects = untrusted_episodes(
            open_stored(table_uri(uri, FRAMES)), open_stored(table_uri(uri, EPISODES))
        )
        number = _rewrite(uri, frames, episodes, suspects | left.keys(), lease)
    return RepairReport(number, sorted(set(ids) - left.keys()), rolled_back, left)
