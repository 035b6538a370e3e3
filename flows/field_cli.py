"""The field commands of ``umigen``: ``check``, ``calibrate``, ``record`` and ``deploy`` (Cloud-UMI on a
real device and a real arm). ``register(app)`` adds them to the command; like the others they import
their work lazily, so ``umigen --help`` stays fast."""

from __future__ import annotations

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


def register(app: typer.Typer) -> None:
    app.command()(check)
    app.command()(calibrate)
