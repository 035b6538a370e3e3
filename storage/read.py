"""Read a dataset version: ``URI``, ``URI@<version number>`` or ``URI@<tag>`` (DESIGN.md §6)."""

from __future__ import annotations

import dataclasses
from collections.abc import Iterable, Sequence

import lance
import numpy as np

from schemas.episode import Episode
from storage.arrow_codec import episode_from_tables
from storage.location import EPISODES, FRAMES, storage_options, table_uri

FRAMES_VERSION_KEY = "umigen.frames_version"


@dataclasses.dataclass(frozen=True)
class DatasetRef:
    """A dataset URI and, optionally, a version (number) or tag (name) of its frames table."""

    uri: str
    version: int | str | None = None

    @classmethod
    def parse(cls, text: str) -> DatasetRef:
        """``"runs/ds@3"`` → version 3; ``"runs/ds@gen-flower"`` → tag; ``"runs/ds"`` → latest."""
        base, sep, ver = text.rpartition("@")
        if not sep or "/" in ver:
            return cls(text)
        if not base or not ver:
            raise ValueError(f"{text}: version: expected URI@<number|tag>")
        return cls(base, int(ver) if ver.isdigit() else ver)

    def __str__(self) -> str:
        return self.uri if self.version is None else f"{self.uri}@{self.version}"


def sql_strings(values: Iterable[str]) -> str:
    """``'a', 'b'``: string literals for a Lance SQL filter, quotes escaped."""
    return ", ".join("'" + v.replace("'", "''") + "'" for v in values)


def _dataset(uri: str, version: int | str | None) -> lance.LanceDataset:
    try:
        return lance.dataset(uri, version=version, storage_options=storage_options(uri))
    except (FileNotFoundError, OSError, ValueError) as err:
        raise FileNotFoundError(
            f"{uri}: version {version if version is not None else 'latest'}: {err}"
        ) from err


def open_frames(ref: DatasetRef | str) -> lance.LanceDataset:
    """The ``frames.lance`` dataset at the referenced version."""
    ref = DatasetRef.parse(ref) if isinstance(ref, str) else ref
    return _dataset(table_uri(ref.uri, FRAMES), ref.version)


def open_episodes(ref: DatasetRef | str) -> lance.LanceDataset:
    """The ``episodes.lance`` version that belongs to the referenced frames version."""
    ref = DatasetRef.parse(ref) if isinstance(ref, str) else ref
    uri = table_uri(ref.uri, EPISODES)
    if ref.version is None or isinstance(ref.version, str):
        return _dataset(uri, ref.version)
    _dataset(table_uri(ref.uri, FRAMES), ref.version)  # the frames version must exist
    latest = _dataset(uri, None)
    for v in sorted((info["version"] for info in latest.versions()), reverse=True):
        txn = latest.read_transaction(v)
        frames_version = (txn.transaction_properties or {}).get(FRAMES_VERSION_KEY) if txn else None
        if frames_version is not None and int(frames_version) <= ref.version:
            return _dataset(uri, v)
    raise FileNotFoundError(f"{uri}: no episodes version belongs to frames version {ref.version}")


def list_episode_ids(ref: DatasetRef | str) -> list[str]:
    return sorted(open_episodes(ref).to_table(columns=["episode_id"])["episode_id"].to_pylist())


def read_episodes(ref: DatasetRef | str, episode_ids: Sequence[str] | None = None) -> list[Episode]:
    """Episodes of the referenced version (all, or those named, in the order given / sorted by id)."""
    ref = DatasetRef.parse(ref) if isinstance(ref, str) else ref
    eps = open_episodes(ref).to_table(columns=["episode_id", "meta_json"])
    meta = dict(zip(eps["episode_id"].to_pylist(), eps["meta_json"].to_pylist(), strict=True))
    wanted = sorted(meta) if episode_ids is None else list(episode_ids)
    missing = [i for i in wanted if i not in meta]
    if missing:
        raise KeyError(f"{ref}: episode_id: no episode {missing[0]!r}")
    if not wanted:
        return []
    frames = open_frames(ref)
    table = frames.to_table(filter=f"episode_id IN ({sql_strings(wanted)})").sort_by("episode_id")
    ids = table["episode_id"].to_numpy(zero_copy_only=False)
    bounds = np.flatnonzero(ids[1:] != ids[:-1]) + 1
    starts = np.concatenate([[0], bounds])
    ends = np.concatenate([bounds, [len(ids)]])
    rows = {ids[s]: table.slice(s, e - s) for s, e in zip(starts, ends, strict=True)}
    return [episode_from_tables(meta[eid], rows[eid]) for eid in wanted]


def read_episode(ref: DatasetRef | str, episode_id: str) -> Episode:
    return read_episodes(ref, [episode_id])[0]
