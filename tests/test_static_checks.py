"""The static checks CI runs: ruff's lint and format check and pyright, strict on the typed core
(``schemas``, ``umigen/geometry``, ``umigen/generation``, ``storage``) and basic elsewhere, as configured in
pyproject.toml. Each runs as its command would from the repository root and fails with that command's
output; a planted file shows that each one reports what it exists to catch."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PLANTED = Path(__file__).parent / "fixtures" / "static_checks" / "planted.py"
CHECKS = {
    "ruff check": ["-m", "ruff", "check", "--no-cache", "."],
    "ruff format": ["-m", "ruff", "format", "--check", "--no-cache", "."],
    "pyright": ["-m", "pyright", "-p", "pyproject.toml", "--pythonpath", sys.executable],
}


def run_check(name: str, root: Path, *extra: str) -> subprocess.CompletedProcess[str]:
    """``name``'s command run in ``root``, with the pyproject.toml there."""
    command = [sys.executable, *CHECKS[name], *extra]
    return subprocess.run(command, cwd=root, capture_output=True, text=True, timeout=300, check=False)


@pytest.fixture
def planted(tmp_path: Path) -> Path:
    """A scratch project with this repository's pyproject.toml and the planted file in a strict package
    (``schemas/``) and in a basic one (``tasks/``)."""
    shutil.copy(ROOT / "pyproject.toml", tmp_path)
    for package in ("schemas", "tasks"):
        (tmp_path / package).mkdir()
        shutil.copy(PLANTED, tmp_path / package / "planted.py")
    return tmp_path


@pytest.mark.parametrize("name", CHECKS)
def test_the_repository_passes(name):
    result = run_check(name, ROOT)
    assert result.returncode == 0, f"{name} failed:\n{result.stdout}{result.stderr}"


def test_pyright_leaves_no_file_of_the_package_out():
    tool = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]
    config = tool["pyright"]
    assert "ignore" not in config and "exclude" not in config
    packages = {p.rstrip("*") for p in tool["setuptools"]["packages"]["find"]["include"]}
    assert set(config["include"]) == packages


def test_ruff_check_reports_an_unused_import(planted):
    result = run_check("ruff check", planted)
    assert result.returncode == 1
    assert "F401 [*] `os` imported but unused\n --> schemas/planted.py:4:8" in result.stdout


def test_ruff_format_reports_an_unformatted_file(planted):
    result = run_check("ruff format", planted)
    assert result.returncode == 1
    assert "schemas/planted.py:15:5" in result.stdout
    assert '+ GAIN = {"left": 1.0}' in result.stdout


def test_pyright_is_strict_on_the_core_and_basic_elsewhere(planted):
    result = run_check("pyright", planted, "--outputjson")
    assert result.returncode == 1
    reported: dict[str, set[tuple[int, str]]] = {"schemas": set(), "tasks": set()}
    for d in json.loads(result.stdout)["generalDiagnostics"]:
        package = Path(d["file"]).relative_to(planted).parts[0]
        reported[package].add((d["range"]["start"]["line"] + 1, d["rule"]))
    assert {(7, "reportMissingParameterType"), (12, "reportReturnType")} <= reported["schemas"]
    assert reported["tasks"] == {(12, "reportReturnType")}
