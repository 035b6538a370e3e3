"""Scripted-expert rollouts: success rates, and source demonstrations as ``schemas.Episode``.

Episode layout (T frames; frame t is the observation before action t; dataset contract, DESIGN.md §6):

- ``point_cloud`` (T, N, 6): wrist-camera cloud, base frame; ``point_cloud_cam``: same points, camera frame
- ``agent_pos`` (T, 10): ee xyz + rot6d(``R_base_ee``) + gripper opening (m)
- ``action`` (T, 10): target ee xyz + rot6d + gripper command (-1 open, +1 close)
- ``ee_pose``, ``cam_pose`` (T, 7): ``T_base_ee``, ``T_base_cam`` (wrist, OpenCV) as xyz + qxyzw
- ``gripper`` (T,): opening (m); ``timestamp_s`` (T,): t / 20 Hz
- ``extras["front_point_cloud"]`` (T, N, 6) float32 and ``extras["front_point_count"]`` (T,) int32:
  the front camera's cloud, base frame
- ``extras["wrist_view_cam"]`` (T, N, 6) float32 and ``extras["wrist_view_count"]`` (T,) int32: the
  wrist camera's own view in its frame, not cropped to the workspace (what a camera-frame policy reads)
- ``extras["object_poses"]`` (T, K, 7) float32: ``T_base_obj`` of the task's scene objects
  (``umigen.sim.spec.SPECS[task].objects`` order); frame 0 is the scene a replay rebuilds
- ``extras["joint_pos"]`` (T, dof) float32: the arm's joint angles (frame 0 restores the start pose)
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from schemas.episode import Episode, EpisodeMeta
from schemas.placement import Placement
from schemas.transform import Transform
from umigen.sim.experts import make_expert
from umigen.sim.placement import PlacedEnv
from umigen.sim.scene import poses_array
from umigen.sim.sim_env import SimEnv, SimObservation
from umigen.sim.spec import CONTROL_FREQ_HZ

HOLD_STEPS = 3
"""Steps recorded after the expert's last phase (its final command, held)."""


def episode_seed(seed: int, index: int) -> int:
    """The reset seed of episode ``index`` of a collection seeded ``seed``."""
    return int(np.random.SeedSequence([seed, index]).generate_state(1)[0])


@dataclass
class _Recorder:
    """Per-frame arrays of one rollout, appended step by step."""

    frames: dict[str, list[np.ndarray]] = field(default_factory=dict)

    def add(self, **arrays: np.ndarray | np.generic | None) -> None:
        for key, value in arrays.items():
            self.frames.setdefault(key, []).append(np.asarray(value))

    def stacked(self, key: str, dtype: type) -> np.ndarray:
        return np.stack(self.frames[key]).astype(dtype)


def expert_rollout(env: SimEnv | PlacedEnv, seed: int, record: bool = False) -> tuple[bool, _Recorder]:
    """Run the task's expert for one episode reset with ``seed``; success = the task held at some step.

    With ``record`` the observations (the env's views must include "wrist" and "front"), actions and
    privileged state of every frame are kept in the recorder (else it stays empty).
    """
    obs = env.reset(seed=seed)
    expert = make_expert(env.task, env.robot)
    recorder = _Recorder()
    success, tail = False, 0
    for _ in range(env.horizon):
        state = env.privileged()
        action = expert.act(state)
        if record:
            _record(recorder, env, obs, action, state.objects)
        obs, solved = env.step(action)
        success |= solved
        tail += expert.done
        if tail >= HOLD_STEPS:
            break
    return success, recorder


def _record(
    rec: _Recorder, env: SimEnv | PlacedEnv, obs: SimObservation, action: np.ndarray, objects: dict
) -> None:
    rec.add(
        point_cloud=obs.wrist_cloud,
        point_cloud_cam=obs.wrist_cloud_cam,
        point_count=np.int32(obs.wrist_count),
        front_point_cloud=obs.front_cloud,
        front_point_count=np.int32(obs.front_count),
        wrist_view_cam=obs.wrist_view_cam,
        wrist_view_count=np.int32(obs.wrist_view_count),
        agent_pos=obs.agent_pos,
        action=action,
        ee_pose=obs.ee_pose,
        cam_pose=obs.cam_pose,
        gripper=np.float32(obs.gripper),
        object_poses=poses_array(objects, env.spec),
        joint_pos=env.joint_positions(),
    )


def _episode(rec: _Recorder, env: SimEnv, episode_id: str, success: bool) -> Episode:
    f32 = np.float32
    T = len(rec.frames["action"])
    meta = EpisodeMeta(
        episode_id=episode_id,
        task=env.task,
        embodiment=env.robot,
        source="robosuite",
        intrinsics=env.wrist_intrinsics(),
        T_ee_cam=Transform.from_array(env.T_ee_cam()),
        success=success,
    )
    return Episode(
        meta=meta,
        point_cloud=rec.stacked("point_cloud", f32),
        point_cloud_cam=rec.stacked("point_cloud_cam", f32),
        point_count=rec.stacked("point_count", np.int32),
        agent_pos=rec.stacked("agent_pos", f32),
        action=rec.stacked("action", f32),
        ee_pose=rec.stacked("ee_pose", f32),
        cam_pose=rec.stacked("cam_pose", f32),
        gripper=rec.stacked("gripper", f32),
        timestamp_s=np.arange(T, dtype=np.float64) / CONTROL_FREQ_HZ,
        extras={
            "front_point_cloud": rec.stacked("front_point_cloud", f32),
            "front_point_count": rec.stacked("front_point_count", np.int32),
            "wrist_view_cam": rec.stacked("wrist_view_cam", f32),
            "wrist_view_count": rec.stacked("wrist_view_count", np.int32),
            "object_poses": rec.stacked("object_poses", f32),
            "joint_pos": rec.stacked("joint_pos", f32),
        },
    )


def collect_expert_episodes(
    task: str,
    robot: str,
    n: int,
    *,
    seed: int = 0,
    points: int = 512,
    camera_size: int = 84,
    max_attempts: int | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> list[Episode]:
    """``n`` successful expert demonstrations of ``task`` on ``robot`` (see the module docstring).

    Attempt ``i`` resets with ``episode_seed(seed, i)`` and is named ``sim-{task}-{robot}-s{seed}-{i}``;
    failed attempts are skipped. Raises RuntimeError when ``max_attempts`` (default ``2 n + 5``) run out
    first. Opens this process's one rendering environment for the duration of the call. ``progress``
    is told ``(kept, n)`` after each attempt.
    """
    attempts = 2 * n + 5 if max_attempts is None else max_attempts
    episodes: list[Episode] = []
    with SimEnv(task, robot, points=points, camera_size=camera_size, seed=seed) as env:
        for i in range(attempts):
            if len(episodes) == n:
                break
            success, rec = expert_rollout(env, episode_seed(seed, i), record=True)
            if success:
                episodes.append(_episode(rec, env, f"sim-{task}-{robot}-s{seed}-{i}", True))
            if progress is not None:
                progress(len(episodes), n)
    if len(episodes) < n:
        raise RuntimeError(f"{task}/{robot}: only {len(episodes)} of {n} expert episodes succeeded")
    return episodes


def collect_at_placements(
    task: str,
    robot: str,
    placements: list[Placement],
    *,
    seed: int = 0,
    points: int = 512,
    camera_size: int = 84,
    tries: int = 3,
) -> list[Episode]:
    """One successful expert demonstration of ``task`` on ``robot`` per placement (``umigen.sim.placement``),
    in ``placements`` order: placement ``k``'s attempt ``j`` resets with ``episode_seed(seed, tries * k + j)``
    and is named ``sim-{task}-{robot}-s{seed}-at{k}``. Raises RuntimeError naming the placement whose
    ``tries`` attempts all failed."""
    episodes: list[Episode] = []
    with SimEnv(task, robot, points=points, camera_size=camera_size, seed=seed) as env:
        for k, placement in enumerate(placements):
            placed = PlacedEnv(env, placement)
            for j in range(tries):
                success, rec = expert_rollout(placed, episode_seed(seed, tries * k + j), record=True)
                if success:
                    episodes.append(_episode(rec, env, f"sim-{task}-{robot}-s{seed}-at{k}", True))
                    break
            else:
                raise RuntimeError(f"{task}/{robot}: the expert failed {tries} times at {placement.xy}")
    return episodes


def expert_successes(task: str, robot: str, n: int, *, seed: int = 0) -> list[bool]:
    """Success of each of the first ``n`` expert attempts (the seeds ``collect_expert_episodes`` uses),
    run without cameras (rendering does not change the physics)."""
    with SimEnv(task, robot, views=(), seed=seed) as env:
        return [expert_rollout(env, episode_seed(seed, i))[0] for i in range(n)]
