"""Scale-out: the same fan-out on a local Dask cluster (prefect-dask), and datasets on S3 (moto)."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from flows.generate import generate
from flows.models import GenerateParams
from flows.runtime import task_runner
from storage import list_versions, read_episodes
from storage.location import storage_options
from storage.write import content_hash, stored_hashes
from tasks.policy import final_checkpoint, train_policy
from tests.flows.support import QUIET, SOURCE_IDS, toy_sources, toy_spec
from tests.policy.support import tiny_train
from tests.policy.toy import write_toy_dataset


@pytest.fixture(scope="module")
def toy(tmp_path_factory):
    root = tmp_path_factory.mktemp("scale")
    toy_sources(str(root / "src"))
    return root, toy_spec(root / "spec.yaml", str(root / "src"))


def test_the_fan_out_runs_unchanged_on_a_dask_cluster(toy, prefect_api):
    root, spec = toy
    threads = generate(GenerateParams(specs=[spec], out=str(root / "threads"), results=root / "r-threads"))
    flow = generate.with_options(task_runner=task_runner("dask", workers=2))
    dask = flow(GenerateParams(specs=[spec], out=str(root / "dask"), results=root / "r-dask"))
    assert dask.cached_branches == 0 and dask.episodes == threads.episodes
    assert stored_hashes(str(root / "dask")) == stored_hashes(str(root / "threads"))


def test_the_installed_command_runs_the_fan_out_on_dask_from_any_folder(toy, prefect_api, tmp_path):
    """The console script, outside the checkout and without PYTHONPATH: the workers import our
    ``storage`` package, not the spill folder of that name in their own directory."""
    _, spec = toy
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"} | QUIET
    cmd = [str(Path(sys.executable).parent / "umigen"), "generate", str(spec), "--out", str(tmp_path / "ds")]
    cmd += ["--runner", "dask", "--workers", "1", "--results", str(tmp_path / "r")]
    r = subprocess.run(
        cmd,
        cwd=tmp_path,
        env=env | {"PREFECT_API_URL": prefect_api},
        capture_output=True,
        text=True,
        timeout=240,
    )
    assert r.returncode == 0, r.stderr[-2000:]
    assert f"{len(SOURCE_IDS) * 3 * 9} episodes" in r.stdout


@pytest.fixture
def s3(monkeypatch):
    """A moto S3 server on 127.0.0.1 and a bucket; AWS_* point storage (Lance) at it."""
    import boto3
    from moto.server import ThreadedMotoServer

    server = ThreadedMotoServer(ip_address="127.0.0.1", port=0)
    server.start()
    host, port = server.get_host_and_port()
    endpoint = f"http://{host}:{port}"
    for key, value in {
        "AWS_ENDPOINT_URL": endpoint,
        "AWS_ACCESS_KEY_ID": "testing",
        "AWS_SECRET_ACCESS_KEY": "testing",
        "AWS_REGION": "us-east-1",
    }.items():
        monkeypatch.setenv(key, value)
    boto3.client("s3", endpoint_url=endpoint, region_name="us-east-1").create_bucket(Bucket="umigen")
    yield "s3://umigen"
    server.stop()


def test_datasets_live_on_s3_compatible_storage(s3, tmp_path, prefect_api):
    src, out = f"{s3}/src", f"{s3}/generated"
    toy_sources(src)
    spec = toy_spec(tmp_path / "spec.yaml", src)
    params = GenerateParams(specs=[spec], out=out, results=tmp_path / "results")
    first = generate(params)
    assert first.written == first.episodes == len(SOURCE_IDS) * 3 * 9
    again = generate(params)
    assert again.cached_branches == again.branches and again.commit_cached
    assert [v.version for v in list_versions(out)] == [1]
    back = read_episodes(out, ["toy-toy-1-p002-q8"])[0]
    assert content_hash(back) == stored_hashes(out)["toy-toy-1-p002-q8"]


def test_a_policy_trains_from_a_dataset_on_s3(s3, tmp_path):
    """Training reads its dataset version (a tag here) with the object-store options storage uses:
    credentials and endpoint from AWS_*."""
    uri = write_toy_dataset(f"{s3}/toy", storage_options=storage_options(s3))
    config = tiny_train(f"{uri}@v1", tmp_path / "run", steps=2, checkpoint_every=2, log_every=1)
    checkpoint = train_policy.fn(config, "toy")
    assert checkpoint == final_checkpoint(config) and checkpoint.is_dir()


def test_an_output_in_a_missing_bucket_is_refused_before_any_work(s3):
    from schemas import InputError
    from tasks.checks import check_dataset_uri

    check_dataset_uri(f"{s3}/new-dataset")  # the bucket exists: a new dataset may go there
    with pytest.raises(
        InputError, match=r"s3://no-such-bucket/ds: --out: cannot reach the object store: NoSuchBucket"
    ):
        check_dataset_uri("s3://no-such-bucket/ds")


def test_a_local_dask_cluster_opens_no_dashboard_port():
    """Its scheduler's HTTP server (health checks only, no dashboard) takes a free port of 127.0.0.1,
    not :8787 (which ``dashboard_address=None`` alone still bound)."""
    from urllib.error import HTTPError
    from urllib.request import urlopen

    from distributed import LocalCluster

    runner = task_runner("dask", workers=1)
    with LocalCluster(**runner.cluster_kwargs) as cluster:
        port = cluster.scheduler.http_server.port
        assert port != 8787
        assert urlopen(f"http://127.0.0.1:{port}/health").status == 200
        with pytest.raises(HTTPError, match="404"):
            urlopen(f"http://127.0.0.1:{port}/status")  # no dashboard page
