"""librealsense recordings (ROS1 ``.bag``) to a session folder (DESIGN.md §4.1, §4.2).

The bag is played back with pyrealsense2, not real-time, **one sensor at a time**: each pass opens a
single sensor's stream, starts it with a callback and waits until playback stops at the end of the
file. Non-real-time playback blocks on a busy callback instead of dropping frames, so every recorded
frame arrives exactly once. Passes are per sensor because starting several sensors on one playback is
racy: reading begins when the *first* sensor starts, and frames of a sensor not yet started are
dropped (measured: a fixture's first four pose frames went missing that way). The pipeline API is not
used: it drops and duplicates frames while syncing.

What is written (``<out_dir>/``):

- ``session.json``: ``session_id`` (default: the bag's stem), ``created_at`` (the first depth frame's
  time when the stream's clock is the host's, else the bag's modification time), ``task``,
  ``intrinsics`` (the depth stream's, pixels) and ``depth_scale`` (the depth sensor's depth units,
  metres per unit); ``notes`` says where the data came from and which clock the timestamps use.
  librealsense stores these as float32; they are written as the shortest decimals that round back
  to the same float32 (e.g. ``0.00025``, not ``0.0002500000118743628``). A depth stream with lens
  distortion (non-zero coefficients) is refused: the manifest has no place for it.
- ``frames.csv`` + ``depth/000000.png`` …: one row and one uint16 PNG (raw z16 units) per depth frame,
  in recording order, numbered 0, 1, 2, ….
- ``color/000000.png`` …: only when the bag has a colour stream aligned to the depth stream (same size
  and intrinsics) and every depth frame has a colour frame within half a depth frame period (the
  nearest one is used). Otherwise no colour is written and ``notes`` says why; reprojecting an
  unaligned colour camera onto the depth image is not done here.
- ``poses.csv``: ``T_odom_tracker`` as ``timestamp_s,tx,ty,tz,qx,qy,qz,qw``.
- no ``gripper.csv``: a bag carries no gripper signal, so the caller adds one (same clock as below)
  before the session is complete.

Timestamps: ``timestamp_s`` is the librealsense frame timestamp (milliseconds) divided by 1000,
absolute, on the recording's own clock (``global_time``: host epoch seconds; ``hardware_clock``: the
device's clock with an arbitrary zero). All streams used must share one timestamp domain. Being
absolute, the timestamps need no shift to line up with a ``poses.csv`` or ``gripper.csv`` logged on
the same clock.

Poses: a tracking camera's pose frame gives the tracker body's pose in its start-of-session frame,
translation ``x, y, z`` (metres) and rotation quaternion ``x, y, z, w``, both in the tracker's own axis
convention (a T265's: x right, y up, z backward, *not* OpenCV). That is ``T_odom_tracker`` as given:
``odom`` is the tracker's world frame and ``tracker`` its body frame, each with the device's axes; no
axis change is applied here. ``T_tracker_cam`` (calibration) maps the OpenCV depth-camera frame into
that body frame and so absorbs the convention difference.

A bag without a pose stream takes its poses from ``poses_csv`` (or a ``poses.csv`` beside the bag),
whose timestamps must be on the bag's clock in seconds, as above. An explicit ``poses_csv`` is used
even when the bag has a pose stream (e.g. an offline-refined trajectory); ``notes`` records it.

Frame numbers of the depth, colour and pose streams are checked: a repeated or decreasing number is
an error, and so is a skipped one (a frame dropped while recording) unless ``allow_frame_gaps``, in
which case the gaps are listed in ``notes``.

The folder is written atomically: everything goes into a hidden sibling folder that is renamed to
``out_dir`` at the end, and removed on any failure (with any parent folders this call created), so
``out_dir`` never holds a partial session.
"""

from __future__ import annotations

import contextlib
import csv
import dataclasses
import os
import re
import shutil
import threading
import uuid
from collections.abc import Callable, Iterable, Iterator, Sequence
from concurrent.futures import Future, ThreadPoolExecutor
from datetime import UTC, datetime
from pathlib import Path

import numpy as np
import pyrealsense2 as rs
from PIL import Image
from pydantic import ValidationError

from schemas.errors import InputError
from schemas.session import SessionManifest
from umigen.io.csv_tables import POSE_COLUMNS, read_pose_csv
from umigen.io.realsense_streams import TO_RGB, Streams, aligned, f32, pinhole_intrinsics

STALL_TIMEOUT_S = 30.0  # playback that delivers no frame for this long is treated as a broken file
PNG_COMPRESS_LEVEL = 1  # ~5x faster than zlib's default (6) on depth images, ~6 % larger files
HOST_CLOCK_DOMAINS = ("global_time", "system_time")  # timestamps in milliseconds since the Unix epoch
MAX_LISTED_GAPS = 5


def bag_to_session(
    bag_path: Path | str,
    out_dir: Path | str,
    *,
    session_id: str | None = None,
    task: str = "unknown",
    poses_csv: Path | str | None = None,
    allow_frame_gaps: bool = False,
) -> Path:
    """Convert a librealsense recording into a session folder at ``out_dir`` and return its path.

    Args:
        bag_path: the recording (ROS1 ``.bag``; any file librealsense can play back).
        out_dir: the session folder to create; it must not exist or be empty.
        session_id: the manifest's id; default: the bag's file stem, with characters outside
            ``[A-Za-z0-9._-]`` replaced by ``_``.
        task: the manifest's task name.
        poses_csv: ``timestamp_s,tx,ty,tz,qx,qy,qz,qw`` poses (``T_odom_tracker``) on the bag's clock in
            seconds; required when the bag has no pose stream and no ``poses.csv`` lies beside it.
        allow_frame_gaps: accept skipped frame numbers (listing them in ``notes``) instead of raising.

    Raises:
        InputError: naming the bag (or the poses file / out_dir) and the field at fault.
    """
    bag = Path(bag_path)
    out = Path(out_dir)
    if not bag.is_file():
        raise InputError(bag, "<file>", "missing")
    if out.exists() and (not out.is_dir() or any(out.iterdir())):
        raise InputError(out, "<folder>", "already exists and is not empty")
    with _Playback.open(bag) as playback:
        streams = _find_streams(bag, playback.device)
        poses_file = _poses_source(bag, streams.pose, poses_csv)
        manifest = _manifest(bag, streams, session_id, task)
        created = next((p for p in reversed(out.parents) if not p.exists()), None)  # top-most missing
        out.parent.mkdir(parents=True, exist_ok=True)
        staging = out.parent / f".{out.name}.partial-{uuid.uuid4().hex[:8]}"
        staging.mkdir()
        try:
            written = _write_session(bag, staging, playback, streams, poses_file, allow_frame_gaps)
            update: dict[str, object] = {"notes": "; ".join(written.notes)}
            if written.domain in HOST_CLOCK_DOMAINS:
                update["created_at"] = datetime.fromtimestamp(written.first_depth_s, UTC)
            manifest = manifest.model_copy(update=update)
            (staging / "session.json").write_text(
                manifest.model_dump_json(indent=2, exclude_none=True) + "\n"
            )
            os.rename(staging, out)
        except BaseException:
            shutil.rmtree(created or staging, ignore_errors=True)
            raise
    return out


@dataclasses.dataclass
class _StreamLog:
    """What one pass saw of one stream, in arrival order: frame numbers, timestamps (ms), clock."""

    name: str
    frame_numbers: list[int] = dataclasses.field(default_factory=list)
    timestamps_ms: list[float] = dataclasses.field(default_factory=list)
    domains: set[str] = dataclasses.field(default_factory=set)

    def add(self, frame: rs.frame) -> int:
        """Log ``frame``; returns its index in the stream."""
        self.frame_numbers.append(int(frame.get_frame_number()))
        self.timestamps_ms.append(float(frame.get_timestamp()))
        self.domains.add(frame.get_frame_timestamp_domain().name)
        return len(self.frame_numbers) - 1

    def seconds(self) -> np.ndarray:
        """(N,) float64 timestamps in seconds on the recording's clock."""
        return np.asarray(self.timestamps_ms, dtype=np.float64) / 1000.0

    def domain(self, bag: Path) -> str:
        """The stream's timestamp domain (e.g. ``global_time``); mixed domains are an error."""
        if len(self.domains) != 1:
            raise InputError(
                bag, f"{self.name} timestamp domain", f"expected one, got {sorted(self.domains)}"
            )
        return next(iter(self.domains))

    def check(self, bag: Path, allow_gaps: bool) -> list[str]:
        """Raise on a non-increasing timestamp or frame number; on skipped numbers too unless
        ``allow_gaps``, else return notes listing them."""
        if not self.frame_numbers:
            raise InputError(bag, f"{self.name} stream", "has no frames")
        t = np.diff(self.timestamps_ms)
        if np.any(t <= 0):
            i = int(np.flatnonzero(t <= 0)[0]) + 1
            raise InputError(bag, f"{self.name} timestamps", f"not strictly increasing at frame index {i}")
        numbers = np.asarray(self.frame_numbers)
        step = np.diff(numbers)
        if np.any(step <= 0):
            i = int(np.flatnonzero(step <= 0)[0]) + 1
            raise InputError(
                bag, f"{self.name} frame numbers", f"repeated or decreasing at frame index {i}: {numbers[i]}"
            )
        gaps = np.flatnonzero(step > 1)
        if gaps.size == 0:
            return []
        listed = ", ".join(f"{step[g] - 1} after {numbers[g]}" for g in gaps[:MAX_LISTED_GAPS])
        more = f" and {gaps.size - MAX_LISTED_GAPS} more gaps" if gaps.size > MAX_LISTED_GAPS else ""
        message = f"{int(np.sum(step[gaps] - 1))} frames missing ({listed}{more})"
        if not allow_gaps:
            raise InputError(bag, f"{self.name} frame numbers", message)
        return [f"{self.name} stream: {message}"]


class _Playback:
    """A bag loaded for non-real-time playback, played through one sensor at a time."""

    def __init__(self, bag: Path, device: rs.playback) -> None:
        self.bag = bag
        self.device = device
        self._stopped = threading.Event()
        # One subscription for the device's life: each call adds a listener, none is removed.
        device.set_status_changed_callback(self._on_status)

    @classmethod
    @contextlib.contextmanager
    def open(cls, bag: Path) -> Iterator[_Playback]:
        context = rs.context()
        try:
            device = context.load_device(str(bag)).as_playback()
        except RuntimeError as err:
            raise InputError(bag, "<file>", f"not a readable RealSense recording ({err})") from None
        device.set_real_time(False)
        try:
            yield cls(bag, device)
        finally:
            context.unload_device(str(bag))

    def _on_status(self, status: rs.playback_status) -> None:
        if status == rs.playback_status.stopped:
            self._stopped.set()

    def play(
        self, sensor: rs.sensor, profile: rs.stream_profile, on_frame: Callable[[rs.frame], None]
    ) -> None:
        """Play the whole file through ``profile``'s stream, calling ``on_frame`` on the playback thread
        for each of its frames in recording order; returns when the end of the file is reached.

        ``on_frame`` must copy what it keeps: the frame's buffer is reused once it returns.
        """
        errors: list[BaseException] = []
        delivered = [0]

        def callback(frame: rs.frame) -> None:
            delivered[0] += 1
            if errors:
                return
            try:
                on_frame(frame)
            except BaseException as err:  # raised on the caller's thread below
                errors.append(err)

        self._stopped.clear()
        sensor.open(profile)
        try:
            sensor.start(callback)
            seen = -1
            while not self._stopped.wait(STALL_TIMEOUT_S):
                if delivered[0] == seen:
                    raise InputError(
                        self.bag, f"{profile.stream_name()} playback", f"stalled for {STALL_TIMEOUT_S:g} s"
                    )
                seen = delivered[0]
        finally:
            sensor.stop()
            sensor.close()
        if errors:
            raise errors[0]


class _PngWriter:
    """Encodes images to PNG on worker threads; ``submit`` blocks while too many are pending, which
    holds back non-real-time playback instead of piling frames up in memory."""

    def __init__(self, workers: int = min(4, os.cpu_count() or 1)) -> None:
        self._pool = ThreadPoolExecutor(max_workers=workers, thread_name_prefix="png")
        self._slots = threading.BoundedSemaphore(2 * workers)
        self._futures: list[Future[None]] = []

    def submit(self, path: Path, image: np.ndarray) -> None:
        self._slots.acquire()
        future = self._pool.submit(self._write, path, image)
        future.add_done_callback(lambda _: self._slots.release())
        self._futures.append(future)

    @staticmethod
    def _write(path: Path, image: np.ndarray) -> None:
        Image.fromarray(image).save(path, format="PNG", compress_level=PNG_COMPRESS_LEVEL)

    def close(self) -> None:
        """Wait for every image; raise the first failure."""
        self._pool.shutdown(wait=True)
        for future in self._futures:
            future.result()


def _find_streams(bag: Path, device: rs.playback) -> Streams:
    found: dict[str, list[tuple[rs.sensor, rs.stream_profile]]] = {"depth": [], "color": [], "pose": []}
    for sensor in device.query_sensors():
        for profile in sensor.get_stream_profiles():
            kind = profile.stream_type().name
            if kind in found:
                found[kind].append((sensor, profile))
    for kind, entries in found.items():
        if len(entries) > 1:
            raise InputError(bag, f"{kind} stream", f"expected at most one, found {len(entries)}")
    if not found["depth"]:
        raise InputError(bag, "depth stream", "the recording has none")
    depth_sensor, depth_profile = found["depth"][0]
    if depth_profile.format() != rs.format.z16:
        raise InputError(bag, "depth stream", f"format {depth_profile.format().name}, expected z16")
    color = found["color"][0] if found["color"] else None
    pose = found["pose"][0] if found["pose"] else None
    if pose is not None and pose[1].format() != rs.format.six_dof:
        raise InputError(bag, "pose stream", f"format {pose[1].format().name}, expected six_dof")
    return Streams(
        depth=(depth_sensor, depth_profile.as_video_stream_profile()),
        color=(color[0], color[1].as_video_stream_profile()) if color else None,
        pose=pose,
    )


def _manifest(bag: Path, streams: Streams, session_id: str | None, task: str) -> SessionManifest:
    """The manifest, less ``created_at`` (set once the first depth frame is known) and ``notes``."""
    sensor = streams.depth[0]
    if not sensor.is_depth_sensor():
        raise InputError(bag, "depth units", "the depth sensor recorded no depth units option")
    try:
        return SessionManifest(
            session_id=session_id if session_id is not None else re.sub(r"[^A-Za-z0-9._-]", "_", bag.stem),
            created_at=datetime.fromtimestamp(bag.stat().st_mtime, UTC),
            task=task,
            intrinsics=pinhole_intrinsics(bag, streams.depth[1]),
            depth_scale=f32(sensor.as_depth_sensor().get_depth_scale()),
        )
    except ValidationError as err:
        raise InputError.from_validation(bag, err) from None


def _poses_source(
    bag: Path, pose_stream: tuple[rs.sensor, rs.stream_profile] | None, poses_csv: Path | str | None
) -> Path | None:
    """The poses file to use instead of the bag's pose stream, or None to use the stream."""
    if poses_csv is not None:
        if not Path(poses_csv).is_file():
            raise InputError(poses_csv, "<file>", "missing")
        return Path(poses_csv)
    if pose_stream is not None:
        return None
    beside = bag.with_name("poses.csv")
    if beside.is_file():
        return beside
    raise InputError(
        bag, "pose stream", "the recording has none, and no poses.csv was given or lies beside it"
    )


@dataclasses.dataclass(frozen=True)
class _Written:
    """What ``_write_session`` learnt: notes for session.json, the depth clock and its first time (s)."""

    notes: list[str]
    domain: str
    first_depth_s: float


def _write_session(
    bag: Path,
    root: Path,
    playback: _Playback,
    streams: Streams,
    poses_file: Path | None,
    allow_gaps: bool,
) -> _Written:
    """Write frames.csv, depth/, poses.csv and (when aligned) color/ into ``root``."""
    depth_log = _read_depth(playback, streams.depth, root / "depth")
    notes = depth_log.check(bag, allow_gaps)
    domain = depth_log.domain(bag)
    depth_s = depth_log.seconds()
    _write_csv(root / "frames.csv", ("frame", "timestamp_s"), ([i, repr(t)] for i, t in enumerate(depth_s)))

    if poses_file is None:
        assert streams.pose is not None, "_poses_source gives no poses file only for a bag with a pose stream"
        pose_log, rows = _read_poses(playback, streams.pose)
        notes += pose_log.check(bag, allow_gaps)
        if pose_log.domain(bag) != domain:
            raise InputError(bag, "pose timestamp domain", f"{pose_log.domain(bag)}, but depth uses {domain}")
        source = f"poses from the bag's pose stream ({len(rows)} frames)"
    else:
        rows = _read_poses_csv(poses_file, depth_s)
        unused = ", the bag's pose stream not used" if streams.pose is not None else ""
        source = f"poses from {poses_file.name}{unused}"
    _write_csv(root / "poses.csv", POSE_COLUMNS, rows)

    if streams.color is None:
        color_notes = ["no colour stream"]
    else:
        color = streams.color
        color_notes = _write_color(bag, root, playback, color, streams.depth, depth_s, domain, allow_gaps)
    summary = [
        f"from RealSense recording {bag.name}",
        f"timestamps: librealsense {domain} clock, seconds",
        f"{len(depth_s)} depth frames",
        source,
        *color_notes,
        "gripper.csv not written (no gripper signal in the recording)",
    ]
    return _Written(notes=summary + notes, domain=domain, first_depth_s=float(depth_s[0]))


def _read_depth(
    playback: _Playback, depth: tuple[rs.sensor, rs.video_stream_profile], out: Path
) -> _StreamLog:
    """Play the depth stream, writing each frame's raw z16 image as ``out/<index>.png``."""
    out.mkdir()
    log = _StreamLog("depth")
    writer = _PngWriter()

    def on_frame(frame: rs.frame) -> None:
        image = np.array(frame.as_depth_frame().get_data(), dtype=np.uint16, copy=True)
        writer.submit(out / f"{log.add(frame):06d}.png", image)

    try:
        playback.play(*depth, on_frame)
    finally:
        writer.close()
    return log


def _read_poses(
    playback: _Playback, pose: tuple[rs.sensor, rs.stream_profile]
) -> tuple[_StreamLog, list[list[str]]]:
    """Play the pose stream; returns its log and poses.csv rows (seconds; metres; xyzw)."""
    log = _StreamLog("pose")
    rows: list[list[str]] = []

    def on_frame(frame: rs.frame) -> None:
        p = frame.as_pose_frame().get_pose_data()
        t, q = p.translation, p.rotation
        log.add(frame)
        values = (t.x, t.y, t.z, q.x, q.y, q.z, q.w)
        rows.append([repr(float(frame.get_timestamp()) / 1000.0), *(str(np.float32(v)) for v in values)])

    playback.play(*pose, on_frame)
    return log, rows


def _read_poses_csv(path: Path, depth_s: np.ndarray) -> list[list[str]]:
    """Validate a poses.csv given with the bag; its time span must overlap the depth frames'."""
    table = read_pose_csv(path)
    t = table[:, 0]
    if t[-1] < depth_s[0] or t[0] > depth_s[-1]:
        raise InputError(
            path,
            "timestamp_s",
            f"poses span [{t[0]!r}, {t[-1]!r}] s but the bag's depth frames [{depth_s[0]!r}, "
            f"{depth_s[-1]!r}] s: no overlap (poses must use the bag clock: librealsense ms / 1000)",
        )
    return [[repr(float(v)) for v in row] for row in table]


def _write_color(
    bag: Path,
    root: Path,
    playback: _Playback,
    color: tuple[rs.sensor, rs.video_stream_profile],
    depth: tuple[rs.sensor, rs.video_stream_profile],
    depth_s: np.ndarray,
    domain: str,
    allow_gaps: bool,
) -> list[str]:
    """Write ``color/<depth index>.png`` for every depth frame when the colour stream is aligned to the
    depth stream; returns notes saying what was done (and listing allowed frame gaps)."""
    sensor, profile = color
    fmt = profile.format().name
    if fmt not in TO_RGB:
        return [f"colour not written: format {fmt} not supported"]
    if not aligned(depth[1], profile):
        k_color, k_depth = profile.get_intrinsics(), depth[1].get_intrinsics()
        return [
            f"colour not written: its {k_color.width}x{k_color.height} stream is not aligned to the "
            f"{k_depth.width}x{k_depth.height} depth stream"
        ]
    raw = root / "color-raw"
    raw.mkdir()
    log = _StreamLog("colour")
    writer = _PngWriter()
    to_rgb = TO_RGB[fmt]

    def on_frame(frame: rs.frame) -> None:
        image = np.ascontiguousarray(to_rgb(np.asanyarray(frame.as_video_frame().get_data())), dtype=np.uint8)
        writer.submit(raw / f"{log.add(frame):06d}.png", image)

    try:
        playback.play(sensor, profile, on_frame)
    finally:
        writer.close()
    gap_notes = log.check(bag, allow_gaps)
    if log.domain(bag) != domain:
        raise InputError(bag, "colour timestamp domain", f"{log.domain(bag)}, but depth uses {domain}")

    color_s = log.seconds()
    nearest = _nearest(color_s, depth_s)
    worst = float(np.max(np.abs(color_s[nearest] - depth_s)))
    depth_fps = depth[1].fps()
    tolerance = 0.5 / depth_fps if depth_fps > 0 else 0.0
    if worst > tolerance:
        shutil.rmtree(raw)
        return [f"colour not written: a depth frame is {worst * 1000:.1f} ms from the nearest colour frame"]
    out = root / "color"
    out.mkdir()
    for i, j in enumerate(nearest):
        os.link(raw / f"{j:06d}.png", out / f"{i:06d}.png")
    shutil.rmtree(raw)
    return [
        f"colour from the bag's colour stream ({len(color_s)} frames, nearest within {worst * 1000:.2f} ms)",
        *gap_notes,
    ]


def _nearest(t: np.ndarray, query: np.ndarray) -> np.ndarray:
    """(Q,) index into the sorted, non-empty ``t`` (N,) of the element nearest to each ``query`` (Q,)."""
    right = np.clip(np.searchsorted(t, query), 0, len(t) - 1)
    left = np.clip(right - 1, 0, len(t) - 1)
    return np.where(np.abs(query - t[left]) <= np.abs(t[right] - query), left, right)


def _write_csv(path: Path, header: tuple[str, ...], rows: Iterable[Sequence[object]]) -> None:
    with path.open("w", newline="") as fh:
        writer = csv.writer(fh)
        writer.writerow(header)
        writer.writerows(rows)
