"""Materialise episodes into a dataset: one merge-insert commit per table, keyed, tagged, with lineage.

Rows are keyed by ``(episode_id, frame)`` in ``frames.lance`` and ``episode_id`` in ``episodes.lance``,
so re-writing the same episodes adds no duplicates. Episodes whose content hash is already stored are
skipped, so an identical re-run commits nothing new. A write may replace stored episodes (``replaces``,
e.g. a spec's earlier ones): those it no longer brings are deleted in its commit. ``frames.lance`` is
committed first and ``episodes.lance`` records the frames version it belongs to; a writer killed in
between leaves both tables at readable versions, and the next write rewrites the episodes of the
unpaired frames commit (whatever content it brings) so the pair is consistent again. The commit's
lineage (flow run id, spec hash, source hashes, code version, …) is stored as Lance transaction
properties of the frames commit.
"""

from __future__ import annotations

import dataclasses
import hashlib
import itertools
import json
from collections.abc import Callable, Mapping, Sequence

import lance
import numpy as np
import pyarrow as pa

from schemas import arrow
from schemas.cloud_column import is_encoded
from schemas.episode import Episode, EpisodeMeta
from schemas.errors import InputError
from storage.arrow_codec import (
    EPISODES_SCHEMA,
    EXTRA_SHAPE,
    episode_row,
    frames_table,
    points_per_frame,
)
from storage.lance_api import create_transaction, merge_transaction, open_table, with_properties
from storage.location import EPISODES, FRAMES, storage_options, table_uri
from storage.lock import WriterLease
from storage.read import FRAMES_VERSION_KEY, LATEST, sql_strings

EPISODE_KEY = "episode_id"
FRAME_KEYS = [EPISODE_KEY, "frame"]
LINEAGE_PREFIX = "umigen."
EPISODES_PROP = f"{LINEAGE_PREFIX}episodes"  # a commit's episode ids (JSON list)
UNPAIRED_PROP = f"{LINEAGE_PREFIX}unpaired"  # ids still to rewrite after a killed writer (JSON list)


@dataclasses.dataclass(frozen=True)
class MaterialiseResult:
    """What one materialisation did: the frames version it produced (or found), rows written, the
    replaced episodes it deleted (``replaces``), tag."""

    frames_version: int
    episodes_version: int
    episodes_written: int
    episodes_unchanged: int
    frame_rows_written: int
    tag: str | None
    episodes_deleted: int = 0


def content_hash(episode: Episode) -> str:
    """SHA-256 over an episode's metadata JSON and every array's bytes, shape and dtype."""
    h = hashlib.sha256(episode.meta.model_dump_json().encode())
    arrays = {f.name: getattr(episode, f.name) for f in dataclasses.fields(episode) if f.name != "meta"}
    arrays.update({f"extra.{k}": v for k, v in episode.extras.items()})
    arrays.pop("extras")
    for name in sorted(arrays):
        value = arrays[name]
        h.update(name.encode())
        if value is not None:
            h.update(f"{value.dtype}{value.shape}".encode())
            h.update(np.ascontiguousarray(value).data)  # the bytes, without copying them
    return h.hexdigest()


def open_stored(uri: str) -> lance.LanceDataset | None:
    """The table at ``uri``, None when there is none yet."""
    try:
        return open_table(uri)
    except (FileNotFoundError, ValueError, OSError):
        return None


def _create(uri: str, table: pa.Table, props: dict[str, str]) -> lance.LanceDataset | None:
    """Create the dataset at ``uri`` holding ``table``; None if another writer created it first.

    The commit is not retried: ``write_dataset(mode="create")`` would retry a lost race as an Overwrite
    on top of the other writer's version, silently replacing its rows.
    """
    txn = with_properties(create_transaction(uri, table), props)
    try:
        return lance.LanceDataset.commit(
            uri, txn, max_retries=0, storage_options=storage_options(uri), enable_v2_manifest_paths=True
        )
    except OSError:
        if open_stored(uri) is None:
            raise
        return None


def _rewritten_shorter(ds: lance.LanceDataset, frames: pa.Table) -> list[str]:
    """Episodes of ``frames`` of which ``ds`` holds frames past the new last one."""
    new_ends = frames.group_by(EPISODE_KEY).aggregate([("frame", "max")])
    ids = arrow.column_list(new_ends, EPISODE_KEY, str)
    stored = ds.to_table(columns=FRAME_KEYS, filter=f"{EPISODE_KEY} IN ({sql_strings(ids)})")
    stored_ends = stored.group_by(EPISODE_KEY).aggregate([("frame", "max")])
    new_end = dict(zip(ids, arrow.column_list(new_ends, "frame_max", int), strict=True))
    stored_ids = arrow.column_list(stored_ends, EPISODE_KEY, str)
    ends = arrow.column_list(stored_ends, "frame_max", int)
    return [eid for eid, end in zip(stored_ids, ends, strict=True) if end > new_end[eid]]


def merge_commit(
    uri: str, table: pa.Table, keys: list[str], props: dict[str, str], deleted: Sequence[str] = ()
) -> lance.LanceDataset:
    """Merge-insert ``table`` into the Lance dataset at ``uri`` (created if absent) as ONE commit.

    Frames of an episode rewritten shorter than it was are deleted in the same commit, so an
    episode's rows are always exactly its latest write; so are the rows of the ``deleted`` episodes."""
    opts = storage_options(uri)
    ds = open_stored(uri)
    if ds is None:
        created = _create(uri, table, props)
        if created is not None:
            return created
        ds = open_stored(uri)  # another writer created it first: merge into theirs
        assert ds is not None
    builder = ds.merge_insert(keys).when_matched_update_all().when_not_matched_insert_all()
    gone = [*deleted, *(_rewritten_shorter(ds, table) if keys == FRAME_KEYS and table.num_rows else [])]
    if gone:
        builder = builder.when_not_matched_by_source_delete(f"{EPISODE_KEY} IN ({sql_strings(gone)})")
    txn = merge_transaction(builder, table, props)
    return lance.LanceDataset.commit(uri, txn, read_version=txn.read_version, storage_options=opts)


def stored_hashes(uri: str) -> dict[str, str]:
    """episode_id → content hash of what ``episodes.lance`` at ``uri`` holds now (empty if none)."""
    return _hashes(open_stored(table_uri(uri, EPISODES)))


def _hashes(episodes: lance.LanceDataset | None) -> dict[str, str]:
    if episodes is None:
        return {}
    t = episodes.to_table(columns=["episode_id", "content_hash"])
    ids, hashes = arrow.column_list(t, "episode_id", str), arrow.column_list(t, "content_hash", str)
    return dict(zip(ids, hashes, strict=True))


def commit_properties(ds: lance.LanceDataset, version: int) -> dict[str, str]:
    txn = ds.read_transaction(version)
    return (txn.transaction_properties or {}) if txn else {}


def untrusted_episodes(frames: lance.LanceDataset | None, episodes: lance.LanceDataset | None) -> set[str]:
    """Episodes whose frames may hold other content than their stored hash says: those a frames commit
    made after the episodes table's last commit wrote (a writer killed between its two commits), and
    those the last episodes commit carried forward as such (``UNPAIRED_PROP``) until rewritten."""
    if frames is None or episodes is None:
        return set()
    last = commit_properties(episodes, episodes.version)
    out = set(json.loads(last.get(UNPAIRED_PROP, "[]")))
    for version in range(int(last.get(FRAMES_VERSION_KEY, 0)) + 1, frames.version + 1):
        out |= set(json.loads(commit_properties(frames, version).get(EPISODES_PROP, "[]")))
    return out


def tag_conflict(uri: str, tag: str, moves: bool = False) -> int | None:
    """The version ``tag`` already names in dataset ``uri`` when the next commit may not take it (a
    tag names one version): when that is not the latest version, or any version at all if the commit
    ``moves`` the dataset to a new version. None when the next commit may take it: the tag is free,
    or names the latest version and nothing new is written (a re-run), or there is no dataset yet."""
    return _named(open_stored(table_uri(uri, FRAMES)), tag, moves)


def _tag_version(ds: lance.LanceDataset, tag: str) -> int | None:
    """The version ``tag`` names in ``ds`` (None: no such tag)."""
    existing = ds.tags.list().get(tag)
    return existing["version"] if existing is not None else None


def _named(frames: lance.LanceDataset | None, tag: str, moves: bool) -> int | None:
    """``tag_conflict`` on an opened frames table (None: no dataset yet)."""
    existing = _tag_version(frames, tag) if frames is not None else None
    if frames is None or existing is None or (existing == frames.latest_version and not moves):
        return None
    return existing


def refuse_reserved_tag(uri: str, tag: str | None, field: str = "tag") -> None:
    """A tag may not be a number (``URI@7`` reads version 7) nor ``latest`` (``URI@latest`` reads the
    latest complete version)."""
    if tag and tag.isdigit():
        raise InputError(uri, field, f"{tag!r} is a number: URI@{tag} reads version {tag}, choose a name")
    if tag == LATEST:
        raise InputError(
            uri, field, f"{tag!r} is reserved: URI@{tag} reads the latest version, choose a name"
        )


def _first_free(frames: lance.LanceDataset | None, tag: str, moves: bool) -> str:
    """``tag``, else ``tag.2``, ``tag.3``…: the first that the next commit may take (``_named``)."""
    candidates = (tag if n == 1 else f"{tag}.{n}" for n in itertools.count(1))
    return next(t for t in candidates if _named(frames, t, moves) is None)


def _tag(ds: lance.LanceDataset, tag: str, version: int) -> None:
    existing = ds.tags.list()
    if tag in existing:
        if existing[tag]["version"] != version:
            raise ValueError(f"tag {tag!r} already names version {existing[tag]['version']}, not {version}")
        return
    ds.tags.create(tag, version)


def _check_columns(
    uri: str, episodes: Sequence[Episode], tables: Sequence[pa.Table], stored: lance.LanceDataset | None
) -> None:
    """Refuse, before anything is written, frame columns whose types differ between the episodes
    (e.g. clouds of different point counts) or from the dataset's, and columns the dataset lacks."""
    seen: dict[str, tuple[arrow.Field, str]] = {}
    schema = stored.schema if stored is not None else None
    for episode, table in zip(episodes, tables, strict=True):
        eid = episode.meta.episode_id
        for field in arrow.fields(table.schema):
            first, first_id = seen.setdefault(field.name, (field, eid))
            if not arrow.same_field(field, first):
                what = f"episode {eid!r} holds {_layout(field)}, episode {first_id!r} {_layout(first)}"
                raise InputError(uri, field.name, _clash(field, what))
            if schema is None:
                continue
            if field.name not in schema.names:
                raise InputError(uri, field.name, f"episode {eid!r} holds a column the dataset lacks")
            kept = arrow.field(schema, field.name)
            if kept.type != field.type or (field.metadata and kept.metadata != field.metadata):
                what = f"episode {eid!r} holds {_layout(field)}, the dataset {_layout(kept)}"
                raise InputError(uri, field.name, _clash(field, what))


def _as_legacy_extras(table: pa.Table, stored: lance.LanceDataset | None) -> pa.Table:
    """``table`` with each extras column that a dataset written before extras kept their shape holds
    as a plain float32 column (no ``umigen.shape``) cast to that column, when it is as wide."""
    if stored is None:
        return table
    for i, field in enumerate(arrow.fields(table.schema)):
        if not field.metadata or EXTRA_SHAPE not in field.metadata or field.name not in stored.schema.names:
            continue
        old = arrow.field(stored.schema, field.name)
        if not old.metadata and arrow.list_size(old) == arrow.list_size(field):
            table = table.set_column(i, old, table.column(i).cast(old.type))
    return table


def _layout(field: arrow.Field) -> str:
    """A column's layout in the user's words: a cloud's points per frame, else its type and shape."""
    if (points := points_per_frame(field)) is not None:
        return f"{points} points per frame"
    shape = (field.metadata or {}).get(EXTRA_SHAPE)
    return f"{field.type}" + (f" of shape {shape.decode()}" if shape else "")


def _clash(field: arrow.Field, what: str) -> str:
    """``what`` (two layouts of ``field``) and what to do about it."""
    if points_per_frame(field) is not None:
        return f"{what}: one dataset holds one point count (write to another dataset, or match it)"
    return f"{what}: one dataset holds one layout"


class _Plan:
    """What one materialisation writes, decided from the tables as they are now; ``stale``: stored
    episodes the write replaces and no longer brings, deleted in its commit. (Not a dataclass: a field
    declared as a Lance table is unknown to a type checker: ``storage.lance_api``.)"""

    def __init__(
        self,
        frames: lance.LanceDataset | None,
        episodes: lance.LanceDataset | None,
        untrusted: set[str],
        todo: list[Episode],
        tag: str | None,
        stale: list[str],
    ) -> None:
        self.frames = frames
        self.episodes = episodes
        self.untrusted = untrusted
        self.todo = todo
        self.tag = tag
        self.stale = stale

    @property
    def changes(self) -> bool:
        return bool(self.todo or self.stale)

    def tagged(self) -> bool:
        """Whether the tag (if any) already names both tables' latest versions."""
        return all(
            ds is not None and self.tag is not None and _tag_version(ds, self.tag) == ds.latest_version
            for ds in (self.frames, self.episodes)
        )


Replaces = Callable[[EpisodeMeta], bool]
"""Which stored episodes a write replaces: those of them it does not bring are deleted."""


def stored_replaced(uri: str, replaces: Replaces | None, kept: set[str]) -> list[str]:
    """The ids of the episodes stored at ``uri`` that ``replaces`` names, less those ``kept``, sorted."""
    return _replaced(open_stored(table_uri(uri, EPISODES)), replaces, kept)


def _replaced(episodes: lance.LanceDataset | None, replaces: Replaces | None, kept: set[str]) -> list[str]:
    """The ids of the stored ``episodes`` that ``replaces`` names, less those ``kept``, sorted."""
    if episodes is None or replaces is None:
        return []
    t = episodes.to_table(columns=[EPISODE_KEY, "meta_json"])
    ids, metas = arrow.column_list(t, EPISODE_KEY, str), arrow.column_list(t, "meta_json", str)
    return sorted(
        eid
        for eid, meta in zip(ids, metas, strict=True)
        if eid not in kept and replaces(EpisodeMeta.model_validate_json(meta))
    )


def _plan(
    uri: str,
    episodes: Sequence[Episode],
    hashes: dict[str, str],
    tag: str | None,
    default_tag: str | None,
    replaces: Replaces | None = None,
) -> _Plan:
    """Which episodes to write (their hash is not stored, or not trusted), which to delete (replaced,
    not brought) and the tag to set."""
    stored, stored_episodes = open_stored(table_uri(uri, FRAMES)), open_stored(table_uri(uri, EPISODES))
    untrusted = untrusted_episodes(stored, stored_episodes)
    known = {eid: h for eid, h in _hashes(stored_episodes).items() if eid not in untrusted}
    todo = [e for e in episodes if known.get(e.meta.episode_id) != hashes[e.meta.episode_id]]
    stale = _replaced(stored_episodes, replaces, set(hashes))
    moves = bool(todo or stale)
    if not tag and default_tag:
        tag = _first_free(stored, default_tag, moves=moves)
    if tag and (named := _named(stored, tag, moves=moves)) is not None:
        raise InputError(uri, "tag", f"{tag!r} already names version {named}; choose another tag")
    if stored is None and "@" in uri.rstrip("/").rsplit("/", 1)[-1]:
        raise InputError(uri, "<uri>", "'@' in a new dataset's name: URI@NAME reads version or tag NAME")
    return _Plan(stored, stored_episodes, untrusted, todo, tag, stale)


def materialise(
    uri: str,
    episodes: Sequence[Episode],
    *,
    tag: str | None = None,
    default_tag: str | None = None,
    lineage: dict[str, str] | None = None,
    flow_run_id: str | None = None,
    hashes: Mapping[str, str] | None = None,
    replaces: Replaces | None = None,
) -> MaterialiseResult:
    """Write ``episodes`` to the dataset at ``uri`` in one commit per table, tag it, record lineage.

    Everything that decides what to write is read again once the dataset's writer lease is held
    (``storage.lock``), so a concurrent run of the same episodes writes nothing twice.

    Args:
        uri: dataset folder or object-store prefix.
        episodes: episodes to add or update (ids unique within the call).
        tag: a readable name for the resulting version (applied to both tables); refused before
            anything is written (``InputError``) when it already names an older version, or names the
            latest one and this call writes something (a tag names one version), or is a number.
        default_tag: without ``tag``: this tag, or with ``.2``, ``.3``… the first one still free.
        lineage: string key/values stored with the commit (spec hash, source hashes, code version…).
        flow_run_id: the Prefect flow run that produced them, kept per episode and per commit.
        hashes: ``content_hash`` of each episode by id, when the caller computed them already.
        replaces: which stored episodes this write replaces (e.g. a spec's own earlier episodes):
            those of them not among ``episodes`` are deleted in the same commit, so the version holds
            exactly what this write brings of them.
    """
    ids = [e.meta.episode_id for e in episodes]
    if len(set(ids)) != len(ids):
        dup = next(i for i in ids if ids.count(i) > 1)
        raise ValueError(f"episode id {dup!r} appears twice in one materialisation")
    refuse_reserved_tag(uri, tag)
    given = hashes or {}
    hashes = {e.meta.episode_id: given.get(e.meta.episode_id) or content_hash(e) for e in episodes}
    plan = _plan(uri, episodes, hashes, tag, default_tag, replaces)
    stored = plan.frames is not None and plan.episodes is not None
    if not plan.changes and stored and (plan.tag is None or plan.tagged()):
        return _result(plan.frames, plan.episodes, 0, len(episodes), 0, plan.tag)  # a re-run
    props = {f"{LINEAGE_PREFIX}{k}": str(v) for k, v in (lineage or {}).items()}
    props[f"{LINEAGE_PREFIX}flow_run_id"] = flow_run_id or ""
    props[EPISODES_PROP] = json.dumps(sorted(hashes))
    tables = _frame_tables(uri, plan)  # bad columns are refused before the lease is even taken
    with WriterLease(uri) as lease:
        planned, plan = plan, _plan(uri, episodes, hashes, tag, default_tag, replaces)
        if [e.meta.episode_id for e in plan.todo] != [e.meta.episode_id for e in planned.todo]:
            tables = _frame_tables(uri, plan)  # another writer stored some of them meanwhile
        fds, eds, frame_rows = plan.frames, plan.episodes, 0
        if plan.changes:
            fds, eds, frame_rows = _write(uri, plan, tables, hashes, props, flow_run_id, lease)
        elif fds is None or eds is None:
            raise ValueError("nothing to materialise: no episodes given and no dataset exists")
        if plan.tag:
            lease.check()
            _tag(fds, plan.tag, fds.version)
            _tag(eds, plan.tag, eds.version)
    written = len(plan.todo)
    return _result(fds, eds, written, len(episodes) - written, frame_rows, plan.tag, len(plan.stale))


def _frame_tables(uri: str, plan: _Plan) -> list[pa.Table]:
    """The frames rows of ``plan.todo``, checked against each other and the stored table."""
    compact = plan.frames is None or is_encoded(arrow.field(plan.frames.schema, "point_cloud"))
    tables = [_as_legacy_extras(frames_table(e, compact), plan.frames) for e in plan.todo]
    _check_columns(uri, plan.todo, tables, plan.frames)
    return tables


def _write(
    uri: str,
    plan: _Plan,
    tables: list[pa.Table],
    hashes: dict[str, str],
    props: dict[str, str],
    flow_run_id: str | None,
    lease: WriterLease,
) -> tuple[lance.LanceDataset, lance.LanceDataset, int]:
    """Commit ``plan.todo``'s frames (``tables``) and the deletion of ``plan.stale``'s, then their
    episodes rows naming that frames version; returns both tables and the frame rows written."""
    if tables:
        frames = pa.concat_tables(tables, promote_options="default")
    else:
        assert plan.frames is not None  # nothing to write: only deletions from a stored dataset
        frames = plan.frames.schema.empty_table()
    props = props | {EPISODES_PROP: json.dumps(sorted(json.loads(props[EPISODES_PROP]) + plan.stale))}
    lease.check()
    fds = merge_commit(table_uri(uri, FRAMES), frames, FRAME_KEYS, props, plan.stale)
    rows = [episode_row(e, flow_run_id, fds.version, hashes[e.meta.episode_id]) for e in plan.todo]
    eds_props = props | {FRAMES_VERSION_KEY: str(fds.version)}
    if unpaired := plan.untrusted - {e.meta.episode_id for e in plan.todo} - set(plan.stale):
        eds_props[UNPAIRED_PROP] = json.dumps(sorted(unpaired))
    lease.check()
    eds = merge_commit(
        table_uri(uri, EPISODES),
        pa.Table.from_pylist(rows, schema=EPISODES_SCHEMA),
        [EPISODE_KEY],
        eds_props,
        plan.stale,
    )
    return fds, eds, frames.num_rows


def _result(
    fds: lance.LanceDataset,
    eds: lance.LanceDataset,
    written: int,
    unchanged: int,
    rows: int,
    tag: str | None,
    deleted: int = 0,
) -> MaterialiseResult:
    return MaterialiseResult(
        frames_version=fds.version,
        episodes_version=eds.version,
        episodes_written=written,
        episodes_unchanged=unchanged,
        frame_rows_written=rows,
        tag=tag,
        episodes_deleted=deleted,
    )
