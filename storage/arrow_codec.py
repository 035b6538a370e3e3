"""Episode ⇄ Arrow tables in the column contract of DESIGN.md §6.

The clouds ``point_cloud`` and ``point_cloud_cam`` are stored one compressed frame per row
(``schemas.cloud_column``); a dataset written before holds them as ``fixed_size_list<float32>[N*6]``
and keeps that layout (``frames_table(..., compact=False)``); both read back alike.

Per-frame arrays become columns of ``frames.lance``; ``Episode.extras`` arrays of shape (T, ...) become
extra fixed-size-list columns named by their key, of the array's own number type, with the per-frame
shape in the field's metadata (``umigen.shape``), so they read back with their dtype and shape. The
episode's metadata becomes one row of ``episodes.lance`` (its full ``EpisodeMeta`` JSON in
``meta_json``).
"""

from __future__ import annotations

import json
from typing import Any

import numpy as np
import pyarrow as pa
from numpy.typing import NDArray

from schemas import cloud_column
from schemas.arrays import F32Array, FloatArray, I32Array
from schemas.arrow import Field, field, fixed_size_lists, list_size, list_values, lists, sort_by, to_numpy
from schemas.episode import Episode, EpisodeMeta
from schemas.errors import InputError

LINEAGE_COLUMNS = ("source_episode_id", "placement_id", "perturbation_id", "generated", "vao")
OPTIONAL_FIXED = ("point_cloud_cam", "ee_pose", "cam_pose")
CLOUD_COLUMNS = ("point_cloud", "point_cloud_cam")
EXTRA_SHAPE = b"umigen.shape"
"""Field metadata of an extras column: the JSON per-frame shape of its array."""


def _fixed(array: FloatArray | None, T: int, width: int) -> pa.Array[Any]:
    """(T, ...) float32 → fixed_size_list<float32>[width]; None → a null column."""
    typ = pa.list_(pa.float32(), width)
    if array is None:
        return pa.nulls(T, typ)
    flat = np.ascontiguousarray(array, dtype=np.float32).reshape(-1)
    return fixed_size_lists(pa.array(flat, pa.float32()), width)


def _ragged(array: F32Array) -> pa.Array[Any]:
    """(T, D) float32 → list<float32> (D may differ between sources)."""
    T, D = array.shape
    offsets = pa.array(np.arange(0, (T + 1) * D, D, dtype=np.int32), pa.int32())
    return lists(offsets, pa.array(array.reshape(-1), pa.float32()))


CAM_RELATIVE_TO = ("point_cloud", "cam_pose")
"""What the camera-frame cloud is stored against (``schemas.cloud_column``)."""


def _cloud(
    array: F32Array | None,
    counts: I32Array,
    T: int,
    N: int,
    compact: bool,
    relative: tuple[F32Array, F32Array | None] | None = None,
) -> pa.Array[Any]:
    """(T, N, 6) float32 → the stored cloud column (compact or fixed-size; a compact one against
    ``relative``'s base clouds and poses when the poses exist); None → a null column."""
    if not compact:
        return _fixed(array, T, N * 6)
    if array is None:
        return pa.nulls(T, pa.binary())
    base, poses = relative if relative is not None else (None, None)
    against = (base, poses) if base is not None and poses is not None else None
    return cloud_column.encode(np.asarray(array, dtype=np.float32), counts, against)


def frames_table(episode: Episode, compact: bool = True) -> pa.Table:
    """One row per frame of ``episode``; clouds stored compact (``schemas.cloud_column``), or as
    fixed-size lists (``compact=False``: into a dataset written before)."""
    T, N = episode.length, episode.num_points
    lin = episode.meta.lineage
    cols: dict[str, pa.Array[Any]] = {
        "episode_id": pa.array([episode.meta.episode_id] * T, pa.string()),
        "frame": pa.array(np.arange(T, dtype=np.int32)),
        "point_cloud": _cloud(episode.point_cloud, episode.point_count, T, N, compact),
        "point_count": pa.array(episode.point_count, pa.int32()),
        "point_cloud_cam": _cloud(
            episode.point_cloud_cam,
            episode.point_count,
            T,
            N,
            compact,
            (episode.point_cloud, episode.cam_pose),
        ),
        "agent_pos": _ragged(episode.agent_pos),
        "action": _ragged(episode.action),
        "ee_pose": _fixed(episode.ee_pose, T, 7),
        "cam_pose": _fixed(episode.cam_pose, T, 7),
        "gripper": pa.array(episode.gripper, pa.float32())
        if episode.gripper is not None
        else pa.nulls(T, pa.float32()),
        "timestamp_s": pa.array(episode.timestamp_s, pa.float64())
        if episode.timestamp_s is not None
        else pa.nulls(T, pa.float64()),
        "source_episode_id": pa.array([lin.source_episode_id] * T, pa.string()),
        "placement_id": pa.array([lin.placement_id] * T, pa.int32()),
        "perturbation_id": pa.array([lin.perturbation_id] * T, pa.int32()),
        "generated": pa.array([lin.generated] * T, pa.bool_()),
        "vao": pa.array([lin.vao] * T, pa.bool_()),
    }
    shapes: dict[str, bytes] = {}
    for key, value in sorted(episode.extras.items()):
        if key in cols:
            raise ValueError(f"Episode.extras[{key!r}] would overwrite a contract column")
        if value.shape[0] != T:
            raise ValueError(f"Episode.extras[{key!r}] has {value.shape[0]} frames, expected {T}")
        if value.dtype.kind not in "biuf":
            raise InputError(
                episode.meta.episode_id, f"extras.{key}", f"holds {value.dtype}: only numbers are stored"
            )
        flat = pa.array(np.ascontiguousarray(value).reshape(-1))
        cols[key] = fixed_size_lists(flat, int(np.prod(value.shape[1:])))
        shapes[key] = json.dumps(list(value.shape[1:])).encode()
    clouds: dict[str, Field] = {
        "point_cloud": cloud_column.cloud_field("point_cloud", N),
        "point_cloud_cam": cloud_column.cloud_field("point_cloud_cam", N, CAM_RELATIVE_TO),
    }
    clouds = clouds if compact else {}
    schema = pa.schema(
        clouds.get(k) or pa.field(k, c.type, metadata={EXTRA_SHAPE: shapes[k]} if k in shapes else None)
        for k, c in cols.items()
    )
    return pa.Table.from_arrays(list(cols.values()), schema=schema)


def points_per_frame(field: Field) -> int | None:
    """Points per frame of a cloud column of ``frames.lance`` (xyz + rgb per point: ``point_cloud``,
    ``point_cloud_cam``, an extra of shape (N, 6)); None for another column."""
    shape = (field.metadata or {}).get(EXTRA_SHAPE)
    if shape is not None:
        dims = json.loads(shape)
        return dims[0] if len(dims) == 2 and dims[1] == 6 else None
    if field.name in CLOUD_COLUMNS:
        return cloud_column.field_points(field)
    return None


def episode_row(
    episode: Episode, flow_run_id: str | None, frames_version: int, content_hash: str
) -> dict[str, str | int | bool | None]:
    """The ``episodes.lance`` row of ``episode``."""
    m, lin = episode.meta, episode.meta.lineage
    return {
        "episode_id": m.episode_id,
        "length": episode.length,
        "num_points": episode.num_points,
        "task": m.task,
        "embodiment": m.embodiment,
        "source": m.source,
        "source_episode_id": lin.source_episode_id,
        "placement_id": lin.placement_id,
        "perturbation_id": lin.perturbation_id,
        "generated": lin.generated,
        "vao": lin.vao,
        "spec_hash": m.spec_hash,
        "flow_run_id": flow_run_id,
        "success": m.success,
        "frames_version": frames_version,
        "meta_json": m.model_dump_json(),
        "content_hash": content_hash,
    }


EPISODES_SCHEMA = pa.schema(
    [
        ("episode_id", pa.string()),
        ("length", pa.int32()),
        ("num_points", pa.int32()),
        ("task", pa.string()),
        ("embodiment", pa.string()),
        ("source", pa.string()),
        ("source_episode_id", pa.string()),
        ("placement_id", pa.int32()),
        ("perturbation_id", pa.int32()),
        ("generated", pa.bool_()),
        ("vao", pa.bool_()),
        ("spec_hash", pa.string()),
        ("flow_run_id", pa.string()),
        ("success", pa.bool_()),
        ("frames_version", pa.int64()),
        ("meta_json", pa.string()),
        ("content_hash", pa.string()),
    ]
)


def _unragged(column: pa.ChunkedArray[Any]) -> F32Array:
    flat = list_values(column).astype(np.float32, copy=False)
    return flat.reshape(len(column), -1)


def _extra(frames: pa.Table, name: str, N: int) -> NDArray[Any] | None:
    """An extras column as (T, *shape) of its stored number type; one written before shapes were
    recorded comes back as (T, N, 6) float32 when it is N points wide, else (T, width)."""
    column, stored = frames[name], field(frames.schema, name)
    if column.null_count == len(column):
        return None
    T = len(column)
    if stored.metadata and EXTRA_SHAPE in stored.metadata:
        return list_values(column).reshape(T, *json.loads(stored.metadata[EXTRA_SHAPE]))
    width = list_size(stored)
    value = list_values(column).astype(np.float32, copy=False).reshape(T, width)
    return value.reshape(T, -1, 6) if width % 6 == 0 and width // 6 == N else value


def episode_from_tables(meta_json: str, frames: pa.Table) -> Episode:
    """Rebuild an Episode from its ``meta_json`` and its frame rows (any order)."""
    meta = EpisodeMeta.model_validate_json(meta_json)
    order = to_numpy(frames["frame"])
    if len(order) > 1 and not (order[:-1] < order[1:]).all():
        frames = sort_by(frames, "frame")
    T = frames.num_rows
    N = cloud_column.field_points(field(frames.schema, "point_cloud"))
    contract = {"episode_id", "frame", "point_count", "agent_pos", "action", "gripper", "timestamp_s"}
    contract |= {"point_cloud", *OPTIONAL_FIXED, *LINEAGE_COLUMNS}
    extras: dict[str, NDArray[Any]] = {}
    for name in frames.column_names:
        if name not in contract and (value := _extra(frames, name, N)) is not None:
            extras[name] = value
    gripper, stamps = frames["gripper"], frames["timestamp_s"]
    point_cloud = cloud_column.read(frames, "point_cloud")
    if point_cloud is None:
        raise ValueError(f"episode {meta.episode_id}: every frame's point_cloud is null")
    return Episode(
        meta=meta,
        point_cloud=point_cloud,
        point_count=to_numpy(frames["point_count"]).astype(np.int32),
        point_cloud_cam=cloud_column.read(frames, "point_cloud_cam", base=point_cloud),
        agent_pos=_unragged(frames["agent_pos"]),
        action=_unragged(frames["action"]),
        ee_pose=cloud_column.fixed_rows(frames["ee_pose"], (7,)),
        cam_pose=cloud_column.fixed_rows(frames["cam_pose"], (7,)),
        gripper=None if gripper.null_count == T else to_numpy(gripper).astype(np.float32),
        timestamp_s=None if stamps.null_count == T else to_numpy(stamps).astype(np.float64),
        extras=extras,
    )
