"""Generation specs (DESIGN.md §5) for simulated expert demos, annotated from their privileged state.

What a user annotates by hand on a handheld demo — the manipulated object's box at rest, and the
stages — is read here from a simulated episode's ``extras["object_poses"]``, its gripper events and the
end-effector's distance to the objects, so generated demos can be replayed against the simulator
(``umigen.sim.replay``). Specs use ``rest: static`` (the wrist-camera case) and absolute actions. A
task's record (``umigen.sim.spec.TaskSpec.generation``) names the object its placements move, their
range and the function below that annotates its episodes.

- **Lift**: approach (motion), then one skill on the cube to the end.
- **PickPlaceCan**: approach (motion); grasp and lift (skill on the can, which the wrist camera often
  sees only during the approach, not at frame 0); carry (motion, replanned); lower, release and retreat
  (skill on the bin, the target, which is never moved: so the can is still set down in its compartment).
"""

from __future__ import annotations

from typing import Any, TypeVar

import numpy as np

from schemas.episode import Episode
from umigen.segmentation.auto import approach_start, gripper_events
from umigen.sim.experts.can import CARRY_Z
from umigen.sim.spec import DEPTH_RANGE_M, SPECS, Generation, generated_tasks, resolve

VAO_VARIANTS: dict[str, dict[str, Any] | None] = {
    "off": None,
    "on": {},
    "zbuffer": {"occlusion": "zbuffer"},
    "fused": {"occlusion": "zbuffer", "fill": "fused"},
}
"""The VAO settings compared on simulated demos: off, on (the paper's crop), + z-buffer, + fused fill."""
REPLAY_EXTRAS = ("object_poses", "joint_pos")
"""Extras of a source episode its generated episodes carry, to rebuild the scene for a replay."""
LIFT_APPROACH_M = 0.08
CAN_APPROACH_M = 0.11  # the can expert waits 10 cm above the can before descending
CARRY_BAND_M = 0.02  # within this of CARRY_Z the end-effector is carrying
T = TypeVar("T")


def random_placements(task: str, n: int, seed: int = 0) -> list[dict[str, list[float]]]:
    """``n`` placements moving ``task``'s object by uniform x, y offsets within its range."""
    recipe = _recipe(task)
    offsets = np.random.default_rng(seed).uniform(-recipe.reach_m, recipe.reach_m, (n, 2))
    return [{recipe.placed: [float(x), float(y), 0.0]} for x, y in offsets]


def generation_spec(
    episode: Episode, dataset: str, placements: list[dict[str, list[float]]], vao: str
) -> dict[str, Any]:
    """A spec (as YAML-ready data) generating ``placements`` from ``episode``, stored in ``dataset``, with
    the VAO settings ``VAO_VARIANTS[vao]``; its name is ``<task>-vao-<vao>``."""
    recipe = _recipe(episode.meta.task)
    if vao not in VAO_VARIANTS:
        raise ValueError(f"unknown VAO variant {vao!r}; known: {sorted(VAO_VARIANTS)}")
    objects, stages = resolve(recipe.parts)(episode)
    options = VAO_VARIANTS[vao]
    return {
        "name": f"{episode.meta.task.lower()}-vao-{vao}",
        "source": {"uri": dataset, "format": "lance", "episodes": [episode.meta.episode_id]},
        "state": {"position": [0, 3], "rotation6d": [3, 9]},
        "action": {"position": [0, 3], "rotation6d": [3, 9], "kind": "absolute"},
        "rest": "static",
        "replan": "blend",  # the expert's pace, which the arm's controller follows
        "objects": objects,
        "stages": stages,
        "placements": placements,
        "points": episode.num_points,
        "vao": {
            "enabled": options is not None,
            "intrinsics": _stored(episode, "intrinsics", episode.meta.intrinsics).model_dump(),
            "camera": {
                "mount": "wrist",
                "T_ee_cam": _stored(episode, "T_ee_cam", episode.meta.T_ee_cam).matrix,
            },
            "depth_range_m": list(DEPTH_RANGE_M),  # the range replays are scored with
            **(options or {}),
        },
    }


def vao_variant(episode: Episode) -> str:
    """The VAO variant a generated episode was made with (its spec name's suffix)."""
    return episode.meta.episode_id.split("-vao-")[1].split("-")[0]


def lift_parts(episode: Episode) -> tuple[list[dict], list[dict]]:
    """Lift's objects and stages: approach, then a skill on the cube."""
    cube = episode.extras["object_poses"][0, 0, :3]
    close, _ = gripper_events(_stored(episode, "gripper", episode.gripper))
    # from below the table's crop: the cube settles ~1 cm after frame 0, and its sides must stay inside
    box = _box(cube, (-0.035, -0.035, -0.04), (0.035, 0.035, 0.04))
    stages = [
        {"kind": "motion", "until": _approach_start(episode, cube, close, LIFT_APPROACH_M)},
        {"kind": "skill", "object": "cube"},
    ]
    return [{"name": "cube", "role": "manipulated", "bbox": box}], stages


def can_parts(episode: Episode) -> tuple[list[dict], list[dict]]:
    """PickPlaceCan's objects and stages: approach, skill on the can, carry, skill on the bin."""
    can, bin_ = episode.extras["object_poses"][0, 0, :3], episode.extras["object_poses"][0, 1, :3]
    close, release = gripper_events(_stored(episode, "gripper", episode.gripper))
    if release is None:
        raise ValueError(f"episode {episode.meta.episode_id}: the gripper never reopens")
    z = _stored(episode, "ee_pose", episode.ee_pose)[:, 2]
    lifted = close + int(np.flatnonzero(z[close:] >= CARRY_Z - CARRY_BAND_M)[0])
    lowering = int(np.flatnonzero(z[:release] >= CARRY_Z - CARRY_BAND_M)[-1]) + 1
    objects = [
        {"name": "can", "role": "manipulated", "bbox": _box(can, (-0.04, -0.04, -0.04), (0.04, 0.04, 0.07))},
        {"name": "bin", "role": "target", "bbox": _box(bin_, (-0.2, -0.25, 0.0), (0.2, 0.25, 0.1))},
    ]
    stages = [
        {"kind": "motion", "until": _approach_start(episode, can, close, CAN_APPROACH_M)},
        {"kind": "skill", "object": "can", "until": lifted},
        {"kind": "motion", "until": lowering},
        {"kind": "skill", "object": "bin"},
    ]
    return objects, stages


def _recipe(task: str) -> Generation:
    spec = SPECS.get(task)
    if spec is None or spec.generation is None:
        raise ValueError(f"no generation spec for sim task {task!r}; known: {sorted(generated_tasks())}")
    return spec.generation


def _box(centre: np.ndarray, lo: tuple[float, ...], hi: tuple[float, ...]) -> list[list[float]]:
    return [(centre + lo).tolist(), (centre + hi).tolist()]


def _approach_start(episode: Episode, xyz: np.ndarray, before: int, radius: float) -> int:
    """The first frame of the end-effector's last stretch within ``radius`` of ``xyz`` up to ``before``."""
    ee_xyz = _stored(episode, "ee_pose", episode.ee_pose)[:, :3]
    return approach_start(np.linalg.norm(ee_xyz - xyz, axis=1), before, radius)


def _stored(episode: Episode, field: str, value: T | None) -> T:
    """``value``, the episode's ``field``: every sim-collected episode stores it; one without is refused."""
    if value is None:
        raise ValueError(f"episode {episode.meta.episode_id}: no {field} (a sim-collected episode has one)")
    return value
