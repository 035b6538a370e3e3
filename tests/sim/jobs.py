"""Simulator checks run in fresh spawned processes (one rendering environment per process).

Each function builds what it needs, returns plain data, and is called through
``umigen.sim.parallel.run_jobs`` from the tests.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from schemas.episode import Episode
from umigen.geometry.transforms import apply, invert, pose7_to_matrix
from umigen.sim import SimEnv, collect_expert_episodes, expert_successes, replay_all
from umigen.sim.cameras import frame_points
from umigen.sim.replay import ReplayResult
from umigen.sim.scene import apply_placement
from umigen.sim.spec import task_spec

SURFACE_PROBES = {
    "Lift": ("cube", np.array([0.0, 0.0, 0.02])),
    "Stack": ("cubeA", np.array([0.0, 0.0, 0.02])),
    "PickPlaceCan": ("can", np.array([0.0, 0.0, 0.04])),
    "NutAssemblySquare": ("nut", np.array([0.054, 0.0, 0.01])),  # top of the handle
    "CloseDrawer": ("drawer", np.array([-0.1 - 0.035, 0.0, 0.07 + 0.008])),  # top of the handle bar
}
"""A point on the visible top of each task's manipulated object, in the object's frame."""


def probe_env(task: str, robot: str, steps: int = 4) -> dict:
    """Reset, hold still for ``steps`` steps, and report what the cameras saw and where things are."""
    with SimEnv(task, robot, points=256) as env:
        obs = env.reset(seed=1)
        hold = obs.agent_pos.copy()
        hold[9] = -1.0
        for _ in range(steps):
            obs, _ = env.step(hold)  # every step renders both views and checks their depth
        # distance from a point on the manipulated object's top (SURFACE_PROBES) to the nearest
        # full-resolution point of each view
        name, local = SURFACE_PROBES[task]
        T = env.object_poses()[name]
        probe = T[:3, :3] @ local + T[:3, 3]
        nearest = {}
        for view in ("wrist", "front"):
            base, _ = frame_points(env.frames[view], env.spec.workspace_array())
            nearest[view] = float(np.linalg.norm(base[:, :3] - probe, axis=1).min())
        cam = env.frames["wrist"].T_base_cam
        return {
            "obs": obs,
            "nearest": nearest,
            "T_ee_cam": env.T_ee_cam(),
            "cloud_cam_error": float(
                np.abs(
                    apply(invert(cam), obs.wrist_cloud[:, :3].astype(np.float64)) - obs.wrist_cloud_cam[:, :3]
                ).max()
            ),
            "cam_pose_error": float(np.abs(pose7_to_matrix(obs.cam_pose) - cam).max()),
            "ee_pose_error": float(np.abs(pose7_to_matrix(obs.ee_pose) - env.ee_pose()).max()),
        }


def expert_lift(robot: str, n: int) -> list[bool]:
    return expert_successes("Lift", robot, n)


def trajectories_with_and_without_cameras(task: str, robot: str, steps: int) -> tuple[np.ndarray, np.ndarray]:
    """ee positions under the same actions, rendering both views and rendering none."""
    out = []
    for views in (("wrist", "front"), ()):
        with SimEnv(task, robot, views=views) as env:
            obs = env.reset(seed=3)
            target = obs.agent_pos.copy()
            path = []
            for k in range(steps):
                target[2] -= 0.004
                target[9] = 1.0 if k > steps // 2 else -1.0
                obs, _ = env.step(target)
                path.append(obs.ee_pose[:3])
            out.append(np.array(path))
    return out[0], out[1]


def placed_scene(task: str, robot: str, placement: dict) -> tuple[dict, dict, dict]:
    """Object poses after a reset, what ``apply_placement`` asks for, and what the simulator then holds."""
    with SimEnv(task, robot, views=()) as env:
        env.reset(seed=2)
        before = env.object_poses()
        wanted = apply_placement(before, placement, env.spec)
        env.place(wanted)
        return before, wanted, env.object_poses()


def reset_scenes(task: str, robot: str, seeds: list[int]) -> list[tuple[dict, np.ndarray]]:
    """(object poses, arm joint angles) after a reset with each of ``seeds``."""
    with SimEnv(task, robot, views=()) as env:
        out = []
        for seed in seeds:
            env.reset(seed=seed)
            out.append((env.object_poses(), env.joint_positions()))
        return out


def second_render_env_refused(task: str, robot: str) -> str:
    with SimEnv(task, robot):
        try:
            SimEnv(task, robot)
        except RuntimeError as err:
            return str(err)
    return ""


def collect_and_replay_shifted(task: str, robot: str, shift: tuple[float, ...]) -> list[ReplayResult]:
    """One expert episode replayed as is, and with the whole scene (every placeable object) and the whole
    demonstration shifted by ``shift``."""
    (episode,) = collect_expert_episodes(task, robot, 1)
    d = np.asarray(shift, dtype=np.float32)
    placeable = [o.name for o in task_spec(task).objects if o.kind != "slide"]
    moved = _shifted(episode, d, {name: [*d.tolist(), 0.0] for name in placeable})
    return replay_all([episode, moved])


def collect_and_replay_lift(robot: str) -> dict:
    """One Lift expert episode; then replays of it as is, shifted as a whole with a matching placement,
    and with the cube moved but the actions not."""
    (episode,) = collect_expert_episodes("Lift", robot, 1)
    shift = np.array([0.03, -0.02, 0.0], dtype=np.float32)
    moved = _shifted(episode, shift, {"cube": [*shift.tolist(), 0.0]})
    stale = _shifted(episode, np.zeros(3, dtype=np.float32), {"cube": [0.0, 0.09, 0.0]})
    results: list[ReplayResult] = replay_all([episode, moved, stale])
    return {"episode": episode, "results": results}


def _shifted(episode: Episode, shift: np.ndarray, placement: dict) -> Episode:
    """A copy of ``episode`` with its wrist cloud and actions moved by ``shift``, and ``placement``."""

    def move(cloud: np.ndarray) -> np.ndarray:
        out = cloud.copy()
        out[..., :3] += shift
        return out

    action = episode.action.copy()
    action[:, :3] += shift
    meta = episode.meta.model_copy(
        update={"placement": placement, "episode_id": episode.meta.episode_id + "-m"}
    )
    return dataclasses.replace(episode, meta=meta, point_cloud=move(episode.point_cloud), action=action)


def generate_and_replay(task: str, robot: str, placement: dict[str, list[float]]) -> list[ReplayResult]:
    """One expert demo of ``task``, its generated copies for ``placement`` (VAO off, on), replayed."""
    import tempfile
    from pathlib import Path

    from tasks.sim import generate_from

    (source,) = collect_expert_episodes(task, robot, 1, seed=0, points=512)
    with tempfile.TemporaryDirectory() as d:
        generated = generate_from([source], Path(d), [placement], vaos=("off", "on"))
    return replay_all(generated, {source.meta.episode_id: source})
