"""Small example sessions shared by the example's tests (160 × 120 keeps ray-casting to milliseconds)."""

from __future__ import annotations

from pathlib import Path

import pytest

from tests.prefect_harness import prefect_api, pytest_sessionfinish
from umigen.example import make_example_sessions

__all__ = ["prefect_api", "pytest_sessionfinish"]

SMALL = {"width": 160, "height": 120}


@pytest.fixture(scope="session")
def small_size() -> dict[str, int]:
    """The image size the shared sessions are made at."""
    return dict(SMALL)


@pytest.fixture(scope="session")
def example_sessions(tmp_path_factory: pytest.TempPathFactory) -> list[Path]:
    """Two demos, seed 0, at 160 × 120."""
    return make_example_sessions(tmp_path_factory.mktemp("example"), 2, seed=0, **SMALL)
