"""``CloseDrawer``: a cabinet on the table with one drawer on a slide joint, open at the start.

robosuite has no drawer, so the cabinet is ours (``umigen.sim.cabinet``): a static body (no free joint),
placed by editing ``model.body_pos`` / ``body_quat`` as robosuite's ``Door`` does, facing the robot
(the drawer opens along the cabinet's ``-x``) within ±0.3 rad. Success: opening below ``CLOSED_M``.

This module imports robosuite: load it lazily.
"""

from __future__ import annotations

import tempfile
from pathlib import Path
from typing import Any

import numpy as np
from robosuite.environments.manipulation.manipulation_env import ManipulationEnv
from robosuite.models.arenas import TableArena
from robosuite.models.objects import MujocoXMLObject
from robosuite.models.tasks import ManipulationTask
from robosuite.utils.placement_samplers import UniformRandomSampler

from umigen.sim.cabinet import CLOSED_M, OPEN_RANGE_M, cabinet_xml


class CabinetObject(MujocoXMLObject):
    """The cabinet as a robosuite object named ``name``: bodies ``{name}_main``, ``{name}_drawer``, joint
    ``{name}_slide``."""

    def __init__(self, name: str = "cabinet") -> None:
        with tempfile.TemporaryDirectory() as tmp:
            path = Path(tmp) / "cabinet.xml"
            path.write_text(cabinet_xml())
            super().__init__(
                # joints=None: no free joint, the cabinet stands fixed (robosuite's untyped source
                # lets pyright infer str from the default)
                str(path),
                name=name,
                joints=None,  # pyright: ignore[reportArgumentType]
                obj_type="all",
                duplicate_collision_geoms=True,
            )
        self.slide_joint = self.naming_prefix + "slide"
        self.drawer_body = self.naming_prefix + "drawer"


class CloseDrawer(ManipulationEnv):
    """Push an open drawer shut. Accepts robosuite's usual ``ManipulationEnv`` keyword arguments."""

    sim: Any  # robosuite's MjSim: its model and data reach MuJoCo's through a metaclass pyright cannot follow

    def __init__(self, robots, use_object_obs: bool = False, **kwargs) -> None:
        self.use_object_obs = use_object_obs  # accepted like robosuite's tasks; no object observables here
        self.table_full_size = (0.8, 0.8, 0.05)
        self.table_offset = np.array((0.0, 0.0, 0.8))
        self.placement_initializer = None
        super().__init__(robots=robots, **kwargs)

    def reward(self, action=None) -> float:
        """Sparse: 1 when the drawer is closed."""
        return float(self._check_success())

    def _load_model(self) -> None:
        super()._load_model()
        robot_model = self.robots[0].robot_model
        robot_model.set_base_xpos(robot_model.base_xpos_offset["table"](self.table_full_size[0]))
        arena = TableArena(table_full_size=self.table_full_size, table_offset=self.table_offset)
        arena.set_origin([0, 0, 0])
        self.cabinet = CabinetObject("cabinet")
        # at yaw 0 the drawer (local -x) faces the robot, which stands at -x; jitter the yaw by +-0.3 rad
        self.placement_initializer = UniformRandomSampler(
            name="CabinetSampler",
            mujoco_objects=self.cabinet,
            x_range=[0.17, 0.22],  # nearer, the IIWA's elbow hits its limit reaching the open handle
            y_range=[-0.08, 0.08],
            rotation=(-0.3, 0.3),
            rotation_axis="z",
            ensure_object_boundary_in_range=False,
            ensure_valid_placement=False,
            reference_pos=self.table_offset,
            z_offset=0.0,
            rng=self.rng,
        )
        self.model = ManipulationTask(
            mujoco_arena=arena,
            mujoco_robots=[robot.robot_model for robot in self.robots],
            mujoco_objects=self.cabinet,
        )

    def _setup_references(self) -> None:
        super()._setup_references()
        self.cabinet_body_id = self.sim.model.body_name2id(self.cabinet.root_body)
        self.slide_qpos_addr = self.sim.model.get_joint_qpos_addr(self.cabinet.slide_joint)

    def _reset_internal(self) -> None:
        super()._reset_internal()
        if self.deterministic_reset:
            return
        sampler = self.placement_initializer
        assert sampler is not None, "_load_model makes the sampler"
        pos, quat, _ = sampler.sample()[self.cabinet.name]
        self.sim.model.body_pos[self.cabinet_body_id] = pos
        self.sim.model.body_quat[self.cabinet_body_id] = quat
        # the placement's generator, not the env's: the opening is part of the scene, not of the arm
        self.sim.data.qpos[self.slide_qpos_addr] = sampler.rng.uniform(*OPEN_RANGE_M)

    def drawer_opening(self) -> float:
        """The slide joint's position: metres the drawer stands open."""
        return float(self.sim.data.qpos[self.slide_qpos_addr])

    def _check_success(self) -> bool:
        return self.drawer_opening() < CLOSED_M
