"""``umigen deploy``: a checkpoint on a real arm (``ur_rtde``) or in the simulator (``umigen.robot``)."""

from __future__ import annotations

import contextlib
import dataclasses
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import TYPE_CHECKING

from schemas.errors import InputError
from schemas.robot import RobotBase, RobotLimits
from tasks.optional import require

if TYPE_CHECKING:
    from umigen.robot.deploy import DeployResult

UR_ROBOTS = ("ur3", "ur3e", "ur5", "ur5e", "ur10", "ur10e", "ur16e", "ur20")
ROBOTS = (*UR_ROBOTS, "sim")
UR_RATE_HZ = 10.0
UR_STEPS = 300


@dataclasses.dataclass(frozen=True)
class DeployRequest:
    """What ``umigen deploy`` was asked (see its options)."""

    checkpoint: Path
    robot: str
    workspace_m: tuple[tuple[float, float, float], tuple[float, float, float]] | None = None
    max_speed_m_s: float = 0.25
    max_rotation_deg_s: float = 90.0
    rate_hz: float | None = None
    steps: int | None = None
    dry_run: bool = False
    seed: int = 0
    host: str | None = None
    calibration: Path | None = None
    gripper_pin: int | None = None
    gripper_closed_below_m: float | None = None
    base_pose: Path | None = None
    camera_bag: Path | None = None
    sim_task: str = "Lift"
    sim_arm: str = "Panda"


def check_request(request: DeployRequest) -> None:
    """One line for what is missing or wrong, before anything connects."""
    if request.robot not in ROBOTS:
        raise InputError(
            "<command line>", "--robot", f"expected one of {', '.join(ROBOTS)}, got {request.robot!r}"
        )
    if request.robot == "sim":
        return
    for flag, value in (
        ("--host", request.host),
        ("--calibration", request.calibration),
        ("--workspace", request.workspace_m),
    ):
        if value is None:
            raise InputError("<command line>", flag, f"required with --robot {request.robot}")


@contextlib.contextmanager
def _camera_source(bag: Path | None) -> Iterator:
    from umigen.io.realsense_record import live_source, playback_source

    if bag is None:
        yield live_source()
    else:
        with playback_source(bag) as source:
            yield source


def limits_of(request: DeployRequest, default_box, default_rate_hz: float) -> RobotLimits:
    """The limits asked for, the workspace and rate defaulting to ``default_box`` / ``default_rate_hz``."""
    return RobotLimits(
        workspace_m=request.workspace_m or default_box,
        max_speed_m_s=request.max_speed_m_s,
        max_rotation_deg_s=request.max_rotation_deg_s,
        control_hz=request.rate_hz or default_rate_hz,
    )


def run_deploy(request: DeployRequest, report: Callable) -> DeployResult:
    """Load the checkpoint, build the backend, run; returns ``umigen.robot.deploy.DeployResult``."""
    check_request(request)
    policy = require("umigen.policy.checkpoint", "load_policy", "policy")(request.checkpoint)
    run = _in_simulation if request.robot == "sim" else _on_the_arm
    return run(request, policy, report)


def _in_simulation(request: DeployRequest, policy, report: Callable) -> DeployResult:
    spec = require("umigen.sim.spec", "task_spec", "sim")(request.sim_task)
    limits = limits_of(request, spec.workspace, require("umigen.sim.spec", "CONTROL_FREQ_HZ", "sim"))
    points = require("umigen.policy.rollout", "observed_points", "policy")(policy.config)
    backend = require("umigen.robot.sim_backend", "SimBackend", "sim")(
        request.sim_task, request.sim_arm, points=points
    )
    deploy = require("umigen.robot.deploy", "deploy", "policy")
    return deploy(policy, backend, limits, horizon=request.steps or spec.horizon, seed=request.seed,
                  dry_run=request.dry_run, report=report)  # fmt: skip


def _on_the_arm(request: DeployRequest, policy, report: Callable) -> DeployResult:
    from umigen.calibration.apply import IngestOptions
    from umigen.io.session_folder import read_calibration
    from umigen.io.yaml_model import read_yaml_model
    from umigen.policy.rollout import observed_points
    from umigen.robot.deploy import deploy
    from umigen.robot.ur_rtde_backend import GripperOutput, URBackend
    from umigen.robot.wrist_camera import WristCamera

    if request.host is None or request.calibration is None:
        raise InputError("<command line>", "--host/--calibration", f"required with --robot {request.robot}")
    calibration = read_calibration(request.calibration)
    limits = limits_of(request, None, UR_RATE_HZ)
    T_base_robot = (
        read_yaml_model(request.base_pose, RobotBase, "robot base").T_base_robot.as_array()
        if request.base_pose
        else None
    )
    gripper = (
        GripperOutput(request.gripper_pin, request.gripper_closed_below_m)
        if request.gripper_pin is not None
        else None
    )
    with _camera_source(request.camera_bag) as source:
        camera = WristCamera(source, calibration, IngestOptions(points=observed_points(policy.config)))
        backend = URBackend(request.host, camera, limits, T_base_robot=T_base_robot, gripper=gripper)
        return deploy(policy, backend, limits, horizon=request.steps or UR_STEPS, seed=request.seed,
                      dry_run=request.dry_run, report=report)  # fmt: skip
