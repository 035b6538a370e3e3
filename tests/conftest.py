"""Fixtures shared by every test folder: one small example session per test session (320×240)."""

from __future__ import annotations

import pytest

from umigen.example import make_example_sessions


@pytest.fixture(scope="session")
def example_session(tmp_path_factory):
    (path,) = make_example_sessions(tmp_path_factory.mktemp("example"), n_demos=1, width=320, height=240)
    return path
