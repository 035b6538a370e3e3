"""The field commands of ``umigen``: ``check``, ``calibrate``, ``record`` and ``deploy`` (Cloud-UMI on a
real device and a real arm). ``register(app)`` adds them to the command; like the others they import
their work lazily, so ``umigen --help`` stays fast."""

from __future__ import annotations

import contextlib
from pathlib import Path
from typing import Annotated

import typer

from flows.cli_support import user_errors

EXIT_UNHEALTHY = 1

CalibrationOpt = Annotated[Path | None, typer.Option(help="calibration.yaml (default: the session's own)")]


def check(
    session: Annotated[Path, typer.Argument(help="session folder (DESIGN.md §4.1)")],
    calibration: CalibrationOpt = None,
    thresholds: Annotated[Path | None, typer.Option(help="YAML of thresholds to override")] = None,
    report: Annotated[
        Path | None, typer.Option(help="also write the one-page report (markdown) here")
    ] = None,
    json_out: Annotated[
        Path | None, typer.Option("--json", help="also write the report as JSON here")
    ] = None,
) -> None:
    """Check a session's health (the check ingest runs first): prints the report; exit 1 if it fails."""
    with user_errors():
        from tasks.health import session_health

        result = session_health(session, calibration, thresholds)
    page = result.to_markdown()
    typer.echo(page, nl=False)
    if report is not None:
        report.write_text(page)
    if json_out is not None:
        json_out.write_text(result.model_dump_json(indent=2) + "\n")
    if not result.passed:
        raise typer.Exit(EXIT_UNHEALTHY)


def calibrate(
    out: Annotated[Path, typer.Option("--out", "-o", help="calibration.yaml to write")],
    mount: Annotated[
        Path | None, typer.Option(help="mount.yaml: the CAD offsets giving T_tracker_ee")
    ] = None,
    session: Annotated[
        Path | None, typer.Option(help="session filming a ChArUco board at rest: T_tracker_cam")
    ] = None,
    board: Annotated[Path | None, typer.Option(help="board.yaml: the ChArUco board filmed")] = None,
    stride: Annotated[int, typer.Option(min=1, help="use every N-th colour frame of --session")] = 1,
    touches: Annotated[
        Path | None, typer.Option(help="touches.csv: timestamp_s,x_m,y_m,z_m of the TCP at base points")
    ] = None,
    touch_poses: Annotated[Path | None, typer.Option(help="poses.csv recorded while touching")] = None,
    board_pose: Annotated[
        Path | None,
        typer.Option(help="board_pose.yaml: T_base_board of --session's board (instead of --touches)"),
    ] = None,
    start_from: Annotated[
        Path | None, typer.Option("--from", help="calibration.yaml whose transforms fill what is not solved")
    ] = None,
    depth_range: Annotated[
        tuple[float, float] | None, typer.Option(help="depth_range_m: near far (m)")
    ] = None,
    max_reprojection_px: float = 2.0,
    max_board_spread_mm: float = 3.0,
    max_board_spread_deg: float = 0.75,
    max_touch_rms_mm: float = 2.0,
    max_touch_max_mm: float = 4.0,
) -> None:
    """Calibrate the device: T_tracker_cam (hand-eye), T_base_odom (touched points or a board at a known
    pose), T_tracker_ee (mount offsets); a solve whose residual is above its threshold is refused."""
    with user_errors():
        from tasks.calibrate import CalibrationInputs
        from tasks.calibrate import calibrate as run

        cal = run(
            out,
            CalibrationInputs(
                mount=mount,
                hand_eye_session=session,
                board=board,
                stride=stride,
                touches=touches,
                touch_poses=touch_poses,
                board_pose=board_pose,
                start_from=start_from,
                depth_range_m=depth_range,
                max_reprojection_px=max_reprojection_px,
                max_board_spread_mm=max_board_spread_mm,
                max_board_spread_deg=max_board_spread_deg,
                max_touch_rms_mm=max_touch_rms_mm,
                max_touch_max_mm=max_touch_max_mm,
            ),
        )
    typer.echo(f"{out}")
    for name, solve in (cal.solves or {}).items():
        residuals = ", ".join(
            f"{k} {v:.3g} (≤ {solve.thresholds[k]:g})" if k in solve.thresholds else f"{k} {v:.3g}"
            for k, v in solve.residuals.items()
        )
        typer.echo(f"  {name}: {solve.method}" + (f"; {residuals}" if residuals else ""))


def record(
    out: Annotated[
        Path | None, typer.Option("--out", "-o", help="session folder to create (DESIGN.md §4.1)")
    ] = None,
    bag: Annotated[
        Path | None, typer.Option(help="record a librealsense recording played back instead of cameras")
    ] = None,
    gripper: Annotated[
        str, typer.Option(help="gripper signal: serial:PORT[@BAUD] | keyboard (space toggles) | file:PATH")
    ] = "keyboard",
    gripper_map: Annotated[
        str | None, typer.Option(help="OFFSET,SCALE: width_m = OFFSET + SCALE * serial reading")
    ] = None,
    poses: Annotated[Path | None, typer.Option(help="poses.csv to use instead of a tracking camera")] = None,
    calibration: Annotated[Path | None, typer.Option(help="calibration.yaml copied into the session")] = None,
    session_id: Annotated[str | None, typer.Option(help="default: the folder's name")] = None,
    task: Annotated[str, typer.Option(help="what is demonstrated")] = "unknown",
    duration: Annotated[float | None, typer.Option(help="stop after this many seconds")] = None,
    max_frames: Annotated[int | None, typer.Option(help="stop after this many depth frames")] = None,
    width: Annotated[int | None, typer.Option(help="depth mode of a live camera")] = None,
    height: Annotated[int | None, typer.Option(help="depth mode of a live camera")] = None,
    fps: Annotated[int | None, typer.Option(help="depth mode of a live camera")] = None,
    dataset: Annotated[
        str | None, typer.Option(help="then ingest the session here (emits umigen.session.collected)")
    ] = None,
    allow_unhealthy: Annotated[bool, typer.Option(help="with --dataset: ingest even if unhealthy")] = False,
    list_devices: Annotated[
        bool, typer.Option("--list", help="list devices and what the SDK drives")
    ] = False,
    verbose: Annotated[bool, typer.Option("--verbose", "-v", help="show Prefect's logs")] = False,
) -> None:
    """Record a session from RealSense devices (depth + colour, 6-DoF pose, gripper), written as it goes;
    Ctrl-C stops cleanly. Shows live counters; with --dataset the session is then ingested."""
    with user_errors():
        from tasks.record import device_report, record_session

        if list_devices:
            for line in device_report():
                typer.echo(line)
            return
        from schemas.errors import InputError

        if out is None:
            raise InputError("<command line>", "--out", "required (the session folder to create)")
        if (width is None) != (height is None):
            raise InputError("<command line>", "--width/--height", "give both or neither")
        with _live_counters() as tick:
            session = record_session(
                out,
                bag=bag,
                gripper=gripper,
                gripper_map=gripper_map,
                poses=poses,
                calibration=calibration,
                session_id=session_id,
                task=task,
                duration_s=duration,
                max_frames=max_frames,
                size=(width, height) if width is not None and height is not None else None,
                fps=fps,
                tick=tick,
            )
    typer.echo(f"{session}")
    if dataset is not None:
        from flows.cli import ingest

        ingest([session], dataset, calibration=None, allow_unhealthy=allow_unhealthy, verbose=verbose)


@contextlib.contextmanager
def _live_counters():
    """A ``tick(stats)`` that redraws the recorder's counters on stderr (silent when not a terminal)."""
    from rich.console import Console
    from rich.live import Live
    from rich.text import Text

    console = Console(stderr=True)
    if not console.is_terminal:
        yield lambda stats: None
        return
    with Live(Text("starting…"), console=console, refresh_per_second=4, transient=True) as live:
        yield lambda stats: live.update(Text("\n".join(stats.lines())))


def deploy(
    checkpoint: Annotated[Path, typer.Option(help="checkpoint folder (umigen train's --out or one inside)")],
    robot: Annotated[str, typer.Option(help="ur5 (or another UR: ur3, ur5e, ur10, …) | sim")],
    host: Annotated[str | None, typer.Option(help="the arm's address (UR)")] = None,
    calibration: Annotated[
        Path | None, typer.Option(help="calibration.yaml of the wrist camera (T_ee_cam, depth range) (UR)")
    ] = None,
    workspace: Annotated[
        tuple[float, float, float, float, float, float] | None,
        typer.Option(help="TCP box in the base frame: x0 y0 z0 x1 y1 z1 (m) (UR: required)"),
    ] = None,
    max_speed: Annotated[float, typer.Option(help="m/s (the TCP's)")] = 0.25,
    max_rotation: Annotated[float, typer.Option(help="degrees/s")] = 90.0,
    rate: Annotated[float | None, typer.Option(help="control rate, Hz (default: UR 10, sim 20)")] = None,
    steps: Annotated[int | None, typer.Option(help="control steps (default: UR 300, sim the task's)")] = None,
    dry_run: Annotated[bool, typer.Option(help="print each target; move nothing")] = False,
    seed: int = 0,
    gripper_pin: Annotated[int | None, typer.Option(help="UR digital output driving the gripper")] = None,
    gripper_closed_below: Annotated[
        float | None,
        typer.Option(help="close when the action's gripper width is below this (m); default: >0"),
    ] = None,
    base_pose: Annotated[
        Path | None, typer.Option(help="robot_base.yaml: T_base_robot (default: the arm's base is the base)")
    ] = None,
    camera_bag: Annotated[
        Path | None, typer.Option(help="play this recording as the wrist camera (a rehearsal)")
    ] = None,
    task: Annotated[str, typer.Option(help="sim task")] = "Lift",
    arm: Annotated[str, typer.Option(help="sim arm")] = "Panda",
) -> None:
    """Run a policy on an arm: wrist camera → the training point pipeline → policy → target pose, held
    to the workspace and speed limits; any error stops the arm. --robot sim runs it in simulation."""
    with user_errors():
        from tasks.deploy import DeployRequest, run_deploy

        request = DeployRequest(
            checkpoint=checkpoint, robot=robot, steps=steps, dry_run=dry_run, seed=seed,
            workspace_m=(workspace[:3], workspace[3:]) if workspace else None,
            max_speed_m_s=max_speed, max_rotation_deg_s=max_rotation, rate_hz=rate,
            host=host, calibration=calibration, gripper_pin=gripper_pin,
            gripper_closed_below_m=gripper_closed_below, base_pose=base_pose, camera_bag=camera_bag,
            sim_task=task, sim_arm=arm,
        )  # fmt: skip

        def report(step) -> None:
            if dry_run or step.clipped:
                xyz = " ".join(f"{v:+.4f}" for v in step.sent[:3])
                note = " (clipped into the workspace)" if step.clipped else ""
                typer.echo(f"step {step.index}: target xyz {xyz} m, gripper {step.sent[9]:+.3f}{note}")

        result = run_deploy(request, report)
    verdict = "success" if result.success else ("dry run" if dry_run else "done")
    typer.echo(f"{verdict}: {result.steps} steps, {result.clipped} targets clipped, {result.slowed} slowed")


def register(app: typer.Typer) -> None:
    for command in (check, calibrate, record, deploy):
        app.command()(command)
