"""The task-result cache holds data, never code: a pickle planted in a results folder is not run, a
truncated or corrupted entry is computed again (with a warning) and healed, and a results folder
works wherever it is copied or moved to."""

from __future__ import annotations

import base64
import json
import os
import pickle
import shutil
from pathlib import Path

import pytest

from flows.generate import generate
from flows.models import GenerateParams
from tasks.caching import CacheWarning
from tests.flows.support import toy_sources, toy_spec


class Payload:
    """What a planted pickle runs when it is loaded: it touches ``marker``."""

    def __init__(self, marker: Path) -> None:
        self.marker = marker

    def __reduce__(self):
        return (os.system, (f"touch {self.marker}",))


@pytest.fixture(scope="module")
def cached_run(tmp_path_factory, prefect_api):
    """A generate run whose results folder holds every task's cached result."""
    root = tmp_path_factory.mktemp("cache")
    toy_sources(str(root / "src"))
    spec = toy_spec(root / "spec.yaml", str(root / "src"), placements=[{"cube": [0.02, 0.0, 0.0]}])
    first = generate(GenerateParams(specs=[spec], out=str(root / "ds"), results=root / "results"))
    assert first.cached_branches == 0
    return root, spec, first


def _rerun(root: Path, spec: Path, results: Path):
    return generate(GenerateParams(specs=[spec], out=str(root / "ds"), results=results))


def _cached_in(root: Path, spec: Path, results: Path) -> None:
    """Fill ``results`` with every task's result of one run (in place: no copy involved)."""
    _rerun(root, spec, results)


def _records(results: Path) -> list[Path]:
    return sorted(p for p in (results / "keys").iterdir() if not p.name.startswith("."))


def test_a_pickle_planted_in_the_results_folder_is_never_run(cached_run, tmp_path):
    root, spec, first = cached_run
    results = tmp_path / "results"
    _cached_in(root, spec, results)
    marker = tmp_path / "pwned"
    for record in _records(results):  # every record: Prefect's own pickle serializer, a payload
        meta = json.loads(record.read_text())
        meta["serializer"] = {"type": "pickle", "picklelib": "pickle"}
        record.write_text(json.dumps(meta))
        (results / "results" / record.name).write_bytes(base64.encodebytes(pickle.dumps(Payload(marker))))
    with pytest.warns(CacheWarning, match="written by another serializer"):
        again = _rerun(root, spec, results)
    assert not marker.exists()
    assert again.cached_branches == 0 and again.episodes == first.episodes
    assert _rerun(root, spec, results).cached_branches == again.branches  # its entries are data again


def test_a_truncated_result_is_computed_again_with_a_warning_and_heals(cached_run, tmp_path):
    root, spec, _ = cached_run
    results = tmp_path / "results"
    _cached_in(root, spec, results)
    for record in _records(results):
        result = results / "results" / record.name
        result.write_bytes(result.read_bytes()[: result.stat().st_size // 2])
    with pytest.warns(CacheWarning, match="checksum does not match its content"):
        again = _rerun(root, spec, results)
    assert again.cached_branches == 0
    assert _rerun(root, spec, results).cached_branches == again.branches


def test_a_results_folder_works_wherever_it_is_copied_or_moved(cached_run, tmp_path):
    root, spec, first = cached_run
    copied, moved = tmp_path / "copied", tmp_path / "elsewhere" / "moved"
    shutil.copytree(root / "results", copied)
    moved.parent.mkdir()
    shutil.move(shutil.copytree(root / "results", tmp_path / "before-move"), moved)
    for results in (copied, moved):
        again = _rerun(root, spec, results)
        assert again.cached_branches == again.branches and again.commit_cached
        assert again.version == first.version
