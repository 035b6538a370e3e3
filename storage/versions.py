"""Versions, tags, lineage, diffs and restores of a dataset (its frames table is the version clock)."""

from __future__ import annotations

import dataclasses
import json
from datetime import datetime
from typing import Any

import lance

from schemas.arrow import column_list
from storage.location import EPISODES, FRAMES, storage_options, table_uri
from storage.lock import WriterLease
from storage.read import (
    FRAMES_VERSION_KEY,
    DatasetRef,
    Version,
    open_at,
    open_episodes,
    open_version,
    paired_frames_version,
)
from storage.write import EPISODES_PROP, LINEAGE_PREFIX, UNPAIRED_PROP, commit_properties


@dataclasses.dataclass(frozen=True)
class VersionInfo:
    """One version of ``frames.lance``: when, how many rows, its tags and the lineage of its commit."""

    version: int
    timestamp: datetime
    frame_rows: int
    tags: tuple[str, ...]
    lineage: dict[str, str]
    complete: bool = True
    """False for frames committed without their episodes (never read: ``storage.read``)."""


def complete_versions(uri: str) -> set[int] | None:
    """The frames versions that an episodes commit names (None: a dataset written before commits
    named them, whose every version counts as complete)."""
    try:
        episodes = open_at(table_uri(uri, EPISODES), None)
    except FileNotFoundError:
        return set()
    paired = {paired_frames_version(episodes, info["version"]) for info in episodes.versions()}
    return {v for v in paired if v is not None} if paired != {None} else None


def list_versions(uri: str) -> list[VersionInfo]:
    ds = open_at(table_uri(uri, FRAMES), None)
    complete = complete_versions(uri)
    by_version: dict[int, list[str]] = {}
    for name, info in ds.tags.list().items():
        by_version.setdefault(info["version"], []).append(name)
    out: list[VersionInfo] = []
    for info in ds.versions():
        v = info["version"]
        txn = ds.read_transaction(v)
        props = (txn.transaction_properties or {}) if txn else {}
        lineage = {
            k.removeprefix(LINEAGE_PREFIX): val for k, val in props.items() if k.startswith(LINEAGE_PREFIX)
        }
        out.append(
            VersionInfo(
                version=v,
                # versions() gives datetimes; its TypedDict also allows the nanoseconds it converts
                timestamp=info["timestamp"],  # pyright: ignore[reportArgumentType]
                frame_rows=int(info["metadata"].get("total_rows", 0)),
                tags=tuple(sorted(by_version.get(v, []))),
                lineage=lineage,
                complete=complete is None or v in complete,
            )
        )
    return out


def list_tags(uri: str) -> dict[str, int]:
    """tag → frames version."""
    ds = open_at(table_uri(uri, FRAMES), None)
    return {name: info["version"] for name, info in sorted(ds.tags.list().items())}


@dataclasses.dataclass(frozen=True)
class VersionDiff:
    """Episodes added, removed and changed between two versions; changed ones list what differs."""

    added: list[str]
    removed: list[str]
    changed: dict[str, list[str]]


DIFF_FIELDS = ("content_hash", "placement_id", "perturbation_id", "success", "length")


def diff_versions(uri: str, a: int | str | None, b: int | str | None) -> VersionDiff:
    """What changed from version ``a`` to version ``b`` (a number, a tag, None: the latest)."""

    def rows(version: int | str | None) -> dict[str, dict[str, Any]]:
        t = open_episodes(DatasetRef(uri, version)).to_table(
            columns=["episode_id", *DIFF_FIELDS, "meta_json"]
        )
        return {r["episode_id"]: r for r in t.to_pylist()}

    ra, rb = rows(a), rows(b)
    changed: dict[str, list[str]] = {}
    for eid in sorted(ra.keys() & rb.keys()):
        fields = [f for f in (*DIFF_FIELDS, "meta_json") if ra[eid][f] != rb[eid][f]]
        if fields:
            changed[eid] = fields
    return VersionDiff(
        added=sorted(rb.keys() - ra.keys()), removed=sorted(ra.keys() - rb.keys()), changed=changed
    )


def _episode_ids(episodes: lance.LanceDataset) -> set[str]:
    return set(column_list(episodes.to_table(columns=["episode_id"]), "episode_id", str))


def _restore(uri: str, version: int, props: dict[str, str]) -> lance.LanceDataset:
    """Commit a Restore of ``version`` on the table at ``uri``, with transaction properties."""
    latest = open_at(uri, None)
    txn = lance.Transaction(
        read_version=latest.version,
        operation=lance.LanceOperation.Restore(version),
        transaction_properties=props,
    )
    return lance.LanceDataset.commit(
        uri, txn, read_version=latest.version, storage_options=storage_options(uri)
    )


def restore_version(uri: str, version: int | str | None) -> int:
    """Make ``version`` (a number, a tag, None: the latest complete one) the latest again (a new
    commit on both tables, its lineage naming the restored version); returns the new frames version."""
    with WriterLease(uri) as lease:
        return restore_pair(
            uri, open_version(DatasetRef(uri, version)), {LINEAGE_PREFIX + "flow": "restore"}, lease
        )


def restore_pair(uri: str, old: Version, lineage: dict[str, str], lease: WriterLease) -> int:
    """Commit ``old``'s two tables again as the latest version (frames, then episodes naming it), with
    ``lineage``; the episodes ``old`` held as suspect stay suspect. The caller holds ``lease``."""
    number = old.frames.version
    props = lineage | {f"{LINEAGE_PREFIX}restored_version": str(number)}
    # the episodes whose frames change: if the episodes restore never happens, they are rewritten
    touched = _episode_ids(old.episodes) | _episode_ids(open_episodes(DatasetRef(uri)))
    lease.check()
    restored = _restore(table_uri(uri, FRAMES), number, props | {EPISODES_PROP: json.dumps(sorted(touched))})
    episodes_props = props | {FRAMES_VERSION_KEY: str(restored.version)}
    if suspects := commit_properties(old.episodes, old.episodes.version).get(UNPAIRED_PROP):
        episodes_props[UNPAIRED_PROP] = suspects
    lease.check()
    _restore(table_uri(uri, EPISODES), old.episodes.version, episodes_props)
    return restored.version
