"""Generated demonstrations in simulation: replay success and observation fidelity, VAO on vs off.

Collects scripted-expert Lift episodes (wrist camera), generates new ones with the cube moved
(``rest: static``, the wrist-camera case), replays each generated episode's actions with the cube placed
as its placement says, and compares the generated wrist cloud with the one the simulator renders there:
symmetric mean nearest-neighbour distance and the share of generated points the camera could not see.

Run: ``MUJOCO_GL=egl .venv/bin/python bench/sim_generated.py [--sources 2] [--placements 4]``.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

import numpy as np
import yaml

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from sim import replay_report

from storage import materialise
from umigen.generation import load_job
from umigen.segmentation.auto import gripper_events
from umigen.sim import collect_expert_episodes

KEEP_EXTRAS = ("object_poses", "joint_pos")


def lift_spec(ep, dataset: str, placements: list[dict], vao: bool) -> dict:
    """A hand-given spec for one Lift source: approach (motion), then a skill on the cube to the end."""
    cube = ep.extras["object_poses"][0, 0, :3]
    close, _ = gripper_events(ep.gripper)
    dist = np.linalg.norm(ep.ee_pose[:, :3] - cube, axis=1)
    start = int(np.flatnonzero(dist[:close] > 0.08)[-1]) + 1
    lo, hi = cube + [-0.035, -0.035, -0.015], cube + [0.035, 0.035, 0.04]
    return {
        "name": f"vao{int(vao)}",
        "source": {"uri": dataset, "format": "lance", "episodes": [ep.meta.episode_id]},
        "state": {"position": [0, 3], "rotation6d": [3, 9]},
        "action": {"position": [0, 3], "rotation6d": [3, 9], "kind": "absolute"},
        "rest": "static",
        "objects": [{"name": "cube", "role": "manipulated", "bbox": [lo.tolist(), hi.tolist()]}],
        "stages": [{"kind": "motion", "until": start}, {"kind": "skill", "object": "cube"}],
        "placements": placements,
        "points": ep.num_points,
        "vao": {
            "enabled": vao,
            "intrinsics": ep.meta.intrinsics.model_dump(),
            "camera": {"mount": "wrist", "T_ee_cam": ep.meta.T_ee_cam.matrix},
            "depth_range_m": [0.01, 2.0],
        },
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robot", default="Panda")
    parser.add_argument("--sources", type=int, default=2)
    parser.add_argument("--placements", type=int, default=4)
    parser.add_argument("--workers", type=int, default=2)
    args = parser.parse_args()
    rng = np.random.default_rng(0)
    placements = [
        {"cube": [float(x), float(y), 0.0]} for x, y in rng.uniform(-0.05, 0.05, (args.placements, 2))
    ]
    sources = collect_expert_episodes("Lift", args.robot, args.sources, seed=0, points=512)
    generated = []
    with tempfile.TemporaryDirectory() as d:
        materialise(d, sources)
        for src in sources:
            for vao in (False, True):
                path = Path(d) / f"{src.meta.episode_id}-{int(vao)}.yaml"
                path.write_text(yaml.safe_dump(lift_spec(src, d, placements, vao)))
                for e in load_job(path).generate(0):
                    e.extras.update({k: v for k, v in src.extras.items() if k in KEEP_EXTRAS})
                    generated.append(e)
    print(f"Lift on {args.robot}: {len(sources)} sources × {len(placements)} placements, VAO off and on")
    replay_report(generated, {s.meta.episode_id: s for s in sources}, workers=args.workers)


if __name__ == "__main__":
    main()
