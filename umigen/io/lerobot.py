"""LeRobot dataset v3 (what ``lerobot.datasets.LeRobotDataset`` reads) ⇄ episodes.

Layout written (``<root>/``)::

    meta/info.json                          codebase_version v3.0, fps, features, paths, counts
    meta/stats.json                         per feature: min, max, mean, std, count, q01 … q99
    meta/tasks.parquet                      task_index, indexed by the task string (pandas index)
    meta/episodes/chunk-000/file-000.parquet  one row per episode: length, tasks, data file, its rows
    data/chunk-000/file-000.parquet         one row per frame (files of at most ~100 MB)
    meta/umigen.json                        frame of the clouds, where they came from, each episode's
                                            id and metadata (so an import restores them)

Features: ``observation.state`` (S,) = ``agent_pos``, ``action`` (A,), ``observation.point_cloud``
(N, 6) xyz + rgb in the base or the camera frame, and ``observation.ee_pose`` / ``observation.cam_pose``
(7,) xyz + qxyzw when every episode has them; plus LeRobot's ``timestamp`` (frame / fps),
``frame_index``, ``episode_index``, ``index`` and ``task_index``. No images or videos.
"""

from __future__ import annotations

import json
import shutil
import tempfile
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from schemas.episode import Episode, EpisodeMeta
from schemas.errors import InputError
from umigen.geometry import apply, pose7_to_matrix
from umigen.io.dp3_zarr import cam_clouds, dense_clouds

CODEBASE_VERSION = "v3.0"
STATE, ACTION, CLOUD = "observation.state", "action", "observation.point_cloud"
EE_POSE, CAM_POSE = "observation.ee_pose", "observation.cam_pose"
INFO, STATS, TASKS, UMIGEN = "meta/info.json", "meta/stats.json", "meta/tasks.parquet", "meta/umigen.json"
DATA_PATH = "data/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet"
EPISODES_PATH = "meta/episodes/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet"
CHUNK_SIZE, FILE_MB = 1000, 100
QUANTILES = {"q01": 0.01, "q10": 0.10, "q50": 0.50, "q90": 0.90, "q99": 0.99}
FRAMES = ("base", "cam")


def _clouds(ep: Episode, frame: str) -> np.ndarray:
    """(T, N, 6) clouds in ``frame``, padding filled by repeating real points (no per-frame count)."""
    return dense_clouds(ep) if frame == "base" else cam_clouds(ep)


def _check_alike(episodes: Sequence[Episode]) -> None:
    first = episodes[0]
    for ep in episodes[1:]:
        for what, a, b in (
            ("point_cloud", ep.num_points, first.num_points),
            ("agent_pos", ep.agent_pos.shape[1], first.agent_pos.shape[1]),
            ("action", ep.action.shape[1], first.action.shape[1]),
        ):
            if a != b:
                raise InputError(
                    ep.meta.episode_id,
                    what,
                    f"{a} wide, episode {first.meta.episode_id!r} {b}: one layout per export",
                )


def feature_stats(values: np.ndarray) -> dict[str, list]:
    """LeRobot's per-feature statistics of (T, ..., C) values, per last-axis channel."""
    flat = (
        values.reshape(-1, values.shape[-1]).astype(np.float64) if values.ndim > 1 else values.reshape(-1, 1)
    )
    out = {
        "min": flat.min(axis=0).tolist(),
        "max": flat.max(axis=0).tolist(),
        "mean": flat.mean(axis=0).tolist(),
        "std": flat.std(axis=0).tolist(),
        "count": [len(values)],
    }
    out.update({k: np.quantile(flat, q, axis=0).tolist() for k, q in QUANTILES.items()})
    return out


def _feature(dtype: str, shape: tuple[int, ...]) -> dict:
    return {"dtype": dtype, "shape": list(shape), "names": None}


def _hf_feature(shape: tuple[int, ...], dtype: str) -> dict:
    if len(shape) == 2:
        return {"shape": list(shape), "dtype": dtype, "_type": "Array2D"}
    if shape == (1,):
        return {"dtype": dtype, "_type": "Value"}
    return {"feature": {"dtype": dtype, "_type": "Value"}, "length": shape[0], "_type": "List"}


def _columns(
    episodes: Sequence[Episode],
    frame: str,
    fps: float,
    first_index: int,
    tasks: dict[str, int],
    first_episode: int,
    poses: list[str],
) -> dict[str, np.ndarray]:
    T = [e.length for e in episodes]
    cols = {
        STATE: np.concatenate([e.agent_pos for e in episodes]),
        CLOUD: np.concatenate([_clouds(e, frame) for e in episodes]),
        ACTION: np.concatenate([e.action for e in episodes]),
    }
    stacks = {EE_POSE: [e.ee_pose for e in episodes], CAM_POSE: [e.cam_pose for e in episodes]}
    for key in poses:
        stack = [p for p in stacks[key] if p is not None]
        assert len(stack) == len(episodes), f"{key} is written only when every episode has one"
        cols[key] = np.concatenate(stack)
    frame_index = np.concatenate([np.arange(t) for t in T])
    cols["timestamp"] = (frame_index / fps).astype(np.float32)
    cols["frame_index"] = frame_index.astype(np.int64)
    cols["episode_index"] = np.repeat(np.arange(first_episode, first_episode + len(T)), T).astype(np.int64)
    cols["index"] = np.arange(first_index, first_index + sum(T), dtype=np.int64)
    cols["task_index"] = np.repeat([tasks[_task(e)] for e in episodes], T).astype(np.int64)
    return cols


def _task(ep: Episode) -> str:
    return ep.meta.task or "unknown"


def _arrow(values: np.ndarray) -> pa.Array:
    if values.ndim == 1:
        return pa.array(values)
    if values.ndim == 2:
        return pa.FixedSizeListArray.from_arrays(pa.array(values.reshape(-1)), values.shape[1])
    offsets = np.arange(0, values.shape[0] * values.shape[1] + 1, dtype=np.int32) * values.shape[2]
    inner = pa.ListArray.from_arrays(pa.array(offsets, pa.int32()), pa.array(values.reshape(-1)))
    outer = np.arange(0, values.shape[0] + 1, dtype=np.int32) * values.shape[1]
    return pa.ListArray.from_arrays(pa.array(outer, pa.int32()), inner)


def _files(episodes: Sequence[Episode]) -> list[list[int]]:
    """Episode indices per data file: consecutive episodes, each file at most ``FILE_MB`` of clouds
    (a longer episode gets a file of its own)."""
    groups: list[list[int]] = [[]]
    size = 0.0
    for i, ep in enumerate(episodes):
        mb = ep.point_cloud.nbytes / 2**20
        if groups[-1] and size + mb > FILE_MB:
            groups.append([])
            size = 0.0
        groups[-1].append(i)
        size += mb
    return groups


def _replaceable(path: Path) -> bool:
    return (path / INFO).is_file() and (path / "data").is_dir()


def write_lerobot(
    path: Path | str,
    episodes: Sequence[Episode],
    frame: str = "base",
    fps: int = 10,
    provenance: dict | None = None,
) -> Path:
    """Write ``episodes`` as a LeRobot v3 dataset at ``path``, atomically (a temporary sibling folder
    renamed at the end; missing parent folders are created). An existing ``path`` is replaced only if
    it is a LeRobot dataset itself. ``provenance`` (source URI and version, spec hashes) goes into
    ``meta/umigen.json`` beside the frame and each episode's id and metadata."""
    path = Path(path)
    if not episodes:
        raise InputError(path, "<out>", "no episodes to export")
    if frame not in FRAMES:
        raise InputError("<command line>", "--frame", f"expected base or cam, got {frame!r}")
    if fps < 1:
        raise InputError("<command line>", "--fps", f"must be a positive whole number, got {fps}")
    if path.exists() and not _replaceable(path):
        raise InputError(path, "<out>", "exists and is not a LeRobot dataset: refusing to replace it")
    _check_alike(episodes)
    poses = [
        k
        for k, attr in ((EE_POSE, "ee_pose"), (CAM_POSE, "cam_pose"))
        if all(getattr(e, attr) is not None for e in episodes)
    ]
    tasks = {t: i for i, t in enumerate(dict.fromkeys(_task(e) for e in episodes))}
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{path.name}.", dir=path.parent))
    try:
        _write(tmp, episodes, frame, fps, tasks, poses, provenance or {})
        if path.exists():
            shutil.rmtree(path)
        tmp.rename(path)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return path


def _write(root: Path, episodes, frame, fps, tasks, poses, provenance) -> None:
    all_cols, rows, index = {}, [], 0
    features: dict[str, dict] = {}
    for file_index, group in enumerate(_files(episodes)):
        chunk, file = divmod(file_index, CHUNK_SIZE)
        eps = [episodes[i] for i in group]
        cols = _columns(eps, frame, fps, index, tasks, group[0], poses)
        features = {k: _feature(str(v.dtype), v.shape[1:] or (1,)) for k, v in cols.items()}
        schema_meta = {
            "huggingface": json.dumps(
                {
                    "info": {
                        "features": {
                            k: _hf_feature(tuple(f["shape"]), f["dtype"]) for k, f in features.items()
                        }
                    }
                }
            )
        }
        table = pa.table({k: _arrow(v) for k, v in cols.items()}).replace_schema_metadata(schema_meta)
        out = root / DATA_PATH.format(chunk_index=chunk, file_index=file)
        out.parent.mkdir(parents=True, exist_ok=True)
        pq.write_table(table, out)
        start = 0
        for i, ep in zip(group, eps, strict=True):
            row = {
                "episode_index": i,
                "tasks": [_task(ep)],
                "length": ep.length,
                "data/chunk_index": chunk,
                "data/file_index": file,
                "dataset_from_index": index + start,
                "dataset_to_index": index + start + ep.length,
            }
            for k, v in cols.items():
                for stat, value in feature_stats(v[start : start + ep.length]).items():
                    row[f"stats/{k}/{stat}"] = value
            row["meta/episodes/chunk_index"], row["meta/episodes/file_index"] = 0, 0
            rows.append(row)
            start += ep.length
        index += start
        for k, v in cols.items():
            all_cols.setdefault(k, []).append(v)
    out = root / EPISODES_PATH.format(chunk_index=0, file_index=0)
    out.parent.mkdir(parents=True, exist_ok=True)
    pq.write_table(pa.Table.from_pylist(rows), out)
    stats = {k: feature_stats(np.concatenate(v)) for k, v in all_cols.items()}
    (root / STATS).write_text(json.dumps(stats, indent=2))
    _write_tasks(root / TASKS, tasks)
    info = {
        "codebase_version": CODEBASE_VERSION,
        "robot_type": None,
        "total_episodes": len(episodes),
        "total_frames": index,
        "total_tasks": len(tasks),
        "chunks_size": CHUNK_SIZE,
        "data_files_size_in_mb": FILE_MB,
        "video_files_size_in_mb": 200,
        "fps": fps,
        "splits": {"train": f"0:{len(episodes)}"},
        "data_path": DATA_PATH,
        "video_path": None,
        "features": features,
    }
    (root / INFO).write_text(json.dumps(info, indent=4))
    umigen = {
        "format": "umigen-lerobot/1",
        "frame": frame,
        **provenance,
        "episodes": [json.loads(e.meta.model_dump_json()) for e in episodes],
    }
    (root / UMIGEN).write_text(json.dumps(umigen, indent=2))


def _write_tasks(path: Path, tasks: dict[str, int]) -> None:
    """``task_index`` indexed by the task string, as pandas writes a DataFrame with an index."""
    pandas_meta = {
        "index_columns": ["__index_level_0__"],
        "column_indexes": [
            {
                "name": None,
                "field_name": None,
                "pandas_type": "unicode",
                "numpy_type": "object",
                "metadata": {"encoding": "UTF-8"},
            }
        ],
        "columns": [
            {
                "name": "task_index",
                "field_name": "task_index",
                "pandas_type": "int64",
                "numpy_type": "int64",
                "metadata": None,
            },
            {
                "name": None,
                "field_name": "__index_level_0__",
                "pandas_type": "unicode",
                "numpy_type": "object",
                "metadata": None,
            },
        ],
        "creator": {"library": "pyarrow", "version": pa.__version__},
        "pandas_version": "2.2.0",
    }
    table = pa.table(
        {"task_index": pa.array(list(tasks.values()), pa.int64()), "__index_level_0__": pa.array(list(tasks))}
    )
    pq.write_table(table.replace_schema_metadata({"pandas": json.dumps(pandas_meta)}), path)


def _read_json(path: Path, what: str) -> dict:
    if not path.is_file():
        raise InputError(path, "<file>", f"missing: not a LeRobot v3 dataset ({what})")
    try:
        return json.loads(path.read_text())
    except json.JSONDecodeError as err:
        raise InputError(path, "<json>", str(err)) from None


def _cloud_feature(features: dict, info_path: Path) -> str:
    if CLOUD in features:
        return CLOUD
    for name, f in features.items():
        if f.get("dtype") == "float32" and len(f.get("shape", [])) == 2 and f["shape"][1] in (3, 6):
            return name
    raise InputError(info_path, "features", f"no point cloud feature ({CLOUD}, or float32 of shape [N, 3|6])")


def _tasks(root: Path) -> dict[int, str]:
    table = pq.read_table(root / TASKS)
    names = table.column("task" if "task" in table.column_names else "__index_level_0__").to_pylist()
    return {int(i): str(n) for i, n in zip(table.column("task_index").to_numpy(), names, strict=True)}


def _numpy(column: pa.ChunkedArray, shape: list[int]) -> np.ndarray:
    arr = column.combine_chunks()
    while isinstance(arr, pa.ListArray | pa.FixedSizeListArray | pa.LargeListArray):
        arr = arr.flatten()
    return arr.to_numpy(zero_copy_only=False).reshape(len(column), *[s for s in shape if shape != [1]])


def read_lerobot(path: Path | str) -> list[Episode]:
    """Episodes of a LeRobot v3 dataset with ``observation.state``, ``action`` and a point cloud
    feature (LeRobot's own, or one exported here: its ``meta/umigen.json`` restores ids, metadata and,
    for a camera-frame export, the base frame via ``observation.cam_pose``)."""
    root = Path(path)
    info_path = root / INFO
    info = _read_json(info_path, "meta/info.json")
    if not str(info.get("codebase_version", "")).startswith("v3"):
        raise InputError(
            info_path, "codebase_version", f"expected v3.x, got {info.get('codebase_version')!r}"
        )
    features = info.get("features", {})
    for key in (STATE, ACTION):
        if key not in features:
            raise InputError(info_path, f"features.{key}", "missing")
    cloud_key = _cloud_feature(features, info_path)
    ours = _read_json(root / UMIGEN, "meta/umigen.json") if (root / UMIGEN).is_file() else {}
    frame = ours.get("frame", "base")
    if frame == "cam" and CAM_POSE not in features:
        raise InputError(
            root / UMIGEN,
            "frame",
            f"camera-frame clouds without {CAM_POSE} cannot be placed in the base frame",
        )
    files = sorted((root / "data").glob("chunk-*/file-*.parquet"))
    if not files:
        raise InputError(root / "data", "<folder>", "no data/chunk-*/file-*.parquet")
    wanted = [
        k
        for k in (
            STATE,
            ACTION,
            cloud_key,
            EE_POSE,
            CAM_POSE,
            "timestamp",
            "episode_index",
            "frame_index",
            "task_index",
        )
        if k in features
    ]
    table = pa.concat_tables([pq.read_table(f, columns=wanted) for f in files]).sort_by(
        [("episode_index", "ascending"), ("frame_index", "ascending")]
    )
    arrays = {k: _numpy(table.column(k), features[k]["shape"]) for k in wanted}
    tasks = _tasks(root) if (root / TASKS).is_file() else {}
    metas = [EpisodeMeta.model_validate(m) for m in ours.get("episodes", [])]
    index = arrays["episode_index"]
    out = []
    for n, e in enumerate(np.unique(index)):
        rows = np.flatnonzero(index == e)
        cloud = arrays[cloud_key][rows].astype(np.float32)
        if cloud.shape[2] == 3:
            cloud = np.concatenate([cloud, np.zeros_like(cloud)], axis=2)
        meta = (
            metas[n]
            if n < len(metas)
            else EpisodeMeta(
                episode_id=f"{root.name}-{int(e)}",
                task=tasks.get(int(arrays["task_index"][rows[0]]), ""),
                source=f"lerobot:{root.name}#{int(e)}",
            )
        )
        pose = {
            k: arrays[key][rows].astype(np.float32)
            for k, key in (("ee_pose", EE_POSE), ("cam_pose", CAM_POSE))
            if key in arrays
        }
        cam = None
        if frame == "cam":
            cam = cloud
            T_base_cam = pose7_to_matrix(pose["cam_pose"].astype(np.float64))
            xyz = apply(T_base_cam, cam[..., :3].astype(np.float64))
            cloud = np.concatenate([xyz.astype(np.float32), cam[..., 3:]], axis=2)
        stamps = arrays["timestamp"][rows].astype(np.float64) if "timestamp" in arrays else None
        out.append(
            Episode(
                meta=meta,
                point_cloud=cloud,
                point_cloud_cam=cam,
                agent_pos=arrays[STATE][rows].astype(np.float32),
                action=arrays[ACTION][rows].astype(np.float32),
                timestamp_s=stamps,
                ee_pose=pose.get("ee_pose"),
                cam_pose=pose.get("cam_pose"),
            )
        )
    return out
