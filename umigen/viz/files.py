"""Point clouds for other tools: one frame as a PLY file, an episode as a rerun ``.rrd`` recording."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from schemas.errors import InputError
from umigen.viz.layers import FrameLayers, Timeline


def write_ply(path: Path, points: np.ndarray, colours: np.ndarray) -> Path:
    """Binary little-endian PLY of points (M, 3) float metres with colours (M, 3) uint8."""
    m = len(points)
    vertex = np.empty(
        m, dtype=[("x", "<f4"), ("y", "<f4"), ("z", "<f4"), ("red", "u1"), ("green", "u1"), ("blue", "u1")]
    )
    for i, axis in enumerate("xyz"):
        vertex[axis] = points[:, i]
    for i, channel in enumerate(("red", "green", "blue")):
        vertex[channel] = colours[:, i]
    header = (
        "ply\nformat binary_little_endian 1.0\n"
        f"element vertex {m}\n"
        "property float x\nproperty float y\nproperty float z\n"
        "property uchar red\nproperty uchar green\nproperty uchar blue\nend_header\n"
    )
    tmp = path.with_name(f".{path.name}.partial")
    try:
        with tmp.open("wb") as f:
            f.write(header.encode("ascii"))
            f.write(vertex.tobytes())
        tmp.replace(path)
    finally:
        tmp.unlink(missing_ok=True)
    return path


def write_rerun(path: Path, frames: list[FrameLayers], timeline: Timeline, fps: float, name: str) -> Path:
    """A rerun recording of an episode: per frame the coloured points, removed points, boxes, frustum
    and the gripper opening, on a ``frame`` timeline (``rerun-sdk``, the ``rerun`` extra)."""
    try:
        import rerun as rr
    except ImportError:
        raise InputError(path, "--rerun", "needs rerun-sdk (pip install 'umigen[rerun]')") from None
    rec = rr.RecordingStream(application_id="umigen", recording_id=name)
    for t, layers in enumerate(frames):
        rec.set_time("frame", sequence=t)
        rec.set_time("time", duration=t / fps)
        rec.log("points", rr.Points3D(layers.points, colors=layers.colours, radii=0.002))
        if len(layers.removed):
            rec.log("removed_by_vao", rr.Points3D(layers.removed, colors=[160, 160, 160], radii=0.0015))
        for k, box in enumerate(layers.boxes):
            rec.log(f"boxes/{k}", rr.LineStrips3D(list(box.edges()), colors=box.colour))
        if layers.frustum is not None:
            rec.log("camera", rr.LineStrips3D(list(layers.frustum), colors=[200, 0, 0]))
        if timeline.gripper is not None:
            rec.log("gripper", rr.Scalars(float(timeline.gripper[t])))
    tmp = path.with_name(f".{path.name}.partial")
    try:
        rec.save(str(tmp))
        rec.flush()
        rec.disconnect()
        tmp.replace(path)
    finally:
        tmp.unlink(missing_ok=True)
    return path
