"""Record a session folder from RealSense devices through pyrealsense2 (``umigen record``).

Any librealsense device works the same way: connected cameras, a recording played back
(``rs.playback``, not real-time, paused until every sensor has started so that no frame is lost) or a
``software_device`` fed by a program. Every sensor is started with its own callback (the pipeline API
drops and duplicates frames while syncing), which copies the frame into a queue; one writer thread
turns the queue into the session folder (``umigen.io.session_writer``), as it goes.

Streams: depth (z16) is required; colour is recorded when aligned to depth (same size and intrinsics:
each depth frame takes the nearest colour frame) or, when librealsense knows the extrinsics between the
two, reprojected onto the depth image (``reproject_color``); a 6-DoF pose stream (a T265) gives
``T_odom_tracker`` and the tracker's confidence. Without a pose stream, poses come from a file on the
recording's clock (e.g. another tracker's log). The gripper signal comes from a ``GripperSource``.

Counters (``RecorderStats``): frames and rate per stream, frames dropped (skipped frame numbers, and
frames the writer could not keep up with on a live device), the tracker's last and lowest confidence.
"""

from __future__ import annotations

import collections
import contextlib
import dataclasses
import queue
import threading
import time
from collections.abc import Callable, Iterable, Iterator
from datetime import UTC, datetime
from pathlib import Path

import numpy as np
import pyrealsense2 as rs

from schemas.errors import InputError
from schemas.session import RecordingStatus, SessionManifest
from umigen.io.csv_tables import read_pose_csv
from umigen.io.realsense_devices import sdk_version
from umigen.io.realsense_streams import TO_RGB, Streams, aligned, f32, pinhole_intrinsics
from umigen.io.session_writer import SessionWriter, recording_status

DEVICES = "<devices>"  # what errors about connected devices name
LIVE_QUEUE_FRAMES = 256  # a live recording drops (and counts) frames beyond this backlog
RATE_WINDOW_S = 1.0


@dataclasses.dataclass
class StreamStats:
    """What one stream delivered so far."""

    name: str
    frames: int = 0
    dropped: int = 0
    last_number: int | None = None
    recent: collections.deque = dataclasses.field(default_factory=lambda: collections.deque(maxlen=512))
    confidence: int | None = None
    lowest_confidence: int | None = None

    def add(self, number: int, confidence: int | None = None) -> None:
        if self.last_number is not None and number > self.last_number + 1:
            self.dropped += number - self.last_number - 1
        self.last_number = number
        self.frames += 1
        self.recent.append(time.monotonic())
        if confidence is not None:
            self.confidence = confidence
            self.lowest_confidence = (
                confidence if self.lowest_confidence is None else min(self.lowest_confidence, confidence)
            )

    def rate_hz(self) -> float:
        now = time.monotonic()
        return float(sum(1 for t in self.recent if now - t <= RATE_WINDOW_S) / RATE_WINDOW_S)


@dataclasses.dataclass
class RecorderStats:
    """Counters of a recording, by stream; ``backlog_dropped``: frames the writer could not keep up with."""

    streams: dict[str, StreamStats] = dataclasses.field(default_factory=dict)
    backlog_dropped: int = 0
    written: int = 0

    def lines(self) -> list[str]:
        """One line per stream, for the live display."""
        out = []
        for s in self.streams.values():
            line = f"{s.name:>6}: {s.frames:6d} frames  {s.rate_hz():5.1f} fps  {s.dropped} dropped"
            if s.confidence is not None:
                line += f"  confidence {s.confidence} (lowest {s.lowest_confidence})"
            out.append(line)
        out.append(f"written: {self.written} frames; writer backlog dropped {self.backlog_dropped}")
        return out


def _pick(profiles: list[tuple[rs.sensor, rs.stream_profile]], size: tuple[int, int] | None, fps: int | None):
    def fits(profile: rs.stream_profile) -> bool:
        video = profile.as_video_stream_profile() if profile.is_video_stream_profile() else None
        same_size = size is None or (video is not None and (video.width(), video.height()) == size)
        return same_size and (fps is None or profile.fps() == fps)

    matching = [p for p in profiles if fits(p[1])]
    defaults = [p for p in matching if p[1].is_default()]
    return (defaults or matching or [None])[0]


def find_streams(
    sensors: Iterable[rs.sensor], size: tuple[int, int] | None = None, fps: int | None = None
) -> Streams:
    """Depth (z16), colour (an RGB-convertible format, preferably depth's size) and pose (six_dof)
    profiles among ``sensors``' streams; ``size`` (width, height) and ``fps`` pick among a live
    camera's modes (default: the camera's default mode)."""
    by_kind: dict[str, list] = {"depth": [], "color": [], "pose": []}
    for sensor in sensors:
        for profile in sensor.get_stream_profiles():
            kind, fmt = profile.stream_type().name, profile.format().name
            if (
                (kind, fmt) == ("depth", "z16")
                or (kind == "color" and fmt in TO_RGB)
                or (kind, fmt) == ("pose", "six_dof")
            ):
                by_kind[kind].append((sensor, profile))
    depth = _pick(by_kind["depth"], size, fps)
    if depth is None:
        raise InputError(
            "<devices>",
            "depth stream",
            "no z16 depth stream" + (f" at {size} {fps} fps" if size or fps else ""),
        )
    depth_video = depth[1].as_video_stream_profile()
    color = _pick(by_kind["color"], (depth_video.width(), depth_video.height()), depth[1].fps()) or _pick(
        by_kind["color"], None, None
    )
    pose = _pick(by_kind["pose"], None, None)
    return Streams(
        depth=(depth[0], depth_video),
        color=(color[0], color[1].as_video_stream_profile()) if color else None,
        pose=pose,
    )


def reproject_color(
    depth_m: np.ndarray,
    K_depth: np.ndarray,
    color: np.ndarray,
    K_color: np.ndarray,
    T_color_depth: np.ndarray,
) -> np.ndarray:
    """Colour (H, W, 3) uint8 seen at each depth pixel: its point, moved into the colour camera by
    ``T_color_depth`` (4, 4), projected with ``K_color`` (nearest pixel, no lens distortion); black
    where there is no depth or the point falls outside the colour image."""
    H, W = depth_m.shape
    v, u = np.mgrid[0:H, 0:W]
    z = depth_m.reshape(-1)
    rays = np.linalg.solve(K_depth, np.stack([u.reshape(-1), v.reshape(-1), np.ones(H * W)]))
    p = (T_color_depth[:3, :3] @ (rays * z) + T_color_depth[:3, 3:4]).T
    out = np.zeros((H * W, 3), dtype=np.uint8)
    with np.errstate(divide="ignore", invalid="ignore"):
        uv = (p @ K_color.T)[:, :2] / p[:, 2:3]
    cu, cv = np.rint(uv[:, 0]), np.rint(uv[:, 1])
    h, w = color.shape[:2]
    ok = (z > 0) & (p[:, 2] > 0) & (cu >= 0) & (cu < w) & (cv >= 0) & (cv < h)
    out[ok] = color[cv[ok].astype(int), cu[ok].astype(int)]
    return out.reshape(H, W, 3)


@dataclasses.dataclass(frozen=True)
class _Image:
    kind: str  # "depth" or "color"
    t_s: float
    image: np.ndarray


@dataclasses.dataclass(frozen=True)
class _Pose:
    t_s: float
    pose: tuple[float, ...]  # (tx, ty, tz, qx, qy, qz, qw)
    confidence: int


class _ColorMatcher:
    """Pairs each depth frame with its colour: the nearest colour frame once a later one has arrived."""

    def __init__(self, to_depth: Callable[[np.ndarray, np.ndarray], np.ndarray]) -> None:
        self.colors: collections.deque[tuple[float, np.ndarray]] = collections.deque(maxlen=64)
        self.to_depth = to_depth
        self.worst_s = 0.0

    def ready(self, t_s: float, ended: bool) -> bool:
        return bool(self.colors) and (ended or self.colors[-1][0] >= t_s)

    def take(self, t_s: float, depth: np.ndarray) -> np.ndarray:
        times = np.array([c[0] for c in self.colors])
        i = int(np.argmin(np.abs(times - t_s)))
        self.worst_s = max(self.worst_s, abs(times[i] - t_s))
        return self.to_depth(depth, self.colors[i][1])


class Recorder:
    """Records ``streams`` into ``writer``; ``gripper`` and the pose file (``poses``) add their samples.

    ``live``: a camera (frames beyond ``LIVE_QUEUE_FRAMES`` of backlog are dropped and counted) rather
    than a playback or software device (whose callbacks may block: nothing is dropped).
    """

    def __init__(
        self, streams: Streams, writer: SessionWriter, gripper, *, live: bool, poses: Path | None = None
    ) -> None:
        self.streams, self.writer, self.gripper, self.poses = streams, writer, gripper, poses
        self.queue: queue.Queue[_Image | _Pose | None] = queue.Queue(maxsize=LIVE_QUEUE_FRAMES if live else 0)
        self.stats = RecorderStats()
        self.domains: dict[str, set[str]] = collections.defaultdict(set)
        self._errors: list[BaseException] = []
        self._matcher = self._color_matcher()
        self._pending: collections.deque[tuple[float, np.ndarray]] = collections.deque()
        self._thread = threading.Thread(target=self._write_loop, daemon=True, name="session-writer")
        self.notes: list[str] = []

    def _color_matcher(self) -> _ColorMatcher | None:
        if self.streams.color is None:
            return None
        depth_p, color_p = self.streams.depth[1], self.streams.color[1]
        if aligned(depth_p, color_p):
            return _ColorMatcher(lambda depth, color: color)
        kc = color_p.get_intrinsics()
        e = depth_p.get_extrinsics_to(color_p)  # RuntimeError when librealsense has none
        T = np.eye(4)
        T[:3, :3] = np.asarray(e.rotation).reshape(3, 3).T  # librealsense: column-major
        T[:3, 3] = e.translation
        K_d = pinhole_intrinsics(DEVICES, depth_p).K()
        K_c = np.array([[kc.fx, 0, kc.ppx], [0, kc.fy, kc.ppy], [0, 0, 1]])
        scale = self.writer.manifest.depth_scale
        return _ColorMatcher(lambda depth, color: reproject_color(depth * scale, K_d, color, K_c, T))

    # --- callbacks (librealsense's threads) --------------------------------------------------------

    def _put(self, item: _Image | _Pose) -> None:
        try:
            self.queue.put_nowait(item)
        except queue.Full:
            self.stats.backlog_dropped += 1

    def _on_frame(self, frame: rs.frame) -> None:
        try:
            kind = frame.get_profile().stream_type().name
            t_s = float(frame.get_timestamp()) / 1000.0
            self.domains[kind].add(frame.get_frame_timestamp_domain().name)
            stats = self.stats.streams.setdefault(kind, StreamStats(kind))
            item: _Image | _Pose
            if kind == "depth":
                depth = np.array(frame.as_depth_frame().get_data(), dtype=np.uint16, copy=True)
                item = _Image(kind, t_s, depth)
                stats.add(frame.get_frame_number())
            elif kind == "color":
                fmt = frame.get_profile().format().name
                rgb = TO_RGB[fmt](np.asanyarray(frame.as_video_frame().get_data()))
                item = _Image(kind, t_s, np.ascontiguousarray(rgb, dtype=np.uint8))
                stats.add(frame.get_frame_number())
            else:
                p = frame.as_pose_frame().get_pose_data()
                t, q = p.translation, p.rotation
                item = _Pose(t_s, (t.x, t.y, t.z, q.x, q.y, q.z, q.w), int(p.tracker_confidence))
                stats.add(frame.get_frame_number(), item.confidence)
            self._put(item)
        except BaseException as err:  # raised on the recording thread by stop()
            self._errors.append(err)

    # --- the writer thread -------------------------------------------------------------------------

    def _flush_pending(self, ended: bool) -> None:
        while self._pending:
            t_s, depth = self._pending[0]
            color = None
            if self._matcher is not None:
                if not self._matcher.ready(t_s, ended):
                    if ended:  # no colour frame at all: the frame cannot be complete
                        self._pending.clear()
                    return
                color = self._matcher.take(t_s, depth)
            self._pending.popleft()
            self.writer.add_frame(t_s, depth, color)
            self.stats.written += 1

    def _write_loop(self) -> None:
        try:
            while (item := self.queue.get()) is not None:
                if isinstance(item, _Pose):
                    self.writer.add_pose(item.t_s, item.pose, item.confidence)
                elif item.kind == "depth":
                    self._pending.append((item.t_s, item.image))
                elif item.kind == "color" and self._matcher is not None:
                    self._matcher.colors.append((item.t_s, item.image))
                self._flush_pending(ended=False)
            self._flush_pending(ended=True)
        except BaseException as err:
            self._errors.append(err)

    # --- control -----------------------------------------------------------------------------------

    def start(self) -> None:
        """Start the writer, the gripper source, the pose file and every sensor."""
        self._thread.start()
        self.gripper.start(self.writer.add_gripper)
        if self.poses is not None:
            for row in read_pose_csv(self.poses):
                self.writer.add_pose(float(row[0]), tuple(row[1:8]))
        for sensor, profile in self.streams.all():
            sensor.open(profile)
            sensor.start(self._on_frame)

    def stop(self, stopped_by: str) -> Path:
        """Stop every source, write what is queued, and complete the session; returns its folder."""
        for sensor, _ in self.streams.all():
            sensor.stop()
            sensor.close()
        self.gripper.stop()
        self.queue.put(None)
        self._thread.join()
        if self._errors:
            raise self._errors[0]
        return self.writer.close(stopped_by, self.notes + self._summary())

    def _summary(self) -> list[str]:
        notes = [f"recorded by umigen record with librealsense {'.'.join(map(str, sdk_version()))}"]
        for name, s in self.stats.streams.items():
            notes.append(f"{name}: {s.frames} frames, {s.dropped} dropped (frame numbers skipped)")
            if len(self.domains[name]) != 1 or self.domains[name] != self.domains["depth"]:
                clocks = sorted(self.domains[name]), sorted(self.domains["depth"])
                notes.append(f"{name} timestamps on {clocks[0]}, depth on {clocks[1]}")
        if self._matcher is not None:
            notes.append(
                f"colour: nearest frame within {self._matcher.worst_s * 1000:.1f} ms of each depth frame"
            )
        if self.stats.backlog_dropped:
            notes.append(f"{self.stats.backlog_dropped} frames dropped: the writer fell behind")
        if self.poses is not None:
            notes.append(f"poses from {self.poses.name}")
        return notes


def manifest_for(streams: Streams, session_id: str, task: str, status: RecordingStatus) -> SessionManifest:
    """The manifest of a recording of ``streams`` (created now)."""
    sensor = streams.depth[0]
    if not sensor.is_depth_sensor():
        raise InputError(DEVICES, "depth units", "the depth sensor has no depth units option")
    return SessionManifest(
        session_id=session_id,
        created_at=datetime.now(UTC),
        task=task,
        intrinsics=pinhole_intrinsics(DEVICES, streams.depth[1]),
        depth_scale=f32(sensor.as_depth_sensor().get_depth_scale()),
        recording=status,
    )


class DeviceSource:
    """The librealsense devices a recording reads: ``sensors`` of ``devices``. ``live``: cameras (the
    recording runs until told to stop); otherwise a playback (paused while its sensors start, ended when
    it reaches the end of the file) or a software device (ended by ``finished`` being set)."""

    def __init__(self, devices: list[rs.device], live: bool, playback: rs.playback | None = None) -> None:
        self.devices, self.live, self.playback = devices, live, playback
        self.finished = threading.Event()
        if playback is not None:
            playback.set_status_changed_callback(self._on_status)

    def _on_status(self, status: rs.playback_status) -> None:
        if status == rs.playback_status.stopped:
            self.finished.set()

    def sensors(self) -> list[rs.sensor]:
        return [sensor for device in self.devices for sensor in device.query_sensors()]

    def names(self) -> list[str]:
        def name(d: rs.device) -> str:
            serial = (
                d.get_info(rs.camera_info.serial_number) if d.supports(rs.camera_info.serial_number) else ""
            )
            return f"{d.get_info(rs.camera_info.name)} {serial}".strip()

        return [name(d) for d in self.devices]

    @contextlib.contextmanager
    def starting(self) -> Iterator[None]:
        """Around starting the sensors: a playback waits paused until all have started."""
        if self.playback is not None:
            self.playback.pause()
        yield
        if self.playback is not None:
            self.playback.resume()


@contextlib.contextmanager
def playback_source(bag: Path) -> Iterator[DeviceSource]:
    """A recording played back, not in real time, as a device source."""
    context = rs.context()
    try:
        device = context.load_device(str(bag)).as_playback()
    except RuntimeError as err:
        raise InputError(bag, "<file>", f"not a readable RealSense recording ({err})") from None
    device.set_real_time(False)
    try:
        yield DeviceSource([device], live=False, playback=device)
    finally:
        context.unload_device(str(bag))


def live_source(context: rs.context | None = None) -> DeviceSource:
    """Every connected device the installed librealsense drives, timestamps on the host clock."""
    context = context or rs.context()
    devices = list(context.query_devices())
    if not devices:
        raise InputError(DEVICES, "RealSense", "no device found (umigen record --list says what is seen)")
    for device in devices:
        for sensor in device.query_sensors():
            if sensor.supports(rs.option.global_time_enabled):
                sensor.set_option(rs.option.global_time_enabled, 1)
    return DeviceSource(devices, live=True)


def record(
    out: Path,
    source: DeviceSource,
    gripper,
    *,
    session_id: str,
    task: str,
    poses: Path | None = None,
    size: tuple[int, int] | None = None,
    fps: int | None = None,
    stop: Callable[[RecorderStats], str | None] = lambda stats: None,
    tick: Callable[[RecorderStats], None] = lambda stats: None,
    tick_s: float = 0.5,
) -> Path:
    """Record ``source`` into the session folder ``out`` until ``stop(stats)`` names a reason (or a
    playback ends); ``tick(stats)`` is called every ``tick_s`` (the live counters). Ctrl-C stops
    cleanly too. Returns ``out``; a recording that dies leaves ``out`` cut short, never removed."""
    streams = find_streams(source.sensors(), size, fps)
    if poses is not None:  # a given file wins over a pose stream (e.g. an offline-refined trajectory)
        streams = dataclasses.replace(streams, pose=None)
    if streams.pose is None and poses is None:
        raise InputError(DEVICES, "pose stream", "no tracking camera: give the poses' file (--poses)")
    recorder_name = f"umigen record (librealsense {'.'.join(map(str, sdk_version()))})"
    manifest = manifest_for(streams, session_id, task, recording_status(recorder_name, source.names()))
    writer = SessionWriter(
        out, manifest, color=streams.color is not None, confidence=streams.pose is not None
    )
    recorder = Recorder(streams, writer, gripper, live=source.live, poses=poses)
    with source.starting():
        recorder.start()
    reason = None
    try:
        while reason is None:
            if source.finished.wait(tick_s):
                reason = "end of playback" if source.playback is not None else "source finished"
            tick(recorder.stats)
            reason = reason or stop(recorder.stats)
    except KeyboardInterrupt:
        reason = "ctrl-c"
    return recorder.stop(reason)
