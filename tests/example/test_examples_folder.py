"""What ships in examples/ works: the hand-written session ingests, and every example spec loads and
generates (a copy of examples/ beside a runs/ folder, as a user's checkout has it)."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from storage import materialise
from tasks.generate import load_job
from umigen.calibration import IngestOptions, calibrate_session
from umigen.io.session_folder import read_session

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"
KIWI_SPECS = ["kiwi.yaml", "kiwi_quick.yaml"]


@pytest.fixture(scope="module")
def checkout(tmp_path_factory) -> Path:
    """examples/ copied, its session ingested into runs/examples/recorded as the README says."""
    root = tmp_path_factory.mktemp("checkout")
    shutil.copytree(EXAMPLES, root / "examples")
    rec = read_session(root / "examples" / "session" / "kiwi_demo")
    materialise(
        str(root / "runs" / "examples" / "recorded"),
        [calibrate_session(rec, None, IngestOptions(points=1024))],
    )
    return root


def test_the_example_session_is_a_complete_session_folder():
    rec = read_session(EXAMPLES / "session" / "kiwi_demo")
    assert rec.manifest.session_id == "kiwi_demo" and rec.num_frames == 39
    assert rec.calibration is not None and rec.calibration.depth_range_m == (0.25, 1.0)
    assert rec.has_color()


@pytest.mark.parametrize("name", KIWI_SPECS)
def test_each_kiwi_spec_generates_from_the_example_session(checkout, name):
    job = load_job(checkout / "examples" / "specs" / name)
    first = job.variants[:1]
    (episode,) = job.generate(0, first)
    assert episode.meta.lineage.generated and episode.meta.lineage.vao
    assert episode.length == 39 and episode.num_points == job.spec.points
    assert episode.point_count.min() > 0.3 * job.spec.points  # the wrist camera sees the table


def test_the_full_kiwi_spec_is_the_kiwi_protocol(checkout):
    job = load_job(checkout / "examples" / "specs" / "kiwi.yaml")
    assert job.num_episodes == 72 and job.spec.perturbations.count == 9


FLOWER = EXAMPLES.parents[1] / "shared" / "data" / "demogen" / "source" / "flower.zarr"


@pytest.mark.skipif(not FLOWER.is_dir(), reason="DemoGen's data lies beside the repository in ../shared")
def test_the_demogen_spec_generates_from_demogens_zarr():
    job = load_job(EXAMPLES / "specs" / "demogen_flower.yaml")
    assert len(job.sources) == 3 and job.num_episodes == 9
    (episode,) = job.generate(0, job.variants[:1])
    assert episode.num_points == 1024 and not episode.meta.lineage.vao
