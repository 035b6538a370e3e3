"""Replay validation: execute an episode's actions in simulation and measure how true its clouds are.

The scene is rebuilt from the *source* episode (a generated episode's origin, or the episode itself): its
frame-0 object poses (``extras["object_poses"]``) with the episode's ``meta.placement`` applied (see
``umigen.sim.scene``), and its frame-0 arm joints (``extras["joint_pos"]``). The task and arm come from
``meta.task`` and ``meta.embodiment``. Actions are the benchmark's absolute 10-D actions.

At every frame t, before action t, the replayed wrist view is rendered and compared with the episode's
cloud ``point_cloud[t]`` (base frame): ``nn_distance_m[t]`` (symmetric mean nearest-neighbour distance
to the rendered, equally sampled cloud) and ``unseen_share[t]`` (share of the episode's points the
replayed camera could not see; see ``umigen.sim.fidelity``). A replay is close to but not bit-exact
(the scene is rebuilt from float32 poses), so ``nn_distance_m`` has a floor of about 0.1–4 mm
(larger for wider views, e.g. PickPlaceCan's bins) even for an episode replayed as recorded, where the
same rendering gives the same farthest-point sample. Two independent samplings of the same surface
differ by more: ``resampled_nn_m[t]`` is the distance between the rendered cloud and another
farthest-point sample of the same rendered view (started elsewhere), the floor of any cloud made from
other views, as a generated one is.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from schemas.episode import Episode
from umigen.geometry import farthest_point_indices
from umigen.sim.cameras import CameraFrame, frame_points
from umigen.sim.fidelity import symmetric_nn_distance, unseen_share
from umigen.sim.parallel import run_jobs
from umigen.sim.scene import apply_placement, poses_from_array
from umigen.sim.sim_env import SimEnv
from umigen.sim.spec import DEPTH_RANGE_M, TaskSpec, task_spec


@dataclass(frozen=True)
class ReplayResult:
    """Outcome of one replay: ``success`` (the task held at some step) and, when measured, per-frame
    ``nn_distance_m`` (T,) and ``unseen_share`` (T,) float64 (NaN where a cloud was empty)."""

    episode_id: str
    success: bool
    nn_distance_m: np.ndarray | None = None
    unseen_share: np.ndarray | None = None
    resampled_nn_m: np.ndarray | None = None


def _scene_source(episode: Episode, source: Episode | None) -> Episode:
    origin = source if source is not None else episode
    if "object_poses" not in origin.extras:
        raise ValueError(f"episode {origin.meta.episode_id} has no extras['object_poses'] to rebuild from")
    return origin


def replay_episode(
    env: SimEnv, episode: Episode, source: Episode | None = None, *, fidelity: bool = True
) -> ReplayResult:
    """Replay ``episode`` in ``env`` (its task and arm; with ``fidelity``, its views include "wrist")."""
    if (env.task, env.robot) != (episode.meta.task, episode.meta.embodiment):
        raise ValueError(
            f"episode {episode.meta.episode_id} is {episode.meta.task}/{episode.meta.embodiment}, "
            f"the env {env.task}/{env.robot}"
        )
    if fidelity and "wrist" not in env.views:
        raise ValueError("measuring fidelity needs an env rendering the 'wrist' view")
    origin = _scene_source(episode, source)
    spec = task_spec(env.task)
    poses = apply_placement(
        poses_from_array(origin.extras["object_poses"][0], spec), episode.meta.placement, spec
    )
    env.reset(seed=0)
    if "joint_pos" in origin.extras:
        env.set_joint_positions(origin.extras["joint_pos"][0].astype(np.float64))
    obs = env.place(poses)
    T = episode.length
    nn, unseen, resampled = np.full(T, np.nan), np.full(T, np.nan), np.full(T, np.nan)
    success = False
    for t in range(T):
        if fidelity:
            generated = episode.point_cloud[t, : episode.point_count[t], :3]
            frame = env.frames["wrist"]
            assert obs.wrist_cloud is not None, "the env renders the wrist view (checked above)"
            rendered = obs.wrist_cloud[: obs.wrist_count, :3]
            nn[t] = symmetric_nn_distance(generated, rendered)
            unseen[t] = unseen_share(
                generated, frame.T_base_cam, frame.intrinsics, DEPTH_RANGE_M, frame.depth_m
            )
            resampled[t] = symmetric_nn_distance(resample(frame, spec, len(rendered)), rendered)
        obs, solved = env.step(episode.action[t])
        success |= solved
    return ReplayResult(
        episode_id=episode.meta.episode_id,
        success=success,
        nn_distance_m=nn if fidelity else None,
        unseen_share=unseen if fidelity else None,
        resampled_nn_m=resampled if fidelity else None,
    )


def resample(frame: CameraFrame, spec: TaskSpec, n: int) -> np.ndarray:
    """(n, 3) another farthest-point sample of the rendered view ``frame``, from another first sample
    than the observation's."""
    points, _ = frame_points(frame, spec.workspace_array())
    return points[farthest_point_indices(points[:, :3], n, start=len(points) // 2), :3]


def replay_all(
    episodes: list[Episode],
    sources: dict[str, Episode] | None = None,
    *,
    fidelity: bool = True,
    camera_size: int = 84,
) -> list[ReplayResult]:
    """Replay episodes of ONE task × arm in this process (one env for all; opens this process's one
    rendering environment when ``fidelity``; the rendered clouds have as many points as the episodes').
    ``sources`` maps ``lineage.source_episode_id`` to the source episode; an episode without one
    rebuilds its scene from its own extras."""
    if not episodes:
        return []
    pairs = {(e.meta.task, e.meta.embodiment) for e in episodes}
    if len(pairs) != 1:
        raise ValueError(f"replay_all takes one task × arm at a time, got {sorted(pairs)}")
    ((task, robot),) = pairs
    views = ("wrist",) if fidelity else ()
    sources = sources or {}
    points = episodes[0].num_points
    with SimEnv(task, robot, points=points, camera_size=camera_size, views=views) as env:
        return [
            replay_episode(env, e, sources.get(e.meta.lineage.source_episode_id or ""), fidelity=fidelity)
            for e in episodes
        ]


def replay_parallel(
    episodes: list[Episode],
    sources: dict[str, Episode] | None = None,
    *,
    fidelity: bool = True,
    workers: int = 2,
    chunk: int = 10,
) -> list[ReplayResult]:
    """Replay episodes of any tasks and arms in ``workers`` spawned processes (one env per process,
    ``chunk`` episodes per process); results in ``episodes`` order."""
    sources = sources or {}
    groups: dict[tuple[str, str], list[int]] = {}
    for i, e in enumerate(episodes):
        groups.setdefault((e.meta.task, e.meta.embodiment), []).append(i)
    batches = [idx[k : k + chunk] for idx in groups.values() for k in range(0, len(idx), chunk)]
    jobs = []
    for batch in batches:
        eps = [episodes[i] for i in batch]
        needed = {e.meta.lineage.source_episode_id for e in eps}
        jobs.append((eps, {k: source for k, source in sources.items() if k in needed}))
    outputs = run_jobs(functools.partial(replay_all, fidelity=fidelity), jobs, workers)
    placed: dict[int, ReplayResult] = {}
    for batch, out in zip(batches, outputs, strict=True):
        placed.update(zip(batch, out, strict=True))
    return [placed[i] for i in range(len(episodes))]
