"""A broken session folder fails with one line naming the file and the field."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest
import yaml

from schemas import InputError
from umigen.calibration import calibrate_session
from umigen.io.session_folder import read_session


@pytest.fixture
def session(example_session, tmp_path):
    dest = tmp_path / "s"
    shutil.copytree(example_session, dest)
    return dest


def ingest(path):
    rec = read_session(path)
    return calibrate_session(rec)


def test_a_truncated_depth_image_names_the_image(session):
    png = session / "depth" / "000003.png"
    png.write_bytes(png.read_bytes()[:200])
    with pytest.raises(InputError, match=r"depth/000003.png: depth: unreadable image"):
        ingest(session)


def test_a_missing_depth_image_names_the_image(session):
    (session / "depth" / "000004.png").unlink()
    with pytest.raises(InputError, match=r"depth/000004.png: depth: image missing for frame 4"):
        ingest(session)


def test_a_pose_stream_that_does_not_cover_the_depth_frames_is_refused(session):
    lines = (session / "poses.csv").read_text().splitlines()
    (session / "poses.csv").write_text("\n".join(lines[: len(lines) // 2]) + "\n")
    with pytest.raises(
        InputError, match=r"poses.csv: timestamp_s: pose stream does not cover the depth frames"
    ):
        ingest(session)


def test_timestamps_out_of_order_are_refused(session):
    lines = (session / "frames.csv").read_text().splitlines()
    lines[3], lines[4] = lines[4], lines[3]
    (session / "frames.csv").write_text("\n".join(lines) + "\n")
    with pytest.raises(
        InputError, match=r"frames.csv: line 5.timestamp_s: timestamps must be strictly increasing"
    ):
        ingest(session)


def test_a_non_orthonormal_calibration_matrix_is_refused(session):
    cal = yaml.safe_load((session / "calibration.yaml").read_text())
    cal["T_tracker_cam"][0][0] *= 1.1
    (session / "calibration.yaml").write_text(yaml.safe_dump(cal))
    with pytest.raises(
        InputError, match=r"calibration.yaml: T_tracker_cam.matrix: rotation is not orthonormal"
    ):
        ingest(session)


def test_nan_values_are_refused(session):
    lines = (session / "gripper.csv").read_text().splitlines()
    t = lines[5].split(",")[0]
    lines[5] = f"{t},nan"
    (session / "gripper.csv").write_text("\n".join(lines) + "\n")
    with pytest.raises(InputError, match=r"gripper.csv: line 6.width_m: not finite: 'nan'"):
        ingest(session)


def test_a_manifest_path_that_escapes_the_session_folder_is_refused(session):
    manifest = json.loads((session / "session.json").read_text())
    manifest["files"] = {"poses": "../../etc/poses.csv"}
    (session / "session.json").write_text(json.dumps(manifest))
    with pytest.raises(
        InputError, match=r"session.json: files.poses: path '../../etc/poses.csv' escapes the session folder"
    ):
        ingest(session)


def test_a_manifest_with_a_bad_field_names_it(session):
    manifest = json.loads((session / "session.json").read_text())
    manifest["intrinsics"]["fx"] = -1
    (session / "session.json").write_text(json.dumps(manifest))
    with pytest.raises(InputError, match=r"session.json: intrinsics.fx: Input should be greater than 0"):
        ingest(session)


def test_the_error_is_a_single_line(session):
    (session / "depth" / "000001.png").write_bytes(b"")
    with pytest.raises(InputError) as err:
        ingest(session)
    assert "\n" not in str(err.value)
    assert np.char.count(str(err.value), ": ") >= 2


def test_a_colour_image_that_is_not_rgb_names_the_image(session):
    from PIL import Image

    png = next((session / "color").glob("*.png"))
    rgb = np.asarray(Image.open(png))
    Image.fromarray(np.stack([rgb[..., 0], rgb[..., 1]], axis=-1), mode="LA").save(png)
    with pytest.raises(
        InputError, match=rf"{png.name}: color: expected uint8 320x240 RGB, got uint8 \(240, 320, 2\)"
    ):
        ingest(session)


def test_a_bad_row_after_blank_lines_is_named_by_its_line_in_the_file(session):
    path = session / "poses.csv"
    lines = path.read_text().splitlines()
    lines[5], lines[6] = lines[6], lines[5]  # file lines 6 and 7: timestamps out of order
    path.write_text("\n".join([lines[0], "", "", *lines[1:]]) + "\n")  # two blank lines: now 8 and 9
    with pytest.raises(InputError, match=r"poses.csv: line 9.timestamp_s: timestamps must be strictly"):
        ingest(session)


@pytest.mark.parametrize("name", ["session.json", "frames.csv", "depth/000002.png", "color/000002.png"])
def test_a_file_linked_to_outside_the_session_folder_is_refused_whichever_it_is(session, tmp_path, name):
    outside = tmp_path / "elsewhere" / Path(name).name
    outside.parent.mkdir()
    shutil.move(session / name, outside)  # the same bytes, reached through a link
    (session / name).symlink_to(outside)
    with pytest.raises(
        InputError, match=rf"s/{name}: <file>: a link to {outside}, outside the session folder"
    ):
        ingest(session)


def test_a_link_that_stays_inside_the_session_folder_is_read(session):
    shutil.move(session / "depth" / "000002.png", session / "spare.png")
    (session / "depth" / "000002.png").symlink_to(session / "spare.png")
    assert ingest(session).length == read_session(session).num_frames
