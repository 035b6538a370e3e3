"""Equal arguments give byte-identical example sessions; another seed gives another scene."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from umigen.example import GroundTruth, make_example_sessions


def _files(root: Path) -> dict[str, bytes]:
    return {str(p.relative_to(root)): p.read_bytes() for p in sorted(root.rglob("*")) if p.is_file()}


def test_same_seed_gives_identical_bytes(
    example_sessions: list[Path], small_size: dict[str, int], tmp_path: Path
) -> None:
    again = make_example_sessions(tmp_path, 2, seed=0, **small_size)
    assert _files(again[0].parent) == _files(example_sessions[0].parent)


def test_demos_and_seeds_differ(example_sessions: list[Path], tmp_path: Path) -> None:
    other = GroundTruth.load(make_example_sessions(tmp_path, 1, seed=1, width=32, height=24, fps=5.0)[0])
    first, second = (GroundTruth.load(p) for p in example_sessions)
    for a, b in ((first, second), (first, other)):
        assert not np.allclose(a.T_base_object[0], b.T_base_object[0])
        assert not np.allclose(a.T_base_target, b.T_base_target)
