"""A small hand-built pick-and-place episode with known geometry, for generation unit tests.

The scene: a table grid at z = 0 and a 4 cm cube centred at (0.5, 0.1, 0.02); the target is a 6 cm
cube at (0.5, -0.15, 0.03). The end-effector (pointing down, yawed by 0.3 rad) descends onto the cube,
closes (frame ``GRASP``), lifts, carries it to the target, sets it down on the target's top and opens
(frame ``RELEASE``), then rises again. A wrist camera sits 10 cm behind the tool centre point looking
along the tool axis, and sees the gripper's two fingers (fixed in the camera frame) in every frame.
"""

from __future__ import annotations

import itertools
from pathlib import Path

import numpy as np

from schemas import Episode, EpisodeMeta, Intrinsics, Transform
from schemas.annotation import Annotation
from schemas.generation import GenerationSpec
from umigen.generation.job import annotate_sources
from umigen.generation.sources import SourceEpisode, source_episode
from umigen.geometry import matrix_to_pose7, matrix_to_rot6d, rot_z, translation

OBJECT_CENTRE = np.array([0.5, 0.1, 0.02])
TARGET_CENTRE = np.array([0.5, -0.15, 0.03])
INTRINSICS = Intrinsics(width=320, height=240, fx=250.0, fy=250.0, cx=159.5, cy=119.5)
T_EE_CAM = translation([0.0, 0.0, -0.10])
GRASP = 10
RELEASE = 27
LENGTH = 34
FINGER_POINTS = 20
PLACED_CENTRE = TARGET_CENTRE + np.array([0.0, 0.0, 0.05])
"""Where the cube's centre is set down: on the target's top."""


def _cube(centre: np.ndarray, size: float, n: int, rng: np.random.Generator) -> np.ndarray:
    face = rng.integers(0, 3, n)
    pts = rng.uniform(-0.5, 0.5, (n, 3))
    pts[np.arange(n), face] = np.sign(rng.uniform(-1, 1, n)) * 0.5
    pts[face == 2, 2] = 0.5  # the bottom face rests on the table and is never seen
    return centre + pts * size


def ee_trajectory() -> np.ndarray:
    """(LENGTH, 4, 4) T_base_ee: z axis pointing down, yaw 0.3."""
    down = np.diag([1.0, -1.0, -1.0, 1.0]) @ rot_z(0.3)
    above_obj, at_obj = OBJECT_CENTRE + [0, 0, 0.15], OBJECT_CENTRE + [0, 0, 0.0]
    above_tar = TARGET_CENTRE + [0, 0, 0.2]
    keys = [
        (0, above_obj),
        (GRASP, at_obj),
        (14, above_obj),
        (22, above_tar),
        (RELEASE, PLACED_CENTRE),
        (LENGTH - 1, above_tar),
    ]
    pos = np.zeros((LENGTH, 3))
    for (t0, p0), (t1, p1) in itertools.pairwise(keys):
        for t in range(t0, t1 + 1):
            pos[t] = p0 + (p1 - p0) * (t - t0) / (t1 - t0)
    return np.stack([translation(p) @ down for p in pos])


def _fingers_cam() -> np.ndarray:
    """(2 × FINGER_POINTS, 3) two finger plates 3 cm either side of the tool axis, from 4 cm above the
    tool centre point down to it, in the camera frame (z forward = down the tool axis)."""
    g = np.linspace(0.0, 1.0, FINGER_POINTS)
    plate = np.stack([np.zeros_like(g), 0.01 * np.sin(7 * g), 0.06 + 0.04 * g], axis=1)
    return np.concatenate([plate + [-0.03, 0.0, 0.0], plate + [0.03, 0.0, 0.0]])


FINGERS_CAM = _fingers_cam()
GRIPPER_BOX_CAM = [[-0.04, -0.015, 0.055], [0.04, 0.015, 0.105]]


def synthetic_episode(
    points_per_frame: int = 600, seed: int = 0, grid: int = 12, cube_points: int = 150
) -> Episode:
    """The toy episode; ``grid`` × ``grid`` table points and ``cube_points`` per cube set its density."""
    rng = np.random.default_rng(seed)
    T_ee = ee_trajectory()
    T = len(T_ee)
    table = np.stack(
        np.meshgrid(np.linspace(0.2, 0.8, grid), np.linspace(-0.4, 0.4, grid), [0.0]), -1
    ).reshape(-1, 3)
    target = _cube(TARGET_CENTRE, 0.06, cube_points, rng)
    obj_local = _cube(np.zeros(3), 0.04, cube_points, rng)
    T_cam = T_ee @ T_EE_CAM
    clouds = np.zeros((T, points_per_frame, 6), dtype=np.float32)
    for t in range(T):
        carry = T_ee[min(t, RELEASE)] @ np.linalg.inv(T_ee[GRASP]) if t >= GRASP else np.eye(4)
        obj = obj_local + OBJECT_CENTRE
        obj = obj @ carry[:3, :3].T + carry[:3, 3]
        fingers = FINGERS_CAM @ T_cam[t, :3, :3].T + T_cam[t, :3, 3]
        pts = np.concatenate([table, target, obj, fingers])[:points_per_frame]
        clouds[t, : len(pts), :3] = pts
        clouds[t, : len(pts), 3:] = 128
    frames = np.arange(T)
    gripper = np.where((frames >= GRASP) & (frames < RELEASE), 0.0, 0.08).astype(np.float32)
    state = np.concatenate([T_ee[:, :3, 3], matrix_to_rot6d(T_ee[:, :3, :3]), gripper[:, None]], axis=1)
    action = np.concatenate([state[1:], state[-1:]]).astype(np.float32)
    count = len(table) + 2 * cube_points + len(FINGERS_CAM)
    cam = clouds.copy()
    inv = np.linalg.inv(T_cam)
    cam[..., :3] = np.einsum("tij,tnj->tni", inv[:, :3, :3], clouds[..., :3]) + inv[:, None, :3, 3]
    return Episode(
        meta=EpisodeMeta(
            episode_id="toy", task="toy", intrinsics=INTRINSICS, T_ee_cam=Transform.from_array(T_EE_CAM)
        ),
        point_cloud=clouds,
        point_count=np.full(T, min(count, points_per_frame), dtype=np.int32),
        point_cloud_cam=cam.astype(np.float32),
        agent_pos=state.astype(np.float32),
        action=action,
        ee_pose=matrix_to_pose7(T_ee).astype(np.float32),
        cam_pose=matrix_to_pose7(T_cam).astype(np.float32),
        gripper=gripper,
    )


def synthetic_spec(**overrides) -> GenerationSpec:
    base = {
        "source": {"uri": "unused", "format": "lance"},
        "state": {"position": [0, 3], "rotation6d": [3, 9]},
        "action": {"position": [0, 3], "rotation6d": [3, 9], "kind": "absolute"},
        "rest": "static",
        "objects": [
            {"name": "cube", "role": "manipulated", "bbox": [[0.47, 0.07, 0.0], [0.53, 0.13, 0.05]]},
            {"name": "bin", "role": "target", "bbox": [[0.46, -0.19, 0.0], [0.54, -0.11, 0.07]]},
        ],
        "stages": [
            {"kind": "motion", "until": 4},
            {"kind": "skill", "object": "cube", "until": 16, "grasp": GRASP},
            {"kind": "motion", "until": 22},
            {"kind": "skill", "object": "bin"},
        ],
        "placements": [{"cube": [0.05, -0.03, 0.0, 0.6], "bin": [-0.02, 0.04, 0.0, -0.4]}],
        "points": 256,
    }
    base.update(overrides)
    return GenerationSpec.model_validate(base)


def annotated(spec: GenerationSpec, episode: Episode | None = None) -> tuple[SourceEpisode, Annotation]:
    """The toy episode (or ``episode``) as a source of ``spec`` and its annotation, as ``load_job``
    annotates it (the gripper's box found in its views when the spec gives none)."""
    src = source_episode(episode if episode is not None else synthetic_episode(), spec)
    (ann,) = annotate_sources(spec, [src], Path("spec.yaml"))
    return src, ann
