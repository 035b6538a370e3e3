"""Which of the project's modules a module runs, read from the sources (nothing is imported).

A module's imports are its ``import`` and ``from … import`` statements at any depth (lazy ones in
functions too), the dotted names of project modules it spells out as strings (``require("umigen.sim",
…)``, a table of names for ``importlib``), and, when it imports a module whose name it computes
(``importlib.import_module(f"…{name}")``), every module of its own package. Importing ``a.b.c`` runs
``a`` and ``a.b`` as well. ``closure`` follows these through the project's packages: what a cached
task's result can depend on (``tasks.caching``), and what ``tests/test_layering.py`` checks against
DESIGN.md's layering.
"""

from __future__ import annotations

import ast
import functools
import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("umigen", "schemas", "storage", "tasks", "flows", "deploy")
_DOTTED = re.compile(r"^[A-Za-z_]\w*(\.[A-Za-z_]\w*)*$")


def module_file(name: str, root: Path = ROOT) -> Path | None:
    """The source file of module ``name`` under ``root`` (a package's ``__init__.py``), if any."""
    base = root.joinpath(*name.split("."))
    for candidate in (base.with_suffix(".py"), base / "__init__.py"):
        if candidate.is_file():
            return candidate
    return None


def _module_name(path: Path, root: Path) -> str:
    parts = path.relative_to(root).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _computed_import(node: ast.Call) -> bool:
    """``importlib.import_module(<not a plain string>)``."""
    func = node.func
    name = func.attr if isinstance(func, ast.Attribute) else getattr(func, "id", "")
    return name == "import_module" and bool(node.args) and not isinstance(node.args[0], ast.Constant)


@functools.cache
def imported_names(path: Path, root: Path = ROOT, dynamic: bool = True) -> frozenset[str]:
    """Dotted names of the modules (and, for ``from a import b``, of ``a.b``) the source at ``path``
    imports in statements; with ``dynamic``, also any project module it names as a string, and its
    whole package when it computes a module name to import."""
    tree = ast.parse(path.read_text(), str(path))
    module = _module_name(path, root) if path.is_relative_to(root) else ""
    package = module if path.name == "__init__.py" else module.rpartition(".")[0]
    names: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = package.split(".")[: len(package.split(".")) - node.level + 1]
                base = ".".join([*anchor, *([base] if base else [])])
            names.add(base)
            names |= {f"{base}.{a.name}" for a in node.names}
        elif not dynamic:
            continue
        elif isinstance(node, ast.Constant) and isinstance(node.value, str) and _DOTTED.match(node.value):
            if node.value.split(".")[0] in PACKAGES:
                names.add(node.value)
        elif isinstance(node, ast.Call) and _computed_import(node) and package:
            names |= {_module_name(f, root) for f in root.joinpath(*package.split(".")).rglob("*.py")}
    return frozenset(n for n in names if n)


@functools.cache
def closure(module: str, root: Path = ROOT) -> tuple[str, ...]:
    """Every project module that importing ``module`` can run (itself included), sorted."""
    seen: set[str] = set()
    todo = [module]
    while todo:
        name = todo.pop()
        parts = name.split(".")
        for i in range(1, len(parts) + 1):  # the module and the packages above it
            prefix = ".".join(parts[:i])
            if prefix in seen or parts[0] not in PACKAGES:
                continue
            path = module_file(prefix, root)
            if path is None:
                continue  # a name imported from a module, not a module
            seen.add(prefix)
            todo.extend(imported_names(path, root))
    return tuple(sorted(seen))
