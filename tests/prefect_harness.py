"""ONE Prefect test harness (temporary API server + SQLite database) per pytest session.

Every conftest that needs Prefect imports ``prefect_api`` and ``pytest_sessionfinish`` from here; the
harness starts on first use and stops once when the session ends.
"""

from __future__ import annotations

import contextlib

import pytest

_stack: contextlib.ExitStack | None = None
_url: str | None = None


def start() -> str:
    """Start the harness (once per process); returns its API URL."""
    global _stack, _url
    if _stack is None:
        from prefect.settings import PREFECT_API_URL
        from prefect.testing.utilities import prefect_test_harness

        _stack = contextlib.ExitStack()
        _stack.enter_context(prefect_test_harness(server_startup_timeout=180))
        _url = PREFECT_API_URL.value()
    assert _url is not None
    return _url


def stop() -> None:
    global _stack, _url
    if _stack is not None:
        _stack.close()
        _stack, _url = None, None


@pytest.fixture(scope="session")
def prefect_api() -> str:
    """The harness's API URL (child processes get it as PREFECT_API_URL)."""
    return start()


def pytest_sessionfinish(session: pytest.Session, exitstatus: int) -> None:
    stop()
