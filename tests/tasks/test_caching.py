"""Cache keys hash content (never pickles), agree across processes, and see code changes."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
import zlib
from pathlib import Path

import numpy as np
import pytest

from schemas import Intrinsics
from tasks.caching import DataSerializer, code_digest, fingerprint
from tasks.imports import PACKAGES, ROOT, closure, imported_names
from tasks.result_format import MAGIC, BadResultError, check
from tests.generation.synthetic import synthetic_episode

MODEL = Intrinsics(width=4, height=3, fx=1.0, fy=1.0, cx=2.0, cy=1.5)


def test_equal_content_gives_equal_keys_and_any_change_a_new_one():
    a = {"model": MODEL, "array": np.arange(6, dtype=np.float32), "episode": synthetic_episode(), "n": 3}
    b = {
        "model": MODEL.model_copy(),
        "array": np.arange(6, dtype=np.float32),
        "episode": synthetic_episode(),
        "n": 3,
    }
    assert fingerprint(a) == fingerprint(b)
    changed = synthetic_episode()
    changed.point_cloud[3, 7, 0] += 1e-3
    variants = [
        {**a, "model": MODEL.model_copy(update={"fx": 2.0})},
        {**a, "array": np.arange(6, dtype=np.float64)},
        {**a, "array": np.arange(6, dtype=np.float32).reshape(2, 3)},
        {**a, "episode": changed},
        {**a, "n": 4},
        {**a, "n": "3"},
    ]
    keys = {fingerprint(v) for v in variants}
    assert len(keys) == len(variants) and fingerprint(a) not in keys


def test_a_folder_hashes_by_its_files_not_its_timestamps_or_dot_files(tmp_path):
    (tmp_path / "s" / "depth").mkdir(parents=True)
    (tmp_path / "s" / "depth" / "0.png").write_bytes(b"\x00\x01")
    (tmp_path / "s" / "frames.csv").write_text("frame,timestamp_s\n")
    before = fingerprint(tmp_path / "s")
    (tmp_path / "s" / ".DS_Store").write_text("x")
    (tmp_path / "s" / "frames.csv").touch()
    assert fingerprint(tmp_path / "s") == before
    (tmp_path / "s" / "depth" / "0.png").write_bytes(b"\x00\x02")
    assert fingerprint(tmp_path / "s") != before
    (tmp_path / "t").mkdir()
    assert fingerprint(tmp_path / "t") != fingerprint(tmp_path / "missing")


def test_an_empty_folder_and_a_dict_key_type_are_part_of_the_key(tmp_path):
    empty = tmp_path / "empty"
    empty.mkdir()
    assert fingerprint([empty, 5]) != fingerprint([5, empty])
    assert fingerprint(empty, "x") != fingerprint("x")
    assert fingerprint({1: "x"}) != fingerprint({"1": "x"})


def test_unhashable_inputs_are_refused_not_pickled():
    with pytest.raises(TypeError, match="no content hash for a object"):
        fingerprint(object())


def test_keys_agree_across_processes():
    code = (
        "from tasks.caching import fingerprint\n"
        "from tests.tasks.test_caching import MODEL\n"
        "from tests.generation.synthetic import synthetic_episode\n"
        "print(fingerprint(MODEL, synthetic_episode(), {'a': [1, 2.5, None]}))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, check=True)
    assert out.stdout.strip() == fingerprint(MODEL, synthetic_episode(), {"a": [1, 2.5, None]})


@pytest.fixture
def checkout(tmp_path):
    """A copy of the project's packages (sources only) whose files a test may edit."""
    for package in PACKAGES:
        shutil.copytree(ROOT / package, tmp_path / package, ignore=shutil.ignore_patterns("__pycache__"))
    return tmp_path


def _edited(path: Path, old: str, new: str) -> None:
    text = path.read_text()
    assert old in text
    path.write_text(text.replace(old, new))


def test_a_task_hashes_the_code_its_module_imports_followed_through_the_project():
    ingest, generate = closure("tasks.ingest"), closure("tasks.generate")
    assert {"schemas.calibration", "umigen.io.yaml_model", "umigen.calibration.apply"} <= set(ingest)
    assert {"schemas.generation", "schemas.annotation", "umigen.io.dp3_zarr"} <= set(generate)
    assert "umigen.policy.training" in closure("tasks.policy")  # named for require("umigen.policy", …)
    assert "umigen.policy.dp3.modeling_dp3" in closure("tasks.policy")  # imported by a computed name
    assert not any(m.startswith(("umigen.sim", "umigen.policy")) for m in ingest)


@pytest.mark.parametrize(
    ("module", "old", "new"),
    [
        (
            "schemas/calibration.py",
            "DEFAULT_DEPTH_RANGE_M = (0.1, 2.0)",
            "DEFAULT_DEPTH_RANGE_M = (0.1, 2.5)",
        ),
        ("umigen/io/yaml_model.py", '"file") -> Model:', '"the file") -> Model:'),
    ],
)
def test_editing_a_default_the_ingest_task_reads_invalidates_its_cached_results(checkout, module, old, new):
    before = _ingest_code(checkout)
    _edited(checkout / "umigen/sim/spec.py", '"""What', '"""Not read by ingest. What')
    assert _ingest_code(checkout) == before  # code the ingest task never runs
    _edited(checkout / module, old, new)
    assert _ingest_code(checkout) != before


def _ingest_code(checkout: Path) -> str:
    """The ingest task's code digest in ``checkout`` as its files are now (a new process's view)."""
    for memo in (closure, imported_names, code_digest):
        memo.cache_clear()
    return code_digest("tasks.ingest", checkout)


def test_results_are_data_that_round_trips_every_result_type():
    from storage.write import MaterialiseResult, content_hash
    from tasks.result_format import MAGIC

    ep = synthetic_episode()
    ep.extras["object_poses"] = np.arange(ep.length * 14, dtype=np.float64).reshape(ep.length, 2, 7)
    values = [
        [ep],
        MaterialiseResult(3, 4, 5, 6, 7, "tag"),
        Path("/runs/ckpt"),
        ["a", "b"],
        MODEL,
        {"k": (1, 2.5, None)},
    ]
    for value in values:
        blob = DataSerializer().dumps(value)
        assert blob.startswith(MAGIC) and b"\x80\x04\x95" not in blob[:64]  # no pickle frame
        back = DataSerializer().loads(blob)
        if value is values[0]:
            assert content_hash(back[0]) == content_hash(ep)
        else:
            assert back == value


def _framed(doc: dict) -> bytes:
    """A result file holding the JSON document ``doc`` and a digest that matches it."""
    body = json.dumps({"value": doc}).encode()
    body = len(body).to_bytes(8, "little") + body
    return MAGIC + body + zlib.crc32(body).to_bytes(4, "little")


def test_a_result_that_does_not_check_is_refused_and_names_no_code_it_could_run():
    whole = DataSerializer().dumps([synthetic_episode()])
    check(whole)
    for truncated in (whole[:-5], whole[: len(whole) // 2]):
        with pytest.raises(BadResultError, match="checksum does not match"):
            check(truncated)
        with pytest.raises(BadResultError):
            DataSerializer().loads(truncated)
    assert DataSerializer().loads(_framed({"$path": "/x"})) == Path("/x")
    for name in ("os:system", "subprocess:Popen", "builtins:eval"):
        with pytest.raises(BadResultError, match=f"{name}: not a class of an imported UMIGen module"):
            DataSerializer().loads(_framed({"$dataclass": name, "fields": {"args": "touch pwned"}}))
    with pytest.raises(BadResultError, match="not a model or dataclass"):
        DataSerializer().loads(_framed({"$model": "tasks.caching:results_dir", "json": {}}))


def test_the_data_serializer_is_found_by_name_when_prefect_reads_result_metadata():
    from prefect.serializers import Serializer

    assert isinstance(Serializer(type="umigen-data"), DataSerializer)
