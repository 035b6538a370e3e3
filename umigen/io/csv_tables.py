"""Strict reading of the small numeric CSV tables of a session folder (frames, poses, gripper)."""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np

from schemas.errors import InputError


def read_numeric_csv(path: Path, columns: tuple[str, ...]) -> np.ndarray:
    """Rows of ``path`` as a (R, len(columns)) float64 array; the header must be exactly ``columns``.

    Every value must parse as a finite number; a first column named ``timestamp_s`` must be strictly
    increasing. Errors name the file, the row and the column.
    """
    if not path.is_file():
        raise InputError(path, "<file>", "missing")
    with path.open(newline="") as fh:
        rows = list(csv.reader(fh))
    if not rows or tuple(c.strip() for c in rows[0]) != columns:
        got = ",".join(rows[0]) if rows else "<empty file>"
        raise InputError(path, "header", f"expected {','.join(columns)}, got {got}")
    body = [r for r in rows[1:] if any(c.strip() for c in r)]
    if not body:
        raise InputError(path, "rows", "no data rows")
    out = np.empty((len(body), len(columns)))
    for i, row in enumerate(body, start=2):
        if len(row) != len(columns):
            raise InputError(path, f"line {i}", f"expected {len(columns)} values, got {len(row)}")
        for j, cell in enumerate(row):
            try:
                value = float(cell)
            except ValueError:
                raise InputError(path, f"line {i}.{columns[j]}", f"not a number: {cell!r}") from None
            if not np.isfinite(value):
                raise InputError(path, f"line {i}.{columns[j]}", f"not finite: {cell!r}")
            out[i - 2, j] = value
    if columns[0] == "timestamp_s":
        bad = np.flatnonzero(np.diff(out[:, 0]) <= 0)
        if bad.size:
            line = int(bad[0]) + 3
            raise InputError(path, f"line {line}.timestamp_s", "timestamps must be strictly increasing")
    return out
