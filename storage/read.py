"""Read a dataset version: ``URI`` (or ``URI@latest``), ``URI@<version number>`` or ``URI@<tag>``.

A version is complete when both tables were committed: ``frames.lance`` first, then ``episodes.lance``,
whose commit names the frames version it belongs to (``FRAMES_VERSION_KEY``). Readers only ever see
complete versions: ``URI`` is the frames version the latest episodes commit names, even when a newer
frames commit exists (a writer killed between its two commits, or one still writing: ``Version.newer``
says which), and ``URI@N`` of a frames version without its episodes commit is refused.
"""

from __future__ import annotations

import dataclasses
from collections import Counter
from collections.abc import Iterable, Sequence
from pathlib import Path

import lance
import numpy as np

from schemas.arrow import column_list, field, sort_by, to_numpy
from schemas.episode import Episode, EpisodeMeta
from schemas.errors import InputError
from storage.arrow_codec import episode_from_tables, points_per_frame
from storage.lance_api import open_table
from storage.location import EPISODES, FRAMES, is_remote, table_uri

FRAMES_VERSION_KEY = "umigen.frames_version"
LATEST = "latest"
SESSION_FILE = "session.json"
"""What marks a session folder (docs/session.md): named when one is given where a dataset belongs."""
MAX_VERSION = 2**63 - 1
"""Lance numbers versions with unsigned 64-bit integers; ours stay within a signed one."""


@dataclasses.dataclass(frozen=True)
class DatasetRef:
    """A dataset URI and, optionally, a version (number) or tag (name) of it; None: the latest."""

    uri: str
    version: int | str | None = None

    @classmethod
    def parse(cls, text: str) -> DatasetRef:
        """``"runs/ds@3"`` → version 3; ``"runs/ds@gen-flower"`` → tag; ``"runs/ds"`` or
        ``"runs/ds@latest"`` → the latest complete version."""
        base, sep, ver = text.rpartition("@")
        if not sep or "/" in ver:
            return cls(text)
        if not base or not ver:
            raise InputError(text, "version", "expected URI@<number|tag|latest>")
        if ver == LATEST:
            return cls(base)
        if ver.isdigit() and int(ver) > MAX_VERSION:
            raise InputError(text, "version", f"{ver} is past the largest version number ({MAX_VERSION})")
        return cls(base, int(ver) if ver.isdigit() else ver)

    def __str__(self) -> str:
        return self.uri if self.version is None else f"{self.uri}@{self.version}"


class Version:
    """The two tables of one complete version; ``newer``: a newer frames version that has no
    episodes commit (None if the latest frames version is complete), when the latest was asked for.
    (Not a dataclass: a field declared as a Lance table is unknown to a type checker: ``storage.lance_api``.)
    """

    def __init__(
        self, frames: lance.LanceDataset, episodes: lance.LanceDataset, newer: int | None = None
    ) -> None:
        self.frames = frames
        self.episodes = episodes
        self.newer = newer

    @property
    def number(self) -> int:
        return self.frames.version


def sql_strings(values: Iterable[str]) -> str:
    """``'a', 'b'``: string literals for a Lance SQL filter, quotes escaped."""
    return ", ".join("'" + v.replace("'", "''") + "'" for v in values)


def open_at(uri: str, version: int | str | None) -> lance.LanceDataset:
    """The table at ``uri`` (a dataset's ``frames.lance`` or ``episodes.lance``) at ``version``; what
    is missing said in the user's words (``missing``)."""
    try:
        return open_table(uri, version)
    except (FileNotFoundError, OSError, ValueError):
        raise missing(uri, version) from None


def spans(numbers: Iterable[int]) -> str:
    """``1–3, 5``: sorted numbers as runs."""
    runs: list[list[int]] = []
    for n in sorted(numbers):
        if runs and n == runs[-1][-1] + 1:
            runs[-1].append(n)
        else:
            runs.append([n])
    return ", ".join(f"{r[0]}–{r[-1]}" if len(r) > 1 else str(r[0]) for r in runs)


def missing(table: str, version: int | str | None) -> InputError | FileNotFoundError:
    """What the table ``table`` at ``version`` not opening means: a version or tag the dataset lacks
    (InputError naming those it has: ``runs/x: version: no version 7 (versions 1–3; tags: kiwi)``), or
    no dataset at all (FileNotFoundError, saying when the folder is a session folder)."""
    uri = table.rstrip("/").rpartition("/")[0]
    try:
        latest = open_table(table)
    except (FileNotFoundError, OSError, ValueError):
        return FileNotFoundError(2, _no_dataset(uri), uri)
    kind = "tag" if isinstance(version, str) else "version"
    tags = ", ".join(sorted(latest.tags.list())) or "none"
    versions = spans(v["version"] for v in latest.versions())
    return InputError(uri, "version", f"no {kind} {version} (versions {versions}; tags: {tags})")


def _no_dataset(uri: str) -> str:
    if is_remote(uri):
        return f"no dataset (no {FRAMES} under it)"
    folder = Path(uri)
    if (folder / SESSION_FILE).is_file():
        return f"a session folder, not a dataset: ingest it first (umigen ingest {uri} --out URI)"
    if folder.is_dir():
        return f"no dataset in this folder (a dataset holds {FRAMES} and {EPISODES}: docs/datasets.md)"
    return "no dataset (folder not found)"


def paired_frames_version(episodes: lance.LanceDataset, version: int | None = None) -> int | None:
    """The frames version that episodes version ``version`` (default: the opened one) belongs to;
    None for a commit that names none."""
    txn = episodes.read_transaction(episodes.version if version is None else version)
    value = (txn.transaction_properties or {}).get(FRAMES_VERSION_KEY) if txn else None
    return int(value) if value is not None else None


def _episodes_of(uri: str, episodes: lance.LanceDataset, frames_version: int) -> lance.LanceDataset:
    """The episodes version committed for ``frames_version``, or InputError when there is none."""
    for info in sorted(episodes.versions(), key=lambda i: i["version"], reverse=True):
        paired = paired_frames_version(episodes, info["version"])
        if paired == frames_version:
            return open_at(table_uri(uri, EPISODES), info["version"])
        if paired is not None and paired < frames_version:
            break
    raise InputError(
        f"{uri}@{frames_version}",
        "version",
        "incomplete: its frames were committed but not its episodes (a writer was killed or is still "
        "writing); `umigen data versions` lists the complete ones",
    )


def open_version(ref: DatasetRef | str) -> Version:
    """The complete version ``ref`` names (see the module)."""
    ref = DatasetRef.parse(ref) if isinstance(ref, str) else ref
    frames_uri, episodes_uri = table_uri(ref.uri, FRAMES), table_uri(ref.uri, EPISODES)
    if isinstance(ref.version, str):  # a tag names both tables' versions, set once both were committed
        return Version(open_at(frames_uri, ref.version), open_at(episodes_uri, ref.version))
    episodes = open_at(episodes_uri, None)
    if ref.version is not None:
        frames = open_at(frames_uri, ref.version)
        return Version(frames, _episodes_of(ref.uri, episodes, ref.version))
    paired = paired_frames_version(episodes)
    frames = open_at(frames_uri, paired)
    latest = frames.latest_version
    return Version(frames, episodes, latest if paired is not None and latest > paired else None)


def open_frames(ref: DatasetRef | str) -> lance.LanceDataset:
    """The ``frames.lance`` table of the complete version ``ref`` names."""
    return open_version(ref).frames


def open_episodes(ref: DatasetRef | str) -> lance.LanceDataset:
    """The ``episodes.lance`` table of the complete version ``ref`` names."""
    return open_version(ref).episodes


def list_episode_ids(ref: DatasetRef | str) -> list[str]:
    return sorted(column_list(open_episodes(ref).to_table(columns=["episode_id"]), "episode_id", str))


def dataset_points(uri: str) -> int | None:
    """Points per frame of the dataset at ``uri`` (None: no dataset there yet)."""
    try:
        frames = open_table(table_uri(uri, FRAMES))
    except (FileNotFoundError, OSError, ValueError):
        return None
    return points_per_frame(field(frames.schema, "point_cloud"))


def spec_counts(ref: DatasetRef | str) -> dict[str | None, int]:
    """Episodes of the referenced version by the name of the spec that generated them (None: recorded
    ones, and generated ones written before episodes named their spec)."""
    names = column_list(open_episodes(ref).to_table(columns=["meta_json"]), "meta_json", str)
    counts = Counter(EpisodeMeta.model_validate_json(m).spec_name for m in names)
    return dict(sorted(counts.items(), key=lambda kv: (kv[0] is None, kv[0] or "")))


def read_episodes(ref: DatasetRef | str, episode_ids: Sequence[str] | None = None) -> list[Episode]:
    """Episodes of the referenced version (all, or those named, in the order given / sorted by id)."""
    ref = DatasetRef.parse(ref) if isinstance(ref, str) else ref
    version = open_version(ref)
    eps = version.episodes.to_table(columns=["episode_id", "meta_json"])
    meta = dict(zip(column_list(eps, "episode_id", str), column_list(eps, "meta_json", str), strict=True))
    wanted = sorted(meta) if episode_ids is None else list(episode_ids)
    missing = [i for i in wanted if i not in meta]
    if missing:
        raise KeyError(f"{ref}: episode_id: no episode {missing[0]!r}")
    if not wanted:
        return []
    table = sort_by(version.frames.to_table(filter=f"episode_id IN ({sql_strings(wanted)})"), "episode_id")
    ids = to_numpy(table["episode_id"])
    bounds = np.flatnonzero(ids[1:] != ids[:-1]) + 1
    starts = np.concatenate([[0], bounds])
    ends = np.concatenate([bounds, [len(ids)]])
    rows = {str(ids[s]): table.slice(s, e - s) for s, e in zip(starts, ends, strict=True)}
    return [episode_from_tables(meta[eid], rows[eid]) for eid in wanted]


def read_episode(ref: DatasetRef | str, episode_id: str) -> Episode:
    return read_episodes(ref, [episode_id])[0]
