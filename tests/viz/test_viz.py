"""``umigen viz``: pictures of the right size holding the colours they promise."""

from __future__ import annotations

import numpy as np
import pytest
from PIL import Image
from typer.testing import CliRunner

from flows.cli import app
from schemas.policy import EvalCell, EvalReport
from storage import read_episode
from tasks.viz import PANEL_SIZE
from umigen.viz.grid import GRID_COLOUR
from umigen.viz.heatmap import rate_colour
from umigen.viz.palette import FRUSTUM, OBJECT_COLOURS, REMOVED, ROBOT_COLOUR, STATIC_COLOUR
from umigen.viz.render import TIMELINE_PX


def run(*args: str) -> str:
    r = CliRunner().invoke(app, list(args))
    assert r.exit_code == 0, r.output
    return r.output


def pixels_of(image: Image.Image, colour: tuple[int, int, int]) -> int:
    return int(np.all(np.asarray(image.convert("RGB")) == colour, axis=-1).sum())


def test_a_generated_episode_is_drawn_beside_its_source_with_segments_and_vao_removals(small, tmp_path):
    out = tmp_path / "new" / "pair.png"  # a missing folder is created
    run(
        "viz",
        "episode",
        small.generated,
        "--episode",
        small.generated_ids[1],
        "--out",
        str(out),
        "--frame",
        "5",
    )
    image = Image.open(out)
    assert image.size == (2 * PANEL_SIZE[0], PANEL_SIZE[1] + TIMELINE_PX)
    source, generated = (
        image.crop((0, 0, *PANEL_SIZE)),
        image.crop((PANEL_SIZE[0], 0, 2 * PANEL_SIZE[0], PANEL_SIZE[1])),
    )
    for panel in (source, generated):
        assert pixels_of(panel, STATIC_COLOUR) > 500  # the table
        assert pixels_of(panel, OBJECT_COLOURS[0]) > 20  # the kiwi and its box
        assert pixels_of(panel, OBJECT_COLOURS[1]) > 20  # the plate's box
        assert pixels_of(panel, FRUSTUM) > 20  # the wrist camera
    assert pixels_of(generated, REMOVED) > 100  # what VAO removed, grey
    assert pixels_of(source, REMOVED) == 0


def test_frames_given_several_times_are_stacked_in_one_view(small, tmp_path):
    out = tmp_path / "release.png"
    frames = ["2", "5", "9"]
    said = run(
        "viz",
        "episode",
        small.generated,
        "--episode",
        small.generated_ids[1],
        "--out",
        str(out),
        *[a for f in frames for a in ("--frame", f)],
    )
    assert "frames 2, 5, 9" in said
    image = Image.open(out)
    figure_h = PANEL_SIZE[1] + TIMELINE_PX
    assert image.size == (2 * PANEL_SIZE[0], 3 * figure_h)
    for row in range(3):
        generated = image.crop(
            (PANEL_SIZE[0], row * figure_h, 2 * PANEL_SIZE[0], row * figure_h + PANEL_SIZE[1])
        )
        assert pixels_of(generated, STATIC_COLOUR) > 500  # each row is a whole figure


def test_a_recorded_episode_without_a_spec_shows_its_own_colours(small, tmp_path):
    out = tmp_path / "rec.png"
    run("viz", "episode", small.recorded, "--episode", small.source_id, "--out", str(out))
    image = Image.open(out)
    assert image.size == (PANEL_SIZE[0], PANEL_SIZE[1] + TIMELINE_PX)
    assert pixels_of(image, STATIC_COLOUR) == 0 and pixels_of(image, ROBOT_COLOUR) == 0
    assert len(np.unique(np.asarray(image).reshape(-1, 3), axis=0)) > 50  # the ray-cast colours


def test_a_recorded_episode_with_its_spec_is_coloured_by_segment(small, tmp_path):
    out = tmp_path / "rec.png"
    run(
        "viz",
        "episode",
        small.recorded,
        "-e",
        small.source_id,
        "-o",
        str(out),
        "--spec",
        str(small.spec),
        "--frame",
        "25",
    )
    image = Image.open(out)
    assert (
        pixels_of(image, STATIC_COLOUR) > 500 and pixels_of(image, ROBOT_COLOUR) > 5
    )  # the gripper, carrying


@pytest.mark.parametrize("suffix", [".gif", ".mp4"])
def test_videos_hold_every_step_th_frame(small, tmp_path, suffix):
    out = tmp_path / f"ep{suffix}"
    run("viz", "episode", small.generated, "-e", small.generated_ids[0], "-o", str(out), "--step", "10")
    frames = len(range(0, read_episode(small.generated, small.generated_ids[0]).length, 10))
    if suffix == ".gif":
        with Image.open(out) as gif:
            assert gif.n_frames == frames
            assert gif.size == (2 * PANEL_SIZE[0], PANEL_SIZE[1] + TIMELINE_PX)
    else:
        import cv2

        video = cv2.VideoCapture(str(out))
        assert int(video.get(cv2.CAP_PROP_FRAME_COUNT)) == frames
        ok, frame = video.read()
        assert ok and frame.shape == (PANEL_SIZE[1] + TIMELINE_PX, 2 * PANEL_SIZE[0], 3)


def test_ply_holds_the_generated_frame(small, tmp_path):
    out = tmp_path / "f.ply"
    output = run(
        "viz",
        "episode",
        small.generated,
        "-e",
        small.generated_ids[0],
        "-o",
        str(tmp_path / "x.png"),
        "--ply",
        str(out),
    )
    n = int(output.split("f.ply: frame ")[1].split(", ")[1].split(" points")[0])
    data = out.read_bytes()
    header, _, body = data.partition(b"end_header\n")
    assert f"element vertex {n}".encode() in header and len(body) == n * 15


def test_rerun_recording_holds_the_points_timeline(small, tmp_path):
    rr = pytest.importorskip("rerun")
    out = tmp_path / "ep.rrd"
    run(
        "viz",
        "episode",
        small.generated,
        "-e",
        small.generated_ids[0],
        "-o",
        str(tmp_path / "x.png"),
        "--rerun",
        str(out),
    )
    chunks = list(rr.chunk.RrdReader(out).stream())
    paths = {str(c.entity_path) for c in chunks}
    assert any("frame" in c.timeline_names for c in chunks)
    assert {"/points", "/removed_by_vao", "/camera", "/gripper"} <= paths


def test_box_picking_draws_a_labelled_grid_and_prints_the_cloud_bounds(small, tmp_path):
    out = tmp_path / "boxes.png"
    output = run("viz", "boxes", small.recorded, "-e", small.source_id, "-o", str(out))
    assert " x +0.2" in output and " m" in output
    image = Image.open(out)
    assert image.size == (1120, 504) and pixels_of(image, GRID_COLOUR) > 1000


def test_success_heatmap_colours_each_cell_by_its_rate(tmp_path):
    cells = [
        EvalCell(task="Lift", robot=r, successes=s, trials=10, steps=[1] * 10)
        for r, s in (("Panda", 10), ("UR5e", 0))
    ]
    report = EvalReport(
        checkpoint="c",
        policy="dp3",
        seed=0,
        trials=10,
        tasks=["Lift"],
        robots=["Panda", "UR5e"],
        cells=cells,
        wall_s=1,
    )
    path = tmp_path / "eval_report.json"
    path.write_text(report.model_dump_json())
    out = tmp_path / "heat.png"
    run("viz", "report", str(path), "-o", str(out))
    image = Image.open(out)
    assert pixels_of(image, rate_colour(1.0)) > 1000 and pixels_of(image, rate_colour(0.0)) > 1000


def test_bad_input_is_one_line(small, tmp_path):
    r = CliRunner().invoke(
        app, ["viz", "episode", small.generated, "-e", "nope", "-o", str(tmp_path / "x.png")]
    )
    assert r.exit_code == 2 and "--episode: no episode 'nope'" in r.output
    r = CliRunner().invoke(
        app, ["viz", "episode", small.generated, "-e", small.generated_ids[0], "-o", str(tmp_path / "x.jpg")]
    )
    assert r.exit_code == 2 and "expected .png, .gif or .mp4" in r.output
    r = CliRunner().invoke(app, ["viz", "report", str(tmp_path / "none.json"), "-o", str(tmp_path / "h.png")])
    assert r.exit_code == 2 and "evaluation report not found" in r.output
