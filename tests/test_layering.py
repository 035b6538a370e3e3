"""DESIGN.md §2's layering: each top-level package imports only the packages below it, and umigen/
never imports Prefect."""

from __future__ import annotations

from pathlib import Path

import pytest

from tasks.imports import imported_names

ROOT = Path(__file__).resolve().parents[1]
MAY_IMPORT = {
    "umigen": {"schemas"},
    "schemas": set(),
    "storage": {"schemas"},
    "tasks": {"umigen", "schemas", "storage"},
    "flows": {"tasks", "storage", "schemas"},
    "deploy": {"flows", "schemas"},  # schemas: the values every layer passes (docs/contracts.md)
}
COMMAND = {"flows/cli.py": {"deploy"}}
"""The command line sits on top of everything: ``umigen serve`` starts ``deploy``'s deployments."""


def imported(path: Path) -> set[str]:
    """Top-level names of every module ``path`` imports in a statement, at any depth (lazy imports
    too): ``tasks.imports``'s walk, which also gives each cached task its code."""
    return {name.split(".")[0] for name in imported_names(path, ROOT, dynamic=False)}


@pytest.mark.parametrize("package", sorted(MAY_IMPORT))
def test_a_package_imports_only_the_layers_below_it(package):
    ours = set(MAY_IMPORT)
    wrong = {}
    for f in sorted((ROOT / package).rglob("*.py")):
        name = f.relative_to(ROOT).as_posix()
        wrong[name] = sorted(
            (imported(f) & ours) - MAY_IMPORT[package] - {package} - COMMAND.get(name, set())
        )
    assert {f: names for f, names in wrong.items() if names} == {}


def test_umigen_never_imports_prefect():
    users = [str(f.relative_to(ROOT)) for f in (ROOT / "umigen").rglob("*.py") if "prefect" in imported(f)]
    assert users == []
