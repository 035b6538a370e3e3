"""Strict reading of the small numeric CSV tables of a session folder (frames, poses, gripper)."""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np

from schemas.bounds import MAX_TRANSLATION_M
from schemas.errors import InputError

POSE_COLUMNS = ("timestamp_s", "tx", "ty", "tz", "qx", "qy", "qz", "qw")
QUATERNION_NORM_TOLERANCE = 1e-3
POSE_LIMITS = {c: (-MAX_TRANSLATION_M, MAX_TRANSLATION_M) for c in ("tx", "ty", "tz")} | {
    c: (-1.0 - QUATERNION_NORM_TOLERANCE, 1.0 + QUATERNION_NORM_TOLERANCE) for c in ("qx", "qy", "qz", "qw")
}
Limits = dict[str, tuple[float, float]]


def read_numeric_csv(
    path: Path, columns: tuple[str, ...], limits: Limits | None = None, cut_short: bool = False
) -> np.ndarray:
    """Rows of ``path`` as a (R, len(columns)) float64 array; the header must be exactly ``columns``.

    Every value must parse as a finite number, within ``limits[column]`` (``[low, high]``) if given;
    a column named ``timestamp_s`` must be strictly increasing. Blank rows are skipped. Errors name the
    file, the line (as in the file) and the column. ``cut_short``: the file's writer may have died
    mid-line, so a last line without its line end is left out.
    """
    return _read_numeric_csv(path, columns, limits or {}, cut_short)[0]


def _read_numeric_csv(
    path: Path, columns: tuple[str, ...], limits: Limits, cut_short: bool = False
) -> tuple[np.ndarray, list[int]]:
    """``read_numeric_csv``'s array and the file line of each of its rows."""
    if not path.is_file():
        raise InputError(path, "<file>", "missing")
    text = path.read_text()
    if cut_short and text and not text.endswith("\n"):
        text = text[: text.rfind("\n") + 1]
    rows = list(csv.reader(text.splitlines()))
    if not rows or tuple(c.strip() for c in rows[0]) != columns:
        got = ",".join(rows[0]) if rows else "<empty file>"
        raise InputError(path, "header", f"expected {','.join(columns)}, got {got}")
    body = [(line, r) for line, r in enumerate(rows[1:], start=2) if any(c.strip() for c in r)]
    if not body:
        raise InputError(path, "rows", "no data rows")
    out = _parse_clean(body, columns, limits)
    if out is None:
        out = _parse_naming_the_bad_cell(path, body, columns, limits)
    if "timestamp_s" in columns:
        bad = np.flatnonzero(np.diff(out[:, columns.index("timestamp_s")]) <= 0)
        if bad.size:
            line = body[int(bad[0]) + 1][0]
            raise InputError(path, f"line {line}.timestamp_s", "timestamps must be strictly increasing")
    return out, [line for line, _ in body]


def _parse_clean(
    body: list[tuple[int, list[str]]], columns: tuple[str, ...], limits: Limits
) -> np.ndarray | None:
    """The rows as (R, C) float64 in one vectorised parse, or None when any cell is missing, not a
    number, not finite or out of its limits (then ``_parse_naming_the_bad_cell`` finds it)."""
    try:
        out = np.array([row for _, row in body], dtype=np.float64)
    except ValueError:
        return None
    if out.shape != (len(body), len(columns)) or not np.isfinite(out).all():
        return None
    for j, column in enumerate(columns):
        low, high = limits.get(column, (-np.inf, np.inf))
        if not ((out[:, j] >= low) & (out[:, j] <= high)).all():
            return None
    return out


def _parse_naming_the_bad_cell(
    path: Path, body: list[tuple[int, list[str]]], columns: tuple[str, ...], limits: Limits
) -> np.ndarray:
    """The rows parsed cell by cell, raising ``InputError`` at the first bad one (file, line, column)."""
    out = np.empty((len(body), len(columns)))
    for i, (line, row) in enumerate(body):
        if len(row) != len(columns):
            raise InputError(path, f"line {line}", f"expected {len(columns)} values, got {len(row)}")
        for j, cell in enumerate(row):
            try:
                value = float(cell)
            except ValueError:
                raise InputError(path, f"line {line}.{columns[j]}", f"not a number: {cell!r}") from None
            if not np.isfinite(value):
                raise InputError(path, f"line {line}.{columns[j]}", f"not finite: {cell!r}")
            low, high = limits.get(columns[j], (-np.inf, np.inf))
            if not low <= value <= high:
                raise InputError(path, f"line {line}.{columns[j]}", f"{cell} is outside [{low:g}, {high:g}]")
            out[i, j] = value
    return out


def read_pose_csv(path: Path, cut_short: bool = False) -> np.ndarray:
    """A ``poses.csv`` (``POSE_COLUMNS``) as (R, 8) float64; every quaternion must be unit norm.
    ``cut_short`` as for ``read_numeric_csv``."""
    table, lines = _read_numeric_csv(path, POSE_COLUMNS, POSE_LIMITS, cut_short)
    norms = np.linalg.norm(table[:, 4:8], axis=1)
    bad = np.flatnonzero(np.abs(norms - 1.0) > QUATERNION_NORM_TOLERANCE)
    if bad.size:
        i = int(bad[0])
        raise InputError(path, f"line {lines[i]}.qx..qw", f"quaternion norm {norms[i]:.4f} is not 1")
    return table
