"""Datasets to and from other tools' formats: DP3 / DemoGen zarr (DESIGN.md §4.3; docs/datasets.md)
and LeRobot dataset v3 (docs/interop.md), either frame, with where the episodes came from."""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path

from schemas.episode import Episode
from schemas.errors import InputError
from storage import materialise, read_episodes
from storage.read import DatasetRef, open_frames

FORMATS = ("lerobot", "dp3-zarr")


def _format(format: str) -> str:
    if format not in FORMATS:
        raise InputError("<command line>", "--format", f"expected lerobot or dp3-zarr, got {format!r}")
    return format


def provenance(ref: str, episodes: Sequence[Episode]) -> dict:
    """The dataset version exported (its URI and version number) and the generated episodes' spec
    hashes."""
    parsed = DatasetRef.parse(ref)
    return {
        "source": parsed.uri,
        "source_version": open_frames(parsed).version,
        "source_ref": str(parsed),
        "spec_hashes": sorted({e.meta.spec_hash for e in episodes if e.meta.spec_hash}),
    }


def export_dataset(
    ref: str,
    out: Path,
    format: str,
    frame: str = "base",
    episode_ids: Sequence[str] | None = None,
    fps: int = 10,
) -> tuple[Path, int]:
    """Write the episodes of ``ref`` (all, or those named) to ``out`` as ``format``; returns the path
    and the count."""
    from umigen.io.dp3_zarr import write_dp3_zarr
    from umigen.io.lerobot import write_lerobot

    _format(format)
    try:
        episodes = read_episodes(ref, episode_ids)
    except KeyError as err:
        raise InputError(ref, "--episode", str(err.args[0]).rsplit(": ", 1)[-1]) from None
    if not episodes:
        raise InputError(ref, "<dataset>", "holds no episodes to export")
    made = provenance(ref, episodes)
    if format == "lerobot":
        return write_lerobot(out, episodes, frame, fps, made), len(episodes)
    metas = [json.loads(e.meta.model_dump_json()) for e in episodes]
    return write_dp3_zarr(out, episodes, frame, {**made, "episodes": metas}), len(episodes)


def export_dp3(ref: str, out: Path, episode_ids: Sequence[str] | None = None) -> tuple[Path, int]:
    """``export_dataset`` as a DP3 zarr in the base frame."""
    return export_dataset(ref, out, "dp3-zarr", "base", episode_ids)


def read_foreign(path: Path, format: str) -> list[Episode]:
    """Episodes of a LeRobot v3 dataset or a DP3 zarr; those this project exported get their ids and
    metadata back. A camera-frame DP3 zarr is refused: it has no camera poses to reach the base frame."""
    from schemas.episode import EpisodeMeta
    from umigen.io.dp3_zarr import read_dp3_zarr, umigen_attrs
    from umigen.io.lerobot import read_lerobot

    if not path.exists():
        raise InputError(path, "<file>", "not found")
    if _format(format) == "lerobot":
        return read_lerobot(path)
    attrs = umigen_attrs(path)
    if attrs.get("frame") == "cam":
        raise InputError(
            path,
            ".zattrs: umigen.frame",
            "camera-frame clouds without camera poses: export with --frame base",
        )
    episodes = read_dp3_zarr(path)
    metas = attrs.get("episodes") or []
    if len(metas) == len(episodes):
        for ep, meta in zip(episodes, metas, strict=True):
            ep.meta = EpisodeMeta.model_validate(meta)
    return episodes


def import_dataset(path: Path, format: str, out: str, tag: str | None = None):
    """Materialise the episodes of ``path`` into the dataset ``out`` as one tagged version."""
    episodes = read_foreign(path, format)
    return materialise(
        out,
        episodes,
        tag=tag,
        default_tag=f"import-{path.stem}",
        lineage={"flow": "import", "format": format, "source": str(path.resolve())},
    ), len(episodes)
