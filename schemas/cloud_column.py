"""How ``frames.lance`` holds a point cloud column (docs/datasets.md): one compressed frame per row.

A frame's (N, 6) cloud (xyz metres + rgb 0–255, float32) is stored as one binary value, lossless:

    b"UC1" · flags (1 byte) · points stored n (uint32, little-endian) · blosc(zstd, byte shuffle) of
    [x₀…xₙ₋₁, y…, z…] float32 then [r…, g…, b…] (uint8 when every value is a whole number in
    0–255, flag ``RGB_U8``; float32 otherwise)

Only the frame's real points are stored (n = its ``point_count``) when its padding rows are all +0.0,
as the contract writes them; a frame whose padding holds anything else is stored whole (n = N).
Reading puts the zero padding back, so a frame reads back bit for bit as written. The column's field metadata
names the layout (``CODEC``) and N (``POINTS``). A dataset written before (a ``fixed_size_list<float32>
[N*6]`` column) reads as before, and more episodes written into it keep its layout.

Channel-major floats with byte shuffle, and rgb as bytes, are what compresses: on a VAO-generated
dataset the two cloud columns take a third of their fixed-size size, and decoding every frame costs
less than Lance's own zstd (``bench/disk.py``). Storage writes and reads the column; the policy's
loader, which reads ``frames.lance`` directly, decodes it here too.
"""

from __future__ import annotations

import functools
import struct

import numpy as np
import pyarrow as pa

CODEC_KEY = b"umigen.codec"
POINTS_KEY = b"umigen.points"
CODEC = b"planar-blosc-zstd/1"
MAGIC = b"UC1"
RGB_U8 = 1
_HEADER = struct.Struct("<3sBI")
CHANNELS = 6


@functools.cache
def _blosc():
    import numcodecs

    return numcodecs.Blosc(cname="zstd", clevel=3, shuffle=numcodecs.Blosc.SHUFFLE)


def cloud_field(name: str, points: int, nullable: bool = True) -> pa.Field:
    """The field of a cloud column of ``points`` points per frame in this layout."""
    return pa.field(
        name, pa.binary(), nullable=nullable, metadata={CODEC_KEY: CODEC, POINTS_KEY: str(points).encode()}
    )


def is_encoded(field: pa.Field) -> bool:
    """Whether ``field`` is a cloud column in this layout (not a fixed-size list of floats)."""
    return (field.metadata or {}).get(CODEC_KEY) == CODEC


def field_points(field: pa.Field) -> int:
    """Points per frame of a cloud column in either layout."""
    if is_encoded(field):
        return int(field.metadata[POINTS_KEY])
    return field.type.list_size // CHANNELS


def encode_frame(cloud: np.ndarray, count: int) -> bytes:
    """One frame's (N, 6) float32 cloud, of which ``count`` leading points are real, as stored."""
    n = count if count < len(cloud) and not cloud[count:].view(np.uint32).any() else len(cloud)
    real = cloud[:n]
    xyz = np.ascontiguousarray(real[:, :3].T, dtype=np.float32)
    rgb = np.ascontiguousarray(real[:, 3:].T, dtype=np.float32)
    flags = 0
    whole = rgb.size and not np.signbit(rgb).any() and rgb.max() <= 255  # -0.0 would read back 0.0
    if whole and np.array_equal(rgb, np.round(rgb)):
        rgb, flags = rgb.astype(np.uint8), RGB_U8
    payload = _blosc().encode(xyz.tobytes() + rgb.tobytes())
    return _HEADER.pack(MAGIC, flags, n) + payload


def encode(clouds: np.ndarray, counts: np.ndarray) -> pa.Array:
    """(T, N, 6) float32 clouds and their (T,) point counts → a binary array of T stored frames."""
    return pa.array([encode_frame(c, int(k)) for c, k in zip(clouds, counts, strict=True)], pa.binary())


def decode_frame(value: bytes, points: int, out: np.ndarray) -> None:
    """A stored frame into ``out`` (``points`` × 6 float32, zeroed by the caller)."""
    magic, flags, n = _HEADER.unpack_from(value)
    if magic != MAGIC or n > points:
        raise ValueError(f"not a stored cloud frame of at most {points} points")
    raw = memoryview(_blosc().decode(memoryview(value)[_HEADER.size :]))
    xyz = np.frombuffer(raw, np.float32, 3 * n).reshape(3, n)
    rgb_type = np.uint8 if flags & RGB_U8 else np.float32
    rgb = np.frombuffer(raw, rgb_type, 3 * n, offset=12 * n).reshape(3, n)
    out[:n, :3] = xyz.T
    out[:n, 3:] = rgb.T


def decode(column: pa.Array | pa.ChunkedArray, points: int) -> np.ndarray:
    """A binary array of stored frames (no nulls) → (rows, points, 6) float32."""
    out = np.zeros((len(column), points, CHANNELS), np.float32)
    chunks = column.chunks if isinstance(column, pa.ChunkedArray) else [column]
    row = 0
    for chunk in chunks:
        for value in chunk:
            decode_frame(value.as_buffer(), points, out[row])
            row += 1
    return out
