"""Rewrite the golden files: ``python -m tests.golden.regenerate [NAME ...]`` (default: every case).

Each file is written beside its final name and moved into place once complete.
"""

from __future__ import annotations

import argparse
import os
import tempfile

import numpy as np

from tests.golden.cases import CASES, DATA, Case


def write_golden(case: Case) -> None:
    """``case``'s arrays into ``case.path``, atomically."""
    arrays = case.compute()
    DATA.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=DATA, prefix=f".{case.name}.", suffix=".npz")
    try:
        with os.fdopen(fd, "wb") as f:
            np.savez_compressed(f, **arrays)
        os.replace(tmp, case.path)
    except BaseException:
        os.unlink(tmp)
        raise


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description="Rewrite the golden files of tests/golden/cases.py.")
    parser.add_argument("names", nargs="*", help=f"cases to rewrite (default: all of {', '.join(CASES)})")
    names = parser.parse_args(argv).names or list(CASES)
    unknown = [n for n in names if n not in CASES]
    if unknown:
        parser.error(f"unknown case {unknown[0]!r} (known: {', '.join(CASES)})")
    for name in names:
        write_golden(CASES[name])
        print(f"{CASES[name].path.relative_to(DATA.parents[2])}: {CASES[name].path.stat().st_size} bytes")


if __name__ == "__main__":
    main()
