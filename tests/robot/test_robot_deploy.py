"""``umigen deploy``'s robot interface: limits, the ur_rtde backend against a stand-in RTDE interface (the
fixture bag played back as its wrist camera), dry runs, and the deploy loop in the simulator."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from schemas.calibration import Calibration
from schemas.robot import RobotLimits
from schemas.transform import Transform
from tests.policy.support import tiny_train
from tests.policy.toy import write_toy_dataset
from tests.robot.fake_rtde import FakeArm
from umigen.calibration.apply import IngestOptions
from umigen.io.realsense_record import playback_source
from umigen.policy import train
from umigen.policy.checkpoint import load_policy
from umigen.robot.deploy import deploy
from umigen.robot.safety import SafetyError, limit_target
from umigen.robot.ur_rtde_backend import ConnectionLostError, GripperOutput, URBackend, pose_to_matrix
from umigen.robot.wrist_camera import WristCamera

BAG = Path(__file__).resolve().parents[1] / "fixtures" / "realsense" / "session.bag"
BOX = ((0.3, -0.2, 0.2), (0.6, 0.2, 0.4))  # the toy policy reaches down to z = 0.05: it will leave it
LIMITS = RobotLimits(workspace_m=BOX, max_speed_m_s=0.2, max_rotation_deg_s=45.0, control_hz=10.0)
START = [0.45, 0.0, 0.25, np.pi, 0.0, 0.0]  # TCP pointing down in the middle of the box


def pose(xyz, R=None) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = np.eye(3) if R is None else R, xyz
    return T


# --- limits ---------------------------------------------------------------------------------------------


def test_a_target_outside_the_workspace_is_brought_inside_and_slowed():
    current = pose([0.45, 0.0, 0.25])
    out = limit_target(pose([2.0, 0.0, 0.25]), current, LIMITS)
    assert out.clipped and out.slowed
    np.testing.assert_allclose(out.T_base_ee[:3, 3], [0.47, 0.0, 0.25])  # 0.2 m/s for 0.1 s
    near = limit_target(pose([0.455, 0.01, 0.25]), current, LIMITS)
    assert not near.clipped and not near.slowed and np.allclose(near.T_base_ee, pose([0.455, 0.01, 0.25]))


def test_a_turn_is_limited_to_the_rotation_speed():
    from scipy.spatial.transform import Rotation

    out = limit_target(
        pose([0.45, 0, 0.25], Rotation.from_euler("z", 90, degrees=True).as_matrix()),
        pose([0.45, 0, 0.25]),
        LIMITS,
    )
    assert out.slowed and Rotation.from_matrix(out.T_base_ee[:3, :3]).magnitude() == pytest.approx(
        np.radians(4.5)
    )


def test_an_arm_outside_the_workspace_is_not_driven():
    with pytest.raises(SafetyError, match="outside the workspace"):
        limit_target(pose([0.45, 0.0, 0.25]), pose([0.9, 0.0, 0.25]), LIMITS)


# --- the ur_rtde backend against a stand-in interface ------------------------------------------------------


@pytest.fixture(scope="module")
def checkpoint(tmp_path_factory) -> Path:
    """A tiny DP3 trained on the toy task: its targets pay no heed to this arm's workspace."""
    uri = write_toy_dataset(tmp_path_factory.mktemp("toy") / "dataset")
    return train(tiny_train(uri, tmp_path_factory.mktemp("run")))


@pytest.fixture(scope="module")
def policy(checkpoint):
    return load_policy(checkpoint)


CALIBRATION = Calibration(
    T_tracker_cam=Transform.from_array(pose([0.0, 0.05, -0.1])),
    T_base_odom=Transform.identity(),
    T_tracker_ee=Transform.identity(),
)


def run_ur(policy, arm: FakeArm, horizon: int = 12, **kw):
    with playback_source(BAG) as source:
        camera = WristCamera(source, CALIBRATION, IngestOptions(points=256))
        backend = URBackend(
            "192.0.2.1", camera, LIMITS, gripper=GripperOutput(pin=0), interfaces=arm.interfaces()
        )
        return deploy(policy, backend, LIMITS, horizon=horizon, **kw), camera


def test_ur_rtde_gets_only_targets_inside_the_workspace_at_the_control_rate(policy):
    arm = FakeArm(tcp_pose=list(START))
    result, _ = run_ur(policy, arm)
    targets = arm.targets_xyz()
    assert len(targets) == result.steps == 12 and result.clipped > 0  # the policy aimed outside
    lo, hi = np.array(BOX)
    assert np.all(targets >= lo - 1e-12) and np.all(targets <= hi + 1e-12)
    steps = np.linalg.norm(np.diff(np.vstack([START[:3], targets]), axis=0), axis=1)
    assert np.all(steps <= LIMITS.max_speed_m_s * LIMITS.period_s + 1e-9)
    assert arm.calls[0] == "control 192.0.2.1 10 Hz" and arm.calls.count("waitPeriod") == 12
    assert len(arm.digital_out) == 12 and arm.calls[-4:] == [
        "stopScript",
        "disconnect control",
        "disconnect receive",
        "disconnect io",
    ]


def test_ur_rtde_stops_on_a_lost_connection(policy):
    arm = FakeArm(tcp_pose=list(START), lose_after=5)
    with pytest.raises(ConnectionLostError, match="servoL failed: RTDE connection lost"):
        run_ur(policy, arm)
    assert len(arm.servo_targets) == 5  # nothing after the loss
    assert arm.calls.index("servoStop") > arm.calls.index("servoL") and "stopScript" in arm.calls


def test_a_dry_run_moves_nothing_and_reports_every_target(policy):
    arm = FakeArm(tcp_pose=list(START))
    reported = []
    result, _ = run_ur(policy, arm, horizon=8, dry_run=True, report=reported.append)
    assert arm.servo_targets == [] and arm.digital_out == [] and result.steps == 8
    assert [s.index for s in reported] == list(range(8))
    np.testing.assert_allclose(pose_to_matrix(arm.tcp_pose), pose_to_matrix(START))


def test_the_wrist_cloud_is_the_ingest_pipelines(policy):
    """The camera's cloud of a frame is what ingest makes of it, moved by the arm's pose."""
    from umigen.calibration.cloud import frame_cloud

    with playback_source(BAG) as source:
        camera = WristCamera(source, CALIBRATION, IngestOptions(points=256))
        camera.start()
        assert source.finished.wait(30)  # the last frame stays the newest: the test reads the same one
        obs = camera.observation(pose_to_matrix(START), 0.085)
        with camera._lock:
            depth = camera._latest["depth"]
        camera.stop()
    cam, count = frame_cloud(
        depth.astype(np.float32) * np.float32(0.00025),
        None,
        camera.intrinsics,
        CALIBRATION.depth_range_m,
        256,
        IngestOptions().voxel_m,
    )
    np.testing.assert_array_equal(obs.wrist_cloud_cam[:, :3], cam[:, :3])
    T_base_cam = pose_to_matrix(START) @ CALIBRATION.T_tracker_cam.as_array()
    np.testing.assert_allclose(
        obs.wrist_cloud[:count, :3], cam[:count, :3] @ T_base_cam[:3, :3].T + T_base_cam[:3, 3], atol=1e-5
    )


# --- the loop in the simulator ------------------------------------------------------------------------


def test_deploy_drives_the_simulator_through_the_limits(policy):
    """The fast check of the loop (the slow test trains a policy that lifts the cube): a few steps of
    the tiny policy on Lift move the simulated arm, every sent target within the limits."""
    from umigen.policy.rollout import observed_points
    from umigen.robot.sim_backend import SimBackend
    from umigen.sim.spec import CONTROL_FREQ_HZ, task_spec

    limits = RobotLimits(
        workspace_m=task_spec("Lift").workspace, max_speed_m_s=0.5, control_hz=CONTROL_FREQ_HZ
    )
    backend = SimBackend("Lift", "Panda", points=observed_points(policy.config))
    sent, measured = [], []

    def report(step) -> None:
        sent.append(step.sent)
        measured.append(backend.T_base_ee()[:3, 3])

    result = deploy(policy, backend, limits, horizon=6, report=report)
    assert result.steps == 6 and not result.success and len(sent) == 6
    assert np.linalg.norm(measured[-1] - measured[0]) > 1e-3  # the arm moved
    lo, hi = np.array(limits.workspace_m)
    assert all(np.all(s[:3] >= lo) and np.all(s[:3] <= hi) for s in sent)
    assert backend.env._env is None  # closed


def test_the_deploy_command_dry_runs_in_simulation_and_checks_its_input(checkpoint):
    from typer.testing import CliRunner

    from flows.cli import app

    args = ["deploy", "--checkpoint", str(checkpoint)]
    r = CliRunner().invoke(app, [*args, "--robot", "sim", "--steps", "4", "--dry-run"])
    assert r.exit_code == 0, r.output
    assert r.output.count("step ") == 4 and "dry run: 4 steps" in r.output
    missing = CliRunner().invoke(app, [*args, "--robot", "ur5", "--calibration", "c.yaml"])
    assert missing.exit_code == 2 and "--host: required with --robot ur5" in missing.output
    unknown = CliRunner().invoke(app, [*args, "--robot", "kuka"])
    assert unknown.exit_code == 2 and "--robot: expected one of ur3" in unknown.output
