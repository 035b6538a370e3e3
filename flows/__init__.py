"""Prefect flows chaining the tasks; ``flows.cli`` is the ``umigen`` command."""
