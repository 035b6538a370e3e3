"""DP3 / DemoGen replay-buffer zarr (DESIGN.md §4.3) ⇄ episodes in the base frame.

Layout: ``data/point_cloud`` (ΣT, N, 6) xyz + rgb, ``data/state`` or ``data/agent_pos`` (ΣT, S),
``data/action`` (ΣT, A), ``meta/episode_ends`` (E,) cumulative frame counts. Exported zarrs use
zarr format 2 (what DP3 and DemoGen read).
"""

from __future__ import annotations

import shutil
import tempfile
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import zarr
import zarr.errors

from schemas.episode import Episode, EpisodeMeta
from schemas.errors import InputError

STATE_KEYS = ("state", "agent_pos")


def _array(group: zarr.Group, key: str, path: Path) -> np.ndarray:
    """A numeric array of the zarr (an object array, which only a pickle codec could decode, is refused
    before any of its data is read)."""
    try:
        array = group[key]
    except KeyError:
        raise InputError(path, key, "array missing") from None
    except (ValueError, TypeError, zarr.errors.BaseZarrError) as err:
        raise InputError(path, key, f"unreadable array ({err}): a DP3 zarr holds numbers only") from None
    if not isinstance(array, zarr.Array):
        raise InputError(path, key, "a group, not an array: a DP3 zarr holds numbers only")
    if np.dtype(array.dtype).kind not in "biuf":
        raise InputError(path, key, f"holds {array.dtype}: a DP3 zarr holds numbers only")
    return np.asarray(array[:])


def read_dp3_zarr(
    path: Path | str, episodes: Sequence[int] | None = None, task: str | None = None
) -> list[Episode]:
    """Episodes of a DP3/DemoGen zarr, ids ``<stem>-<index>``; ``episodes`` selects by index."""
    path = Path(path)
    if not path.exists():
        raise InputError(path, "<file>", "zarr not found")
    try:
        root = zarr.open_group(str(path), mode="r")
    except (FileNotFoundError, ValueError, zarr.errors.BaseZarrError) as err:
        raise InputError(path, "<zarr>", f"not a zarr group ({err})") from None
    cloud = _array(root, "data/point_cloud", path)
    state_key = next((f"data/{k}" for k in STATE_KEYS if f"data/{k}" in root), None)
    if state_key is None:
        raise InputError(path, "data/state", "array missing (neither data/state nor data/agent_pos)")
    state = _array(root, state_key, path).astype(np.float32)
    action = _array(root, "data/action", path).astype(np.float32)
    ends = _array(root, "meta/episode_ends", path)
    total = len(cloud)
    if cloud.ndim != 3 or cloud.shape[2] not in (3, 6):
        raise InputError(path, "data/point_cloud", f"expected (T, N, 3 or 6), got {cloud.shape}")
    for key, values in ((state_key, state), ("data/action", action)):
        if values.ndim != 2:
            raise InputError(path, key, f"expected (T, D), got {values.shape}")
    if ends.ndim != 1 or not np.issubdtype(ends.dtype, np.integer):
        raise InputError(path, "meta/episode_ends", f"expected integer (E,), got {ends.dtype} {ends.shape}")
    ends = ends.astype(np.int64)
    if len(state) != total or len(action) != total:
        raise InputError(
            path, "data", f"point_cloud/state/action lengths differ: {total}, {len(state)}, {len(action)}"
        )
    if len(ends) == 0 or np.any(np.diff(ends) <= 0) or ends[0] <= 0 or ends[-1] != total:
        raise InputError(
            path, "meta/episode_ends", f"must increase strictly and end at {total}, got {ends.tolist()}"
        )
    if not np.all(np.isfinite(cloud)) or not np.all(np.isfinite(state)) or not np.all(np.isfinite(action)):
        raise InputError(path, "data", "holds NaN or infinite values")
    if cloud.shape[2] == 3:
        cloud = np.concatenate([cloud, np.zeros_like(cloud)], axis=2)
    cloud = cloud.astype(np.float32)
    starts = np.concatenate([[0], ends[:-1]])
    chosen = range(len(ends)) if episodes is None else episodes
    out = []
    for i in chosen:
        if not 0 <= i < len(ends):
            raise InputError(path, "episodes", f"episode index {i} out of range 0..{len(ends) - 1}")
        s, e = int(starts[i]), int(ends[i])
        meta = EpisodeMeta(
            episode_id=f"{path.stem}-{i}", task=task or path.stem, source=f"dp3-zarr:{path.name}#{i}"
        )
        out.append(
            Episode(meta=meta, point_cloud=cloud[s:e].copy(), agent_pos=state[s:e], action=action[s:e])
        )
    return out


def _is_dp3_zarr(path: Path) -> bool:
    return (path / ".zgroup").is_file() and (path / "data").is_dir() and (path / "meta").is_dir()


def dense_clouds(episode: Episode) -> np.ndarray:
    """``point_cloud`` (T, N, 6) with each frame's padding (points past ``point_count``) filled by
    repeating its real points in order: DP3's layout has no per-frame count, so padding written as
    is would read back as real points at the origin."""
    cloud, counts = episode.point_cloud, episode.point_count
    if np.all(counts == cloud.shape[1]):
        return cloud
    if np.any(counts == 0):
        frame = int(np.flatnonzero(counts == 0)[0])
        raise InputError(episode.meta.episode_id, "point_count", f"frame {frame} has no real point to export")
    index = np.arange(cloud.shape[1])[None, :] % counts[:, None]
    return np.take_along_axis(cloud, index[..., None], axis=1)


def cam_clouds(episode: Episode) -> np.ndarray:
    """``point_cloud_cam`` (T, N, 6) padded like ``dense_clouds``; refused when none is stored."""
    if episode.point_cloud_cam is None:
        raise InputError(episode.meta.episode_id, "point_cloud_cam", "none stored: export with --frame base")
    cam = Episode(
        meta=episode.meta,
        point_cloud=episode.point_cloud_cam,
        agent_pos=episode.agent_pos,
        action=episode.action,
        point_count=episode.point_count,
    )
    return dense_clouds(cam)


def write_dp3_zarr(
    path: Path | str, episodes: Sequence[Episode], frame: str = "base", attrs: dict | None = None
) -> Path:
    """Write episodes in the DP3 layout (zarr format 2, ``data/state``), atomically (temp dir + rename;
    missing parent folders are created), clouds in the ``base`` or the ``cam`` frame; ``attrs`` (and
    the frame) go into the root group's attributes under ``umigen``.

    An existing ``path`` is replaced only if it is a DP3 zarr itself; anything else there is refused.
    """
    path = Path(path)
    if not episodes:
        raise InputError(path, "<out>", "no episodes to export")
    if frame not in ("base", "cam"):
        raise InputError("<command line>", "--frame", f"expected base or cam, got {frame!r}")
    if path.exists() and not _is_dp3_zarr(path):
        raise InputError(path, "<out>", "exists and is not a DP3 zarr: refusing to replace it")
    clouds = np.concatenate([dense_clouds(e) if frame == "base" else cam_clouds(e) for e in episodes])
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{path.name}.", dir=path.parent))
    try:
        root = zarr.open_group(str(tmp / "z"), mode="w", zarr_format=2)
        root.attrs["umigen"] = {"frame": frame, **(attrs or {})}
        data = root.require_group("data")
        data["point_cloud"] = clouds
        data["state"] = np.concatenate([e.agent_pos for e in episodes])
        data["action"] = np.concatenate([e.action for e in episodes])
        root.require_group("meta")["episode_ends"] = np.cumsum([e.length for e in episodes]).astype(np.int64)
        if path.exists():
            shutil.rmtree(path)
        (tmp / "z").rename(path)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return path


def umigen_attrs(path: Path | str) -> dict:
    """The ``umigen`` attributes an export wrote into a DP3 zarr's root group (empty if none)."""
    try:
        attrs = zarr.open_group(str(path), mode="r").attrs.get("umigen", {})
    except (FileNotFoundError, ValueError, zarr.errors.BaseZarrError):
        return {}
    return dict(attrs) if isinstance(attrs, dict) else {}
