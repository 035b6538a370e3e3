"""Readers only ever see complete versions: a frames commit without its episodes commit (a writer
killed between them, or one still writing) is skipped, said, and refused by number."""

from __future__ import annotations

import numpy as np
import pyarrow as pa
import pytest
from typer.testing import CliRunner

from flows.cli import app
from schemas import InputError
from storage import DatasetRef, list_versions, materialise, read_episode
from storage.arrow_codec import frames_table
from storage.read import open_version
from storage.write import EPISODES_PROP, FRAME_KEYS, merge_commit
from tests.storage.test_materialise import make_episode


@pytest.fixture
def half_written(tmp_path):
    """Version 1 holds ``a``; version 2 holds other frames of ``a`` (and new ``b``) but its episodes
    commit never happened."""
    uri = str(tmp_path / "ds")
    materialise(uri, [make_episode("a")], tag="one")
    frames = [frames_table(make_episode("a", seed=9)), frames_table(make_episode("b", seed=1))]
    merge_commit(f"{uri}/frames.lance", pa.concat_tables(frames), FRAME_KEYS, {EPISODES_PROP: '["a", "b"]'})
    return uri


def test_the_latest_version_is_the_newest_complete_one(half_written):
    version = open_version(half_written)
    assert (version.number, version.newer) == (1, 2)
    assert open_version(f"{half_written}@latest").number == 1
    back = read_episode(half_written, "a")
    np.testing.assert_array_equal(back.point_cloud, make_episode("a").point_cloud)
    assert version.frames.count_rows() == 5  # not b's frames either


def test_an_incomplete_version_is_refused_by_number_and_marked_in_the_listing(half_written):
    with pytest.raises(InputError, match=r"ds@2: version: incomplete: its frames were committed but not"):
        open_version(f"{half_written}@2")
    assert [(v.version, v.complete) for v in list_versions(half_written)] == [(1, True), (2, False)]
    listing = CliRunner().invoke(app, ["data", "versions", half_written]).output.splitlines()
    assert listing[1].endswith("incomplete (frames without their episodes: never read)")


def test_data_show_says_a_newer_half_exists(half_written):
    shown = CliRunner().invoke(app, ["data", "show", half_written])
    assert shown.exit_code == 0
    assert shown.stderr.startswith(f"warning: {half_written}: version 2 holds frames without their episodes")
    assert shown.stdout.startswith(f"{half_written}@1: 1 episodes, 5 frames")


def test_the_next_write_completes_the_dataset(half_written):
    materialise(half_written, [make_episode("a"), make_episode("b", seed=1)])
    version = open_version(half_written)
    assert (version.number, version.newer) == (3, None)
    np.testing.assert_array_equal(read_episode(half_written, "a").point_cloud, make_episode("a").point_cloud)


def test_version_numbers_past_64_bits_and_the_reserved_tags_are_refused(tmp_path):
    with pytest.raises(InputError, match=r"ds@18446744073709551616: version: .* past the largest version"):
        DatasetRef.parse("ds@18446744073709551616")
    assert DatasetRef.parse("ds@latest") == DatasetRef("ds")
    with pytest.raises(InputError, match="'latest' is reserved"):
        materialise(str(tmp_path / "ds"), [make_episode("a")], tag="latest")


def test_a_new_dataset_may_not_have_an_at_sign_in_its_name(tmp_path):
    with pytest.raises(InputError, match=r"my@data: <uri>: '@' in a new dataset's name"):
        materialise(str(tmp_path / "my@data"), [make_episode("a")])
    assert not (tmp_path / "my@data").exists()
    inside = str(tmp_path / "at@folder" / "ds")  # '@' before the last '/' reads unambiguously
    materialise(inside, [make_episode("a")])
    assert DatasetRef.parse(inside) == DatasetRef(inside)
    assert read_episode(inside, "a").length == 5


def test_training_reads_the_latest_complete_version(half_written):
    """The policy's reader opens the frames table itself: the train task names the version for it."""
    from tasks.policy import pinned

    assert pinned(half_written) == pinned(f"{half_written}@latest") == f"{half_written}@1"
    assert pinned(f"{half_written}@one") == f"{half_written}@1"  # a tag: the version it names
