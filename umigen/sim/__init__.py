"""The simulation benchmark: five robosuite tasks × four arms, seen through point clouds.

Tasks ``Lift``, ``Stack``, ``PickPlaceCan``, ``NutAssemblySquare`` (robosuite 1.5) and ``CloseDrawer``
(ours); arms ``Panda``, ``UR5e``, ``Kinova3``, ``IIWA``, all with the Panda gripper, driven by absolute
10-D actions (ee xyz + rot6d + gripper) in the ``base`` frame (= robosuite's world frame).

- ``SimEnv``: one environment (at most one with cameras per process); ``SimObservation`` its output
- ``collect_expert_episodes``: scripted-expert source demonstrations as ``schemas.Episode``
- ``expert_successes``: expert success per attempt (no rendering)
- ``replay_episode`` / ``replay_all``: replay validation with per-frame observation fidelity

Importing this package does not import robosuite or MuJoCo; building an environment does (and sets
``MUJOCO_GL=egl`` unless already set). With ``$UMIGEN_ROBOSUITE_LOG_LEVEL`` set (e.g. ``ERROR``, as the
``umigen`` command sets it unless ``--verbose``), robosuite's log records below that level are dropped,
in this process and in the processes it spawns (they import this package too).
"""

import logging
import os

from umigen.sim.collect import collect_expert_episodes, expert_successes
from umigen.sim.replay import ReplayResult, replay_all, replay_episode
from umigen.sim.sim_env import PrivilegedState, SimEnv, SimObservation
from umigen.sim.spec import ROBOTS, TASKS

ROBOSUITE_LOG_ENV = "UMIGEN_ROBOSUITE_LOG_LEVEL"
if os.environ.get(ROBOSUITE_LOG_ENV):
    _least = logging.getLevelName(os.environ[ROBOSUITE_LOG_ENV].upper())
    # a filter, not a level: robosuite sets its logger's level when it is imported
    logging.getLogger("robosuite_logs").addFilter(lambda record: record.levelno >= _least)

__all__ = [
    "ROBOTS",
    "TASKS",
    "PrivilegedState",
    "ReplayResult",
    "SimEnv",
    "SimObservation",
    "collect_expert_episodes",
    "expert_successes",
    "replay_all",
    "replay_episode",
]
