"""Prefect's test harness for these tests: one per pytest session (tests/prefect_harness.py)."""

from tests.prefect_harness import prefect_api, pytest_sessionfinish

__all__ = ["prefect_api", "pytest_sessionfinish"]
