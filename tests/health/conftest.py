"""One small example session for the health tests (160 × 120: its checks take about a second)."""

from __future__ import annotations

import pytest

from umigen.example import make_example_sessions


@pytest.fixture(scope="session")
def small_session(tmp_path_factory):
    (path,) = make_example_sessions(tmp_path_factory.mktemp("health"), n_demos=1, width=160, height=120)
    return path
