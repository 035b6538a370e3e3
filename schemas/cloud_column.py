"""How ``frames.lance`` holds a point cloud column (docs/datasets.md): one compressed frame per row.

A frame's (N, 6) cloud (xyz metres + rgb 0–255, float32) is stored as one binary value, lossless:

    b"UC2" · flags (1 byte) · points stored n (uint32) · bytes of the first block (uint32) ·
    blosc(lz4, bit shuffle) of [x₀…xₙ₋₁, y…, z…] float32 · blosc(lz4, bit shuffle) of [r…, g…, b…]
    (uint8 when every value is a whole number in 0–255, flag ``RGB_U8``; float32 otherwise)

Only the frame's real points are stored (n = its ``point_count``) when its padding rows are all +0.0,
as the contract writes them; a frame whose padding holds anything else is stored whole (n = N).
Reading puts the zero padding back, so a frame reads back bit for bit as written. The column's field metadata
names the layout (``CODEC``) and N (``POINTS``). A dataset written before (a ``fixed_size_list<float32>
[N*6]`` column) reads as before, and more episodes written into it keep its layout.

The camera-frame cloud repeats the base-frame one seen from the camera: it may be stored against it
(``encode(..., relative=(clouds, poses))``, flag ``PREDICTED``): its xyz as the bits XOR'ed with those
of the base cloud moved into the camera frame by the frame's ``T_base_cam`` (``predict``, elementwise
float64, so every machine computes it alike), mostly zero bits; its rgb omitted when equal to the base
cloud's (flag ``RGB_SAME``). Still lossless; reading it needs that frame's base cloud and pose (the
column's metadata names them: ``RELATIVE_KEY``).

Channel-major floats with bit shuffle, and rgb as bytes, are what compresses: on a VAO-generated
dataset the two cloud columns take 30 % of their fixed-size size (lz4 within 10 % of zstd's size at
2.5× its speed), and the training loader decodes them at a few per cent of its cost (``bench/disk.py``).
Each episode's checks and predictions are computed for all its frames at once. Storage writes and
reads the column; the policy's loader, which reads ``frames.lance`` directly, decodes it here too.
"""

from __future__ import annotations

import functools
import struct
from typing import Any, Protocol

import numpy as np
import pyarrow as pa
from numpy.typing import NDArray

from schemas.arrays import BoolArray, F32Array, FloatArray, I64Array, IntArray
from schemas.arrow import Field, field, list_size, list_slots, list_values

CODEC_KEY = b"umigen.codec"
POINTS_KEY = b"umigen.points"
CODEC = b"planar-blosc/2"
MAGIC = b"UC2"
RELATIVE_KEY = b"umigen.relative_to"
RGB_U8, PREDICTED, RGB_SAME = 1, 2, 4
_HEADER = struct.Struct("<3sBII")
CHANNELS = 6


class _Codec(Protocol):
    """What this layout asks of numcodecs' Blosc (which has no type annotations)."""

    def encode(self, buf: NDArray[Any]) -> bytes: ...

    def decode(self, buf: memoryview) -> bytes: ...


@functools.cache
def _blosc() -> _Codec:
    import numcodecs  # pyright: ignore[reportMissingTypeStubs]

    blosc = numcodecs.Blosc  # pyright: ignore[reportUnknownMemberType, reportUnknownVariableType]
    return blosc(cname="lz4", clevel=5, shuffle=blosc.BITSHUFFLE)  # pyright: ignore[reportUnknownMemberType, reportUnknownVariableType]


def cloud_field(name: str, points: int, relative_to: tuple[str, str] | None = None) -> Field:
    """The field of a cloud column of ``points`` points per frame in this layout; ``relative_to``:
    the base cloud and pose columns its frames may be stored against."""
    metadata = {CODEC_KEY: CODEC, POINTS_KEY: str(points).encode()}
    if relative_to is not None:
        metadata[RELATIVE_KEY] = ",".join(relative_to).encode()
    return pa.field(name, pa.binary(), metadata=metadata)


def relative_to(field: Field) -> tuple[str, str] | None:
    """The (base cloud, pose) columns a cloud column's frames may be stored against, if any."""
    value = (field.metadata or {}).get(RELATIVE_KEY)
    if not value:
        return None
    cloud, pose = value.decode().split(",")
    return cloud, pose


def predict(base_xyz: F32Array, poses: FloatArray) -> F32Array:
    """(T, N, 3) base-frame points seen from cameras at ``poses`` (T, 7) (``T_base_cam`` as xyz + qx
    qy qz qw): R^T (p - t) per frame, as float32. Elementwise float64 arithmetic (no BLAS), so every
    machine, and every batch of frames, computes the same bits."""
    pose = poses.astype(np.float64)
    x, y, z, w = (pose[:, i, None] for i in range(3, 7))
    R = (
        (1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)),
        (2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)),
        (2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)),
    )
    d = [base_xyz[..., i].astype(np.float64) - pose[:, i, None] for i in range(3)]
    seen = [R[0][j] * d[0] + R[1][j] * d[1] + R[2][j] * d[2] for j in range(3)]
    return np.stack(seen, -1).astype(np.float32)


def is_encoded(field: Field) -> bool:
    """Whether ``field`` is a cloud column in this layout (not a fixed-size list of floats); a column
    of another codec (a newer UMIGen's) is a ValueError naming it."""
    codec = (field.metadata or {}).get(CODEC_KEY)
    if codec is not None and codec != CODEC:
        raise ValueError(f"{field.name}: stored as {codec.decode()}, this version reads {CODEC.decode()}")
    return codec is not None


def field_points(field: Field) -> int:
    """Points per frame of a cloud column in either layout."""
    if is_encoded(field):
        return int((field.metadata or {})[POINTS_KEY])
    return list_size(field) // CHANNELS


def _stored_points(clouds: F32Array, counts: IntArray) -> I64Array:
    """Points stored per frame: its count when every padding row is +0.0, else all N."""
    N = clouds.shape[1]
    padding = np.arange(N)[None, :, None] >= counts[:, None, None]
    clean = ~((clouds.view(np.uint32) != 0) & padding).reshape(len(clouds), -1).any(axis=1)
    return np.where(clean & (counts < N), counts, N).astype(np.int64)


def encode(
    clouds: F32Array, counts: IntArray, relative: tuple[F32Array, FloatArray] | None = None
) -> pa.BinaryArray:
    """(T, N, 6) float32 clouds and their (T,) point counts → a binary array of T stored frames;
    ``relative``: the (T, N, 6) base clouds and (T, 7) poses to store them against (a frame whose
    pose is not finite is stored on its own)."""
    clouds = np.asarray(clouds, np.float32)
    T, N = clouds.shape[:2]
    stored = _stored_points(clouds, counts)
    real = np.arange(N)[None, :, None] < stored[:, None, None]
    xyz = clouds[..., :3].view(np.uint32).copy()
    rgb = np.ascontiguousarray(clouds[..., 3:])
    predicted: BoolArray = np.zeros(T, bool)
    same_rgb: BoolArray = np.zeros(T, bool)
    if relative is not None:
        base, poses = relative
        predicted = np.isfinite(poses).all(axis=1)
        xyz[predicted] ^= predict(base[predicted, :, :3], poses[predicted]).view(np.uint32)
        same = (rgb.view(np.uint32) == base[..., 3:].view(np.uint32)) | ~real
        same_rgb = predicted & same.reshape(T, -1).all(axis=1)
    whole = (~np.signbit(rgb) & (rgb <= 255) & (rgb == np.round(rgb))) | ~real
    as_bytes = whole.reshape(T, -1).all(axis=1)  # -0.0 would read back 0.0: not a whole byte
    rgb_u8 = np.where(as_bytes[:, None, None], rgb, 0).astype(np.uint8)
    out: list[bytes] = []
    for t in range(T):
        n = int(stored[t])
        flags = PREDICTED * predicted[t] | RGB_SAME * same_rgb[t] | RGB_U8 * as_bytes[t]
        first = _blosc().encode(np.ascontiguousarray(xyz[t, :n].T))  # arrays: shuffled by element size
        colours = rgb_u8[t, :n] if as_bytes[t] else rgb[t, :n]
        second = b"" if same_rgb[t] or n == 0 else _blosc().encode(np.ascontiguousarray(colours.T))
        out.append(_HEADER.pack(MAGIC, int(flags), n, len(first)) + first + second)
    return pa.array(out, pa.binary())


def _decode_frame(value: pa.Buffer, points: int, out: F32Array) -> tuple[int, int]:
    """A stored frame into ``out`` (``points`` × 6 float32, zeroed by the caller), a predicted one's
    xyz still as its stored bits, rgb not filled when the base cloud's; returns (flags, points n)."""
    magic, flags, n, first = _HEADER.unpack_from(value)
    if magic != MAGIC or n > points:
        raise ValueError(f"not a stored cloud frame of at most {points} points")
    if n == 0:
        return flags, n  # a frame without real points: all padding
    body = memoryview(value)[_HEADER.size :]
    out[:n, :3] = np.frombuffer(_blosc().decode(body[:first]), np.float32, 3 * n).reshape(3, n).T
    if not flags & RGB_SAME:
        rgb_type = np.uint8 if flags & RGB_U8 else np.float32
        out[:n, 3:] = np.frombuffer(_blosc().decode(body[first:]), rgb_type, 3 * n).reshape(3, n).T
    return flags, n


def decode(
    column: pa.Array[Any] | pa.ChunkedArray[Any],
    points: int,
    relative: tuple[F32Array, FloatArray] | None = None,
) -> F32Array:
    """A binary array of stored frames (no nulls) → (rows, points, 6) float32; ``relative``: the
    decoded (rows, N, 6) base clouds and (rows, 7) poses of frames stored against them."""
    out = np.zeros((len(column), points, CHANNELS), np.float32)
    chunks = column.chunks if isinstance(column, pa.ChunkedArray) else [column]
    values = (value.as_buffer() for chunk in chunks for value in chunk)
    flags, ns = (
        np.array([_decode_frame(v, points, out[row]) for row, v in enumerate(values)]).reshape(-1, 2).T
    )
    rows = np.flatnonzero(flags & PREDICTED)
    if len(rows) == 0:
        return out
    if relative is None:
        raise ValueError("frames stored against their base cloud, read without it")
    base, poses = relative
    real = np.arange(points)[None, :, None] < ns[rows, None, None]
    bits = out[rows, :, :3].view(np.uint32)
    bits ^= np.where(real, predict(base[rows, :, :3], poses[rows]).view(np.uint32), np.uint32(0))
    out[rows, :, :3] = bits.view(np.float32)
    same = (flags[rows] & RGB_SAME).astype(bool)
    out[rows[same], :, 3:] = np.where(real[same], base[rows[same], :, 3:], np.float32(0))
    return out


def fixed_rows(column: pa.ChunkedArray[Any], shape: tuple[int, ...]) -> F32Array | None:
    """A fixed-size list column → (rows, *shape) float32 (None when every row is null)."""
    if column.null_count == len(column):
        return None
    flat = list_values(column)
    return flat.astype(np.float32, copy=False).reshape(len(column), *shape)


def read(table: pa.Table, name: str, base: F32Array | None = None) -> F32Array | None:
    """The cloud column ``name`` of frame rows ``table``, either layout → (rows, N, 6) float32 (None
    when every row is null); a compact column stored against a base cloud and pose needs those
    columns in ``table`` too (``relative_to``), the base cloud decoded already if given as ``base``."""
    column, stored = table[name], field(table.schema, name)
    points = field_points(stored)
    if not is_encoded(stored):
        return fixed_rows(column, (points, CHANNELS))
    if column.null_count == len(column):
        return None
    names = relative_to(stored)
    if names is None or table[names[1]].null_count == table.num_rows:
        return decode(column, points)
    base = read(table, names[0]) if base is None else base
    poses = list_slots(table[names[1]]).reshape(-1, 7)  # a null pose's slots: NaN, unused
    return decode(column, points, (base, poses) if base is not None else None)
