"""DESIGN.md §2's layering: each top-level package imports only the packages below it, and umigen/
never imports Prefect."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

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
    """Top-level names of every module ``path`` imports, at any depth (lazy imports too)."""
    names = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            names |= {a.name.split(".")[0] for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            names.add(node.module.split(".")[0])
    return names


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
