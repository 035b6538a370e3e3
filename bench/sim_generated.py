"""Generated demonstrations in simulation: replay success and observation fidelity, VAO on vs off.

For Lift and PickPlaceCan: collects scripted-expert episodes (wrist camera), generates new ones with the
manipulated object moved (``rest: static``, the wrist-camera case; specs annotated from the privileged
state by ``umigen.sim.generation_specs``), replays each generated episode's actions with the object
placed as its placement says, and compares the generated wrist cloud with the one the simulator renders
there: symmetric mean nearest-neighbour distance and the share of generated points the camera could
not see.

Run: ``MUJOCO_GL=egl .venv/bin/python bench/sim_generated.py [--tasks Lift PickPlaceCan]
[--robot Panda] [--sources 2] [--placements 4]``.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from sim import replay_report

from tasks.sim import generate_from
from umigen.sim import collect_expert_episodes
from umigen.sim.generation_specs import PLACED, random_placements


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tasks", nargs="+", default=list(PLACED), choices=list(PLACED))
    parser.add_argument("--robot", default="Panda")
    parser.add_argument("--sources", type=int, default=2)
    parser.add_argument("--placements", type=int, default=4)
    parser.add_argument("--workers", type=int, default=2)
    args = parser.parse_args()
    sources, generated = [], []
    with tempfile.TemporaryDirectory() as d:
        for task in args.tasks:
            src = collect_expert_episodes(task, args.robot, args.sources, seed=0, points=512)
            placements = random_placements(task, args.placements)
            generated += generate_from(src, Path(d) / task, placements)
            sources += src
            print(
                f"{task} on {args.robot}: {len(src)} sources × {len(placements)} placements, VAO off and on"
            )
        replay_report(generated, {s.meta.episode_id: s for s in sources}, workers=args.workers)


if __name__ == "__main__":
    main()
