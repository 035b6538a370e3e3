"""The handheld pick-and-place motion: TCP poses, gripper opening and the carried kiwi's pose over time.

The operator lifts the device from its dock, approaches the kiwi along the gripper's approach axis,
closes the fingers on it, lifts it, carries it over the plate, lowers it onto the plate, opens and
retreats. Between keyframes the TCP follows minimum-jerk profiles (translation lerp, rotation slerp,
both on ``10 s^3 - 15 s^4 + 6 s^5``), as human reaching roughly does. A smooth hand tremor (a few
sinusoids: ~1.5 mm / 0.3° sway below 1.5 Hz, ~0.3 mm / 0.05° physiological tremor at 6–11 Hz) is added
in the ee frame, faded out while the hand rests in the dock and while the fingers close or open, so the
kiwi is picked up and set down exactly where it lies (no jumps, no interpenetration).

All poses are ``T_base_ee`` (…, 4, 4) in metres; times are seconds from the start of the recording.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from umigen.example import rig
from umigen.example.scene import KIWI_SEMI_AXES_M, PLATE_HEIGHT_M, Layout, kiwi_resting_pose
from umigen.geometry import compose, invert, rot_z, translation

DOCK_TCP_M = (0.24, 0.0, 0.25)
DOCK_TILT_RAD = np.deg2rad(38.0)
GRASP_TILT_RANGE_RAD = (np.deg2rad(30.0), np.deg2rad(40.0))
GRASP_ABOVE_CENTRE_M = 0.0035
PREGRASP_BACKOFF_M = 0.08
LIFT_M = 0.10
PREPLACE_ABOVE_M = 0.06
RETREAT_BACKOFF_M = 0.07
RETREAT_UP_M = 0.05
TREMOR_FADE_S = 0.25

# (name of the keyframe reached at the end of the segment, nominal duration s, randomised?)
_SEGMENTS: tuple[tuple[str, float, bool], ...] = (
    ("leave_dock", 0.20, False),
    ("pregrasp", 0.75, True),
    ("close_start", 0.35, True),
    ("close_end", 0.30, False),
    ("lift_start", 0.05, False),
    ("lift_end", 0.40, True),
    ("preplace", 0.60, True),
    ("open_start", 0.35, True),
    ("open_end", 0.30, False),
    ("retreat_start", 0.05, False),
    ("retreat_end", 0.40, True),
    ("end", 0.15, False),
)


def R_base_ee(yaw: float, tilt: float) -> np.ndarray:
    """The TCP orientation (3, 3) for a grasp from above: approach axis (ee z) tilted ``tilt`` rad from
    straight down towards the heading ``yaw`` (rad about base z); fingers (ee x) stay horizontal."""
    top_down = np.array([[0.0, -1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
    tilt_about_ee_x = Rotation.from_rotvec([tilt, 0.0, 0.0]).as_matrix()
    return rot_z(yaw)[:3, :3] @ top_down @ tilt_about_ee_x


def _pose(R: np.ndarray, t: np.ndarray) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = t
    return T


def min_jerk(s: np.ndarray) -> np.ndarray:
    """The minimum-jerk time scaling of ``s`` in [0, 1] (clipped): zero velocity and acceleration at ends."""
    s = np.clip(s, 0.0, 1.0)
    return s**3 * (10.0 - 15.0 * s + 6.0 * s**2)


@dataclass(frozen=True)
class Tremor:
    """Sum of sinusoids per ee-frame axis: ``amp`` (S, 6) (metres for xyz, radians for the rotation
    vector), ``freq_hz`` (S, 6), ``phase`` (S, 6)."""

    amp: np.ndarray
    freq_hz: np.ndarray
    phase: np.ndarray

    @classmethod
    def sample(cls, rng: np.random.Generator) -> Tremor:
        sway = (2, 0.4, 1.5, 1.5e-3, np.deg2rad(0.3))
        shake = (3, 6.0, 11.0, 0.3e-3, np.deg2rad(0.05))
        amp, freq, phase = [], [], []
        for n, f_lo, f_hi, a_lin, a_rot in (sway, shake):
            scale = np.array([a_lin] * 3 + [a_rot] * 3)
            amp.append(scale * rng.uniform(0.5, 1.0, size=(n, 6)))
            freq.append(rng.uniform(f_lo, f_hi, size=(n, 6)))
            phase.append(rng.uniform(0.0, 2.0 * np.pi, size=(n, 6)))
        return cls(np.concatenate(amp), np.concatenate(freq), np.concatenate(phase))

    def twist(self, t: np.ndarray) -> np.ndarray:
        """The tremor ``(N, 6)`` (translation xyz, rotation vector) at times ``t`` (N,)."""
        arg = 2.0 * np.pi * self.freq_hz[None] * t[:, None, None] + self.phase[None]
        return np.sum(self.amp[None] * np.sin(arg), axis=1)


@dataclass(frozen=True)
class Demonstration:
    """One planned pick-and-place.

    ``key_times`` (K,) s and ``key_poses`` (K, 4, 4) ``T_base_ee`` are the keyframes (named by
    ``key_names``, the first being ``dock``); ``T_ee_kiwi`` (4, 4) is the grasp; ``T_base_kiwi_start`` and
    ``T_base_kiwi_end`` (4, 4) where the kiwi lies before and after; ``grasp_width_m`` the finger opening
    on the kiwi; ``still`` the time intervals (s) without tremor.
    """

    key_names: tuple[str, ...]
    key_times: np.ndarray
    key_poses: np.ndarray
    T_ee_kiwi: np.ndarray
    T_base_kiwi_start: np.ndarray
    T_base_kiwi_end: np.ndarray
    grasp_width_m: float
    tremor: Tremor
    still: tuple[tuple[float, float], ...]

    @property
    def duration_s(self) -> float:
        return float(self.key_times[-1])

    def time_of(self, key: str) -> float:
        """When keyframe ``key`` is reached (s)."""
        return float(self.key_times[self.key_names.index(key)])

    def planned_T_base_ee(self, t: np.ndarray) -> np.ndarray:
        """The tremor-free TCP poses (N, 4, 4) at times ``t`` (N,), minimum-jerk between keyframes."""
        t = np.asarray(t, dtype=np.float64)
        seg = np.clip(np.searchsorted(self.key_times, t, side="right") - 1, 0, len(self.key_times) - 2)
        t0, t1 = self.key_times[seg], self.key_times[seg + 1]
        s = min_jerk((t - t0) / (t1 - t0))
        A, B = self.key_poses[seg], self.key_poses[seg + 1]
        rel = Rotation.from_matrix(np.swapaxes(A[:, :3, :3], 1, 2) @ B[:, :3, :3]).as_rotvec()
        R = A[:, :3, :3] @ Rotation.from_rotvec(rel * s[:, None]).as_matrix()
        p = A[:, :3, 3] + s[:, None] * (B[:, :3, 3] - A[:, :3, 3])
        out = np.zeros((len(t), 4, 4))
        out[:, :3, :3], out[:, :3, 3], out[:, 3, 3] = R, p, 1.0
        return out

    def tremor_envelope(self, t: np.ndarray) -> np.ndarray:
        """Tremor gain (N,) in [0, 1]: 0 inside ``still`` intervals, rising smoothly over
        ``TREMOR_FADE_S`` away from them."""
        t = np.asarray(t, dtype=np.float64)
        gap = np.full(t.shape, np.inf)
        for lo, hi in self.still:
            gap = np.minimum(gap, np.maximum(0.0, np.maximum(lo - t, t - hi)))
        return min_jerk(gap / TREMOR_FADE_S)

    def T_base_ee(self, t: np.ndarray) -> np.ndarray:
        """The true TCP poses (N, 4, 4) at times ``t`` (N,): the plan with the hand's tremor."""
        t = np.asarray(t, dtype=np.float64)
        twist = self.tremor.twist(t) * self.tremor_envelope(t)[:, None]
        shake = np.zeros((len(t), 4, 4))
        shake[:, :3, :3] = Rotation.from_rotvec(twist[:, 3:]).as_matrix()
        shake[:, :3, 3], shake[:, 3, 3] = twist[:, :3], 1.0
        return compose(self.planned_T_base_ee(t), shake)

    def gripper_width(self, t: np.ndarray) -> np.ndarray:
        """The finger opening (N,) in metres at times ``t`` (N,)."""
        t = np.asarray(t, dtype=np.float64)
        c0, c1 = self.time_of("close_start"), self.time_of("close_end")
        o0, o1 = self.time_of("open_start"), self.time_of("open_end")
        closing = min_jerk((t - c0) / (c1 - c0)) - min_jerk((t - o0) / (o1 - o0))
        return rig.OPEN_WIDTH_M + closing * (self.grasp_width_m - rig.OPEN_WIDTH_M)

    def T_base_kiwi(self, t: np.ndarray) -> np.ndarray:
        """The kiwi's poses (N, 4, 4): lying still, then held by the fingers, then lying on the plate."""
        t = np.asarray(t, dtype=np.float64)
        held = compose(self.T_base_ee(t), self.T_ee_kiwi)
        before = t < self.time_of("close_end")
        after = t > self.time_of("open_start")
        held[before] = self.T_base_kiwi_start
        held[after] = self.T_base_kiwi_end
        return held


def T_base_ee_dock() -> np.ndarray:
    """Where the TCP rests in the dock when the recording starts (4, 4)."""
    return _pose(R_base_ee(0.0, DOCK_TILT_RAD), np.asarray(DOCK_TCP_M))


def T_base_odom() -> np.ndarray:
    """The T265's odometry frame in the base frame (4, 4), as the T265 defines it: origin where the tracker
    starts (in the dock), y up against gravity, -z along the tracker's initial heading (its forward axis,
    -z of the body, projected on the horizontal). So ``T_odom_tracker`` at t = 0 is a pure rotation (the
    dock's 38° tilt), not the identity."""
    T_base_tracker = compose(T_base_ee_dock(), invert(rig.T_tracker_ee()))
    forward = -T_base_tracker[:3, 2] * [1.0, 1.0, 0.0]
    z_axis = -forward / np.linalg.norm(forward)
    y_axis = np.array([0.0, 0.0, 1.0])
    return _pose(np.column_stack([np.cross(y_axis, z_axis), y_axis, z_axis]), T_base_tracker[:3, 3])


def plan_demonstration(layout: Layout, rng: np.random.Generator) -> Demonstration:
    """Plan the pick-and-place for ``layout``; ``rng`` draws the grasp tilt, segment durations and tremor."""
    T_kiwi0 = layout.T_base_kiwi
    kiwi_yaw = float(np.arctan2(T_kiwi0[1, 0], T_kiwi0[0, 0]))
    tilt = float(rng.uniform(*GRASP_TILT_RANGE_RAD))
    grasp = _pose(R_base_ee(kiwi_yaw, tilt), T_kiwi0[:3, 3] + [0.0, 0.0, GRASP_ABOVE_CENTRE_M])
    T_ee_kiwi = compose(invert(grasp), T_kiwi0)
    plate_xy = layout.T_base_plate[:2, 3]
    T_kiwi1 = kiwi_resting_pose(plate_xy[0], plate_xy[1], layout.place_yaw_rad, support_z=PLATE_HEIGHT_M)
    place = compose(T_kiwi1, invert(T_ee_kiwi))

    def along_approach(T: np.ndarray, back_m: float, up_m: float = 0.0) -> np.ndarray:
        return compose(translation(-back_m * T[:3, 2] + [0.0, 0.0, up_m]), T)

    dock = T_base_ee_dock()
    poses = {
        "dock": dock,
        "leave_dock": dock,
        "pregrasp": along_approach(grasp, PREGRASP_BACKOFF_M),
        "close_start": grasp,
        "close_end": grasp,
        "lift_start": grasp,
        "lift_end": along_approach(grasp, 0.0, LIFT_M),
        "preplace": along_approach(place, 0.0, PREPLACE_ABOVE_M),
        "open_start": place,
        "open_end": place,
        "retreat_start": place,
        "retreat_end": along_approach(place, RETREAT_BACKOFF_M, RETREAT_UP_M),
    }
    poses["end"] = poses["retreat_end"]
    scale = rng.uniform(0.9, 1.15, size=len(_SEGMENTS))
    durations = [
        d * (k if randomised else 1.0) for (_, d, randomised), k in zip(_SEGMENTS, scale, strict=True)
    ]
    names = ("dock", *(name for name, _, _ in _SEGMENTS))
    times = np.concatenate([[0.0], np.cumsum(durations)])
    at = dict(zip(names, times, strict=True))
    return Demonstration(
        key_names=names,
        key_times=times,
        key_poses=np.stack([poses[n] for n in names]),
        T_ee_kiwi=T_ee_kiwi,
        T_base_kiwi_start=T_kiwi0,
        T_base_kiwi_end=T_kiwi1,
        grasp_width_m=2.0 * KIWI_SEMI_AXES_M[1],
        tremor=Tremor.sample(rng),
        still=(
            (0.0, at["leave_dock"]),
            (at["close_start"], at["lift_start"]),
            (at["open_start"], at["retreat_start"]),
        ),
    )
