"""Record one example session: sample the device's streams, ray-cast every depth frame, write the folder.

A session folder (DESIGN.md §4.1) plus its ground truth::

    <session>/
      session.json        session_id, created_at, task, intrinsics, depth_scale (0.00025), notes
      calibration.yaml    T_tracker_cam, T_base_odom, T_tracker_ee (4×4 lists), depth_range_m
      frames.csv          frame,timestamp_s             one row per depth image (fps, default 30 Hz)
      depth/000000.png    uint16 L515 units (× depth_scale = metres; 0 = no return)
      color/000000.png    uint8 RGB, aligned to depth
      poses.csv           timestamp_s,tx,ty,tz,qx,qy,qz,qw   T_odom_tracker (default 200 Hz)
      gripper.csv         timestamp_s,width_m          (default 50 Hz)
      ground_truth.npz    see ``umigen.example.ground_truth``

The tracker and gripper streams cover ``[0, duration]``; depth frames start ``FRAME_MARGIN_S`` after the
first pose and end at least that long before the last, so every depth frame is interpolated, never
extrapolated. Timestamps are rounded to microseconds before anything is rendered, so the files and the
ground truth agree exactly. The folder is written under a temporary name beside ``dest`` and renamed
into place only when complete.
"""

from __future__ import annotations

import json
import shutil
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from datetime import datetime
from pathlib import Path

import numpy as np
from PIL import Image

from schemas.calibration import Calibration
from schemas.camera import Intrinsics
from schemas.session import SessionManifest
from schemas.transform import Transform
from umigen.example import rig, sensor
from umigen.example.ground_truth import GROUND_TRUTH_FILE, GroundTruth
from umigen.example.scene import (
    Layout,
    Mesh,
    T_base_table,
    kiwi_mesh,
    plate_mesh,
    raycasting_scene,
    table_mesh,
)
from umigen.example.trajectory import Demonstration, T_base_odom
from umigen.geometry import apply, compose, invert, matrix_to_pose7
from umigen.io.session_folder import write_calibration

FRAME_MARGIN_S = 0.1
TASK = "pick up the kiwi and place it on the plate"
OBJECT, TARGET = "kiwi", "plate"
NOTES = (
    "Synthetic Cloud-UMI recording made by umigen.example: L515 depth ray-cast from the true camera poses "
    "(range noise 0.5 mm + 0.1 % of range, dropouts at edges, grazing angles and under 0.25 m), T265 "
    "poses without drift, gripper width exact. ground_truth.npz holds the truth."
)
_EVENTS = (
    "leave_dock",
    "pregrasp",
    "close_start",
    "close_end",
    "lift_start",
    "lift_end",
    "preplace",
    "open_start",
    "open_end",
    "retreat_start",
    "retreat_end",
)


@dataclass(frozen=True)
class Rates:
    """Stream rates in Hz: depth (and colour) frames, tracker poses, gripper width."""

    fps: float = 30.0
    pose_hz: float = 200.0
    gripper_hz: float = 50.0


def stream_times(start_s: float, end_s: float, rate_hz: float) -> np.ndarray:
    """Sample times (N,) from ``start_s`` every ``1 / rate_hz`` up to ``end_s``, rounded to microseconds."""
    n = int(np.floor((end_s - start_s) * rate_hz + 1e-9)) + 1
    return np.round(start_s + np.arange(n) / rate_hz, 6)


@contextmanager
def atomic_dir(dest: Path) -> Iterator[Path]:
    """Yield a fresh temporary folder beside ``dest``; on success it replaces ``dest``, on error it goes."""
    dest.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{dest.name}.", suffix=".tmp", dir=dest.parent))
    tmp.chmod(0o755)
    try:
        yield tmp
        old = None
        if dest.exists():
            old = Path(tempfile.mkdtemp(prefix=f".{dest.name}.", suffix=".old", dir=dest.parent))
            dest.rename(old / dest.name)
        tmp.rename(dest)
        if old is not None:
            shutil.rmtree(old)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise


def _write_csv(path: Path, header: str, columns: list[np.ndarray], fmt: list[str]) -> None:
    np.savetxt(path, np.column_stack(columns), fmt=fmt, delimiter=",", header=header, comments="")


def _mesh_poses(demo: Demonstration, t: np.ndarray, layout: Layout) -> np.ndarray:
    """``T_base_mesh`` (F, 5, 4, 4) of table, plate, kiwi, left and right finger at times ``t`` (F,)."""
    T_base_ee = demo.T_base_ee(t)
    fingers = compose(T_base_ee[:, None], np.stack([rig.T_ee_fingers(w) for w in demo.gripper_width(t)]))
    static = np.broadcast_to(np.stack([T_base_table(), layout.T_base_plate]), (len(t), 2, 4, 4))
    return np.concatenate([static, demo.T_base_kiwi(t)[:, None], fingers], axis=1)


def _T_odom_tracker(demo: Demonstration, t: np.ndarray, calib: dict[str, np.ndarray]) -> np.ndarray:
    """True ``T_odom_tracker`` (N, 4, 4) at times ``t`` (N,): ``T_base_odom^-1 T_base_ee T_tracker_ee^-1``."""
    T_base_tracker = compose(demo.T_base_ee(t), invert(calib["T_tracker_ee"]))
    return compose(invert(calib["T_base_odom"]), T_base_tracker)


def _aabb(mesh: Mesh, T_base_mesh: np.ndarray) -> np.ndarray:
    pts = apply(T_base_mesh, mesh.vertices)
    return np.stack([pts.min(axis=0), pts.max(axis=0)])


def _ground_truth(
    demo: Demonstration,
    layout: Layout,
    meshes: list[Mesh],
    t_frames: np.ndarray,
    calib: dict[str, np.ndarray],
    intrinsics: Intrinsics,
) -> GroundTruth:
    F = len(t_frames)
    poses = _mesh_poses(demo, t_frames, layout)
    T_odom_tracker = _T_odom_tracker(demo, t_frames, calib)
    T_base_cam = compose(calib["T_base_odom"], compose(T_odom_tracker, calib["T_tracker_cam"]))
    event_times = np.array([demo.time_of(e) for e in _EVENTS])
    frame_of = dict(zip(_EVENTS, np.searchsorted(t_frames, event_times - 1e-9), strict=True))
    names = [m.name for m in meshes]
    return GroundTruth(
        frame_timestamps_s=t_frames,
        T_odom_tracker=T_odom_tracker,
        T_base_ee=compose(calib["T_base_odom"], compose(T_odom_tracker, calib["T_tracker_ee"])),
        T_base_cam=T_base_cam,
        gripper_width_m=demo.gripper_width(t_frames),
        T_tracker_cam=calib["T_tracker_cam"],
        T_base_odom=calib["T_base_odom"],
        T_tracker_ee=calib["T_tracker_ee"],
        T_ee_cam=rig.T_ee_cam(),
        depth_range_m=np.asarray(rig.DEPTH_RANGE_M),
        K=intrinsics.K(),
        image_size=np.array([intrinsics.width, intrinsics.height]),
        depth_scale=np.asarray(rig.DEPTH_SCALE_M),
        mesh_names=np.array(names),
        mesh_colors=np.array([m.color for m in meshes]),
        mesh_vertices=np.concatenate([m.vertices for m in meshes]),
        mesh_vertex_offsets=np.cumsum([0] + [len(m.vertices) for m in meshes]),
        mesh_triangles=np.concatenate([m.triangles for m in meshes]).astype(np.int32),
        mesh_triangle_offsets=np.cumsum([0] + [len(m.triangles) for m in meshes]),
        mesh_poses=poses,
        object_name=np.asarray(OBJECT),
        target_name=np.asarray(TARGET),
        T_base_object=poses[:, names.index(OBJECT)],
        T_base_target=layout.T_base_plate,
        object_aabb=_aabb(meshes[names.index(OBJECT)], poses[0, names.index(OBJECT)]),
        target_aabb=_aabb(meshes[names.index(TARGET)], poses[0, names.index(TARGET)]),
        event_names=np.array(_EVENTS),
        event_times_s=event_times,
        event_frames=np.array([frame_of[e] for e in _EVENTS]),
        stage_kinds=np.array(["motion", "skill", "motion", "skill"]),
        stage_objects=np.array(["", OBJECT, "", TARGET]),
        stage_until=np.array([frame_of["pregrasp"], frame_of["lift_end"], frame_of["preplace"], F]),
    )


def record_session(
    dest: Path,
    *,
    session_id: str,
    created_at: datetime,
    layout: Layout,
    demo: Demonstration,
    intrinsics: Intrinsics,
    rates: Rates,
    rng: np.random.Generator,
) -> Path:
    """Render and write the session of ``demo`` in ``layout`` to ``dest`` (replaced atomically).

    ``rng`` draws the depth noise and dropouts. Returns ``dest``.
    """
    calib = {
        "T_tracker_cam": rig.T_tracker_cam(),
        "T_base_odom": T_base_odom(),
        "T_tracker_ee": rig.T_tracker_ee(),
    }
    calibration = Calibration(
        T_tracker_cam=Transform.from_array(calib["T_tracker_cam"]),
        T_base_odom=Transform.from_array(calib["T_base_odom"]),
        T_tracker_ee=Transform.from_array(calib["T_tracker_ee"]),
        depth_range_m=rig.DEPTH_RANGE_M,
    )
    manifest = SessionManifest(
        session_id=session_id,
        created_at=created_at,
        task=TASK,
        intrinsics=intrinsics,
        depth_scale=rig.DEPTH_SCALE_M,
        notes=NOTES,
    )
    t_pose = stream_times(0.0, demo.duration_s, rates.pose_hz)
    t_grip = stream_times(0.0, demo.duration_s, rates.gripper_hz)
    t_frames = stream_times(FRAME_MARGIN_S, demo.duration_s - FRAME_MARGIN_S, rates.fps)
    meshes = [table_mesh(), plate_mesh(), kiwi_mesh(), *rig.finger_meshes()]
    gt = _ground_truth(demo, layout, meshes, t_frames, calib, intrinsics)
    colors = np.array([m.color for m in meshes])

    with atomic_dir(dest) as out:
        (out / "session.json").write_text(
            json.dumps(manifest.model_dump(mode="json", exclude_none=True), indent=2) + "\n"
        )
        write_calibration(out / "calibration.yaml", calibration)
        _write_csv(
            out / "frames.csv", "frame,timestamp_s", [np.arange(len(t_frames)), t_frames], ["%d", "%.6f"]
        )
        _write_csv(
            out / "poses.csv",
            "timestamp_s,tx,ty,tz,qx,qy,qz,qw",
            [t_pose, matrix_to_pose7(_T_odom_tracker(demo, t_pose, calib))],
            ["%.6f"] + ["%.9f"] * 7,
        )
        _write_csv(
            out / "gripper.csv", "timestamp_s,width_m", [t_grip, demo.gripper_width(t_grip)], ["%.6f", "%.6f"]
        )
        (out / "depth").mkdir()
        (out / "color").mkdir()
        for i in range(len(t_frames)):
            scene = raycasting_scene(meshes, gt.mesh_poses[i])
            frame = sensor.render(scene, colors, gt.T_base_cam[i], intrinsics, rng)
            Image.fromarray(frame.depth_units).save(out / "depth" / f"{i:06d}.png", compress_level=1)
            Image.fromarray(frame.color).save(out / "color" / f"{i:06d}.png", compress_level=1)
        gt.save(out / GROUND_TRUTH_FILE)
    return dest
