"""Training batches from a Lance dataset version (DESIGN.md §6): the only module here that reads Lance.

``frames.lance`` under the dataset URI holds one row per frame. The policy's cloud column is chosen by
``(camera, frame)`` (``constants.POINT_COLUMNS``: ``point_cloud``, ``wrist_view_cam`` or
``point_cloud_cam``, ``front_point_cloud``), each M points of xyz + rgb 0–255 per frame, compressed
(``schemas.cloud_column``) or a ``fixed_size_list<float32>[M*6]``,
with its optional count column (``constants.COUNT_COLUMNS``: how many leading points are real);
``agent_pos`` and ``action`` are ``list<float32>``.

Actions and states of all selected frames are read once into memory. Clouds are either preprocessed
once into memory (``loader="memory"``: windows are then sliced from numpy, the fast path) or taken per
batch from Lance with one ``take`` of the batch's sorted unique rows (``loader="lance"``: bounded
memory). A processor whose sampling is random (iDP3) keeps its frames prepared (steps applied) and
draws every batch's points anew, from a generator seeded by ``(seed, step)``, so a resumed run draws
what the uninterrupted one would. ``bench/policy.py`` times the loaders against a training step.
"""

from __future__ import annotations

from dataclasses import dataclass

import lance
import numpy as np
import pyarrow as pa
import torch

from schemas import InputError, cloud_column
from schemas.policy import DiffusionPolicyConfig, TrainConfig
from umigen.policy.common.points import CloudProcessor
from umigen.policy.constants import (
    ACTION,
    COL_EPISODE,
    COL_FRAME,
    COUNT_COLUMNS,
    FRAMES_TABLE,
    OBS,
    OBS_POINTS,
    OBS_STATE,
    POINT_COLUMNS,
)
from umigen.policy.windows import BatchSampler, sequence_windows

READ_CHUNK_ROWS = 2048
POINT_STATS_FRAMES = 4096  # lance loader: cloud xyz limits from this many evenly spaced frames
POINT_DRAWS = 1  # stream of a step's random point draws, beside the batch sampler's (seed, epoch)


def parse_dataset(spec: str) -> tuple[str, int | str | None]:
    """``URI``, ``URI@<version number>`` or ``URI@<tag>`` → (URI, version or tag or None)."""
    uri, sep, ref = spec.rpartition("@")
    if not sep or not uri or "/" in ref:
        return spec, None
    return uri, int(ref) if ref.isdigit() else ref


def open_frames(spec: str, storage_options: dict[str, str] | None = None) -> lance.LanceDataset:
    """The ``frames.lance`` table of a dataset version, or InputError naming what is missing
    (``storage_options``: Lance's object-store options for a remote URI: credentials, endpoint)."""
    uri, version = parse_dataset(spec)
    path = f"{uri.rstrip('/')}/{FRAMES_TABLE}"
    try:
        return lance.dataset(path, version=version, storage_options=storage_options)
    except (ValueError, OSError) as err:
        what = "not found" if version is None else f"version {version!r} not found"
        raise InputError(path, "version" if version is not None else "uri", f"{what} ({err})") from None


def point_column(config: DiffusionPolicyConfig, columns: list[str], path: str) -> str:
    """The column of ``columns`` holding ``config``'s cloud (``constants.POINT_COLUMNS``), or
    InputError naming the dataset's missing column."""
    candidates = POINT_COLUMNS[(config.points.camera, config.points.frame)]
    for name in candidates:
        if name in columns:
            return name
    raise InputError(path, candidates[-1], f"column missing (needed for {config.points})")


def _list_column(table: pa.Table, name: str, path: str) -> np.ndarray:
    """A list<float32> column of equal-length rows → (rows, D) float32."""
    col = table.column(name).combine_chunks()
    if col.null_count:
        raise InputError(path, name, f"{col.null_count} rows are null")
    if not isinstance(col, pa.ListArray | pa.LargeListArray | pa.FixedSizeListArray):
        raise InputError(path, name, f"holds {col.type}, expected lists of numbers")
    lengths = np.unique(col.value_lengths().to_numpy())
    if len(lengths) != 1:
        raise InputError(path, name, f"rows have different lengths {lengths.tolist()}")
    return col.flatten().to_numpy().astype(np.float32).reshape(len(col), int(lengths[0]))


def _clouds(table: pa.Table, name: str, path: str) -> tuple[np.ndarray, np.ndarray | None]:
    """A cloud column, stored compact (``schemas.cloud_column``) or as fixed_size_list<float32>[M*6]
    → ((rows, M, 6) float32, point counts (rows,) or None)."""
    col = table.column(name).combine_chunks()
    if col.null_count:
        raise InputError(path, name, f"{col.null_count} of the selected rows are null")
    clouds = cloud_column.read(table, name)
    assert clouds is not None, "cloud_column.read gives None only when every row is null"
    count_name = COUNT_COLUMNS.get(name)
    if count_name not in table.column_names:
        return clouds, None
    counts = table.column(count_name).combine_chunks()
    if isinstance(counts, pa.FixedSizeListArray):  # an extras column: one value per frame
        counts = counts.flatten()
    return clouds, counts.to_numpy()


@dataclass
class FrameIndex:
    """Selected frames in (episode_id, frame) order: ``rows`` (F,) their row offsets in the table;
    episode ``e`` is positions ``starts[e] : starts[e] + lengths[e]``."""

    episode_ids: list[str]
    starts: np.ndarray
    lengths: np.ndarray
    rows: np.ndarray


def read_index(ds: lance.LanceDataset, path: str, episodes: list[str] | None) -> FrameIndex:
    table = ds.to_table(columns=[COL_EPISODE, COL_FRAME])
    ids = np.asarray(table.column(COL_EPISODE).to_pylist(), dtype=object)
    frames = table.column(COL_FRAME).to_numpy()
    if episodes is not None:
        unknown = sorted(set(episodes) - set(ids.tolist()))
        if unknown:
            raise InputError(path, COL_EPISODE, f"episodes not in the dataset: {unknown[:5]}")
        keep = np.isin(ids, episodes)
    else:
        keep = np.ones(len(ids), dtype=bool)
    rows = np.flatnonzero(keep)
    if len(rows) == 0:
        raise InputError(path, COL_EPISODE, "no frames selected")
    rows = rows[np.lexsort((frames[rows], ids[rows]))]
    names, starts, lengths = np.unique(ids[rows], return_index=True, return_counts=True)
    sorted_frames = frames[rows]
    for name, s, n in zip(names, starts, lengths, strict=True):
        if np.any(np.diff(sorted_frames[s : s + n]) != 1):
            raise InputError(path, COL_FRAME, f"episode {name!r} frames are not consecutive")
    return FrameIndex(names.tolist(), starts, lengths, rows)


class TrainingData:
    """Windows of one dataset version for one policy config, and their batches as torch tensors
    (``storage_options``: as ``open_frames``; not part of the config, which checkpoints keep)."""

    def __init__(
        self, config: TrainConfig, processor: CloudProcessor, storage_options: dict[str, str] | None = None
    ) -> None:
        policy = config.policy
        self.ds = open_frames(config.dataset, storage_options)
        self.path = f"{parse_dataset(config.dataset)[0]}/{FRAMES_TABLE}"
        self.column = point_column(policy, self.ds.schema.names, self.path)
        self.processor = processor
        self.seed = config.seed
        self.n_obs = policy.n_obs_steps
        self.index = read_index(self.ds, self.path, config.episodes)
        self.source_points = cloud_column.field_points(self.ds.schema.field(self.column))
        rows = self._take(self.index.rows, [OBS_STATE, ACTION])
        self.state = _list_column(rows, OBS_STATE, self.path)
        self.action = _list_column(rows, ACTION, self.path)
        self._check_dims(policy)
        self.windows = sequence_windows(
            self.index.starts,
            self.index.lengths,
            policy.horizon,
            pad_before=policy.n_obs_steps - 1,
            pad_after=policy.n_action_steps - 1,
        )
        self.sampler = BatchSampler(len(self.windows), config.batch_size, config.seed)
        count = COUNT_COLUMNS.get(self.column)
        self.cloud_columns = [self.column, count] if count in self.ds.schema.names else [self.column]
        self.cloud_columns += cloud_column.relative_to(self.ds.schema.field(self.column)) or ()
        self.points, self.kept = self._load_clouds() if config.loader == "memory" else (None, None)

    def _check_dims(self, policy: DiffusionPolicyConfig) -> None:
        meta = policy.shape_meta
        for name, values, want in (
            (OBS_STATE, self.state, meta.state_dim),
            (ACTION, self.action, meta.action_dim),
        ):
            if values.shape[1] != want:
                raise InputError(
                    self.path, name, f"has {values.shape[1]} values per frame, the policy expects {want}"
                )

    def _take(self, rows: np.ndarray, columns: list[str]) -> pa.Table:
        """Rows (any order) of ``columns``; read in ascending order, returned in the order asked."""
        order = np.argsort(rows, kind="stable")
        table = self.ds.take(rows[order].tolist(), columns=columns)
        return table.take(pa.array(np.argsort(order), pa.int64()))

    def _process(self, table: pa.Table) -> tuple[np.ndarray, np.ndarray | None]:
        """Rows of the cloud columns → the processor's inputs (K, N, C), or, when its sampling is
        random, its prepared frames (K, M, C) and their kept counts (K,)."""
        clouds, counts = _clouds(table, self.column, self.path)
        if self.processor.deterministic:
            return self.processor.frames(clouds, counts), None
        return self.processor.prepare_frames(clouds, counts)

    def _load_clouds(self) -> tuple[np.ndarray, np.ndarray | None]:
        parts = [
            self._process(self._take(self.index.rows[lo : lo + READ_CHUNK_ROWS], self.cloud_columns))
            for lo in range(0, len(self.index.rows), READ_CHUNK_ROWS)
        ]
        points = np.concatenate([p for p, _ in parts])
        kept = [k for _, k in parts if k is not None]  # every part has its counts, or none has
        return points, np.concatenate(kept) if kept else None

    def clouds(self, positions: np.ndarray, step: int = 0) -> np.ndarray:
        """Processed clouds (K, N, C) of frame positions (K,) for training step ``step``."""
        if self.points is not None:
            points, kept = self.points[positions], None if self.kept is None else self.kept[positions]
        else:
            unique, inverse = np.unique(positions, return_inverse=True)
            points, kept = self._process(self._take(self.index.rows[unique], self.cloud_columns))
            points, kept = points[inverse], None if kept is None else kept[inverse]
        if kept is None:
            return points
        return self.processor.draw(points, kept, np.random.default_rng([self.seed, step, POINT_DRAWS]))

    def limits(self, normalize_points: bool) -> dict[str, tuple[np.ndarray, np.ndarray]]:
        """Per-dimension (min, max) of actions, states and (if asked) processed cloud xyz."""
        out = {
            ACTION: (self.action.min(0), self.action.max(0)),
            OBS_STATE: (self.state.min(0), self.state.max(0)),
        }
        if normalize_points:
            n = len(self.index.rows)
            sample = np.linspace(0, n - 1, min(n, POINT_STATS_FRAMES)).astype(np.int64)
            clouds = self.points if self.points is not None else self.clouds(sample)
            if self.kept is not None:  # prepared frames: their real rows only
                clouds = clouds[np.arange(clouds.shape[1])[None, :] < self.kept[:, None]]
            xyz = clouds[..., :3].reshape(-1, 3)
            out[OBS_POINTS] = (xyz.min(0), xyz.max(0))
        return out

    def batch(self, step: int) -> dict:
        """The training batch of ``step``: obs (B, To, N, C) and (B, To, S), action (B, H, A)."""
        win = self.windows[self.sampler.indices(step)]
        obs_pos = win[:, : self.n_obs]
        clouds = self.clouds(obs_pos.reshape(-1), step).reshape(*obs_pos.shape, *self.clouds_shape)
        return {
            OBS: {OBS_POINTS: torch.from_numpy(clouds), OBS_STATE: torch.from_numpy(self.state[obs_pos])},
            ACTION: torch.from_numpy(self.action[win]),
        }

    @property
    def clouds_shape(self) -> tuple[int, int]:
        return self.processor.num_points, self.processor.channels
