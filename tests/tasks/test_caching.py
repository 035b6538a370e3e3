"""Cache keys hash content (never pickles), agree across processes, and see code changes."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

from schemas import Intrinsics
from tasks.caching import RawPickle, code_digest, fingerprint
from tests.flows.support import ROOT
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


def test_code_digest_follows_the_modules_sources(tmp_path, monkeypatch):
    pkg = tmp_path / "fake_algo"
    pkg.mkdir()
    (pkg / "__init__.py").write_text("X = 1\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    first = code_digest(("fake_algo",))
    (pkg / "__init__.py").write_text("X = 2\n")
    code_digest.cache_clear()
    assert code_digest(("fake_algo",)) != first


def test_results_pickle_raw_and_round_trip_an_episode():
    ep = synthetic_episode()
    blob = RawPickle().dumps([ep])
    assert blob[:1] == b"\x80"  # a pickle, not base64 text
    back = RawPickle().loads(blob)[0]
    np.testing.assert_array_equal(back.point_cloud, ep.point_cloud)
    assert back.meta == ep.meta


def test_raw_pickle_is_found_by_name_when_prefect_reads_result_metadata():
    from prefect.serializers import Serializer

    assert isinstance(Serializer(type="umigen-raw-pickle"), RawPickle)
