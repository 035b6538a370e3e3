"""How ``frames.lance`` holds a point cloud column (docs/datasets.md): one compressed frame per row.

A frame's (N, 6) cloud (xyz metres + rgb 0–255, float32) is stored as one binary value, lossless:

    b"UC2" · flags (1 byte) · points stored n (uint32) · bytes of the first block (uint32) ·
    blosc(zstd, bit shuffle) of [x₀…xₙ₋₁, y…, z…] float32 · blosc(zstd, bit shuffle) of [r…, g…, b…]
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
dataset the two cloud columns take a quarter of their fixed-size size, and decoding adds a few per
cent to the training loader (``bench/disk.py``). Storage writes and reads the column; the policy's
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
MAGIC = b"UC2"
RELATIVE_KEY = b"umigen.relative_to"
RGB_U8, PREDICTED, RGB_SAME = 1, 2, 4
_HEADER = struct.Struct("<3sBII")
CHANNELS = 6


@functools.cache
def _blosc():
    import numcodecs

    return numcodecs.Blosc(cname="zstd", clevel=3, shuffle=numcodecs.Blosc.BITSHUFFLE)


def cloud_field(name: str, points: int, relative_to: tuple[str, str] | None = None) -> pa.Field:
    """The field of a cloud column of ``points`` points per frame in this layout; ``relative_to``:
    the base cloud and pose columns its frames may be stored against."""
    metadata = {CODEC_KEY: CODEC, POINTS_KEY: str(points).encode()}
    if relative_to is not None:
        metadata[RELATIVE_KEY] = ",".join(relative_to).encode()
    return pa.field(name, pa.binary(), metadata=metadata)


def relative_to(field: pa.Field) -> tuple[str, str] | None:
    """The (base cloud, pose) columns a cloud column's frames may be stored against, if any."""
    value = (field.metadata or {}).get(RELATIVE_KEY)
    return tuple(value.decode().split(",")) if value else None  # type: ignore[return-value]


def predict(base_xyz: np.ndarray, pose: np.ndarray) -> np.ndarray:
    """(n, 3) base-frame points seen from a camera at ``pose`` (T_base_cam as xyz + qx qy qz qw):
    R^T (p - t), in float64 elementwise arithmetic (no BLAS: the same bits on every machine), as
    float32."""
    t, (x, y, z, w) = pose[:3].astype(np.float64), pose[3:].astype(np.float64)
    R = (
        (1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)),
        (2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)),
        (2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)),
    )
    d = [base_xyz[:, i].astype(np.float64) - t[i] for i in range(3)]
    return np.stack([R[0][j] * d[0] + R[1][j] * d[1] + R[2][j] * d[2] for j in range(3)], 1).astype(
        np.float32
    )


def is_encoded(field: pa.Field) -> bool:
    """Whether ``field`` is a cloud column in this layout (not a fixed-size list of floats)."""
    return (field.metadata or {}).get(CODEC_KEY) == CODEC


def field_points(field: pa.Field) -> int:
    """Points per frame of a cloud column in either layout."""
    if is_encoded(field):
        return int(field.metadata[POINTS_KEY])
    return field.type.list_size // CHANNELS


def encode_frame(
    cloud: np.ndarray, count: int, base: np.ndarray | None = None, pose: np.ndarray | None = None
) -> bytes:
    """One frame's (N, 6) float32 cloud, of which ``count`` leading points are real, as stored;
    against the frame's ``base`` cloud and ``pose`` when both are given (see the module)."""
    n = count if count < len(cloud) and not cloud[count:].view(np.uint32).any() else len(cloud)
    real = cloud[:n]
    xyz = np.ascontiguousarray(real[:, :3].T, dtype=np.float32)
    rgb = np.ascontiguousarray(real[:, 3:].T, dtype=np.float32)
    flags = 0
    if base is not None and pose is not None and np.isfinite(pose).all():
        xyz = xyz.view(np.uint32) ^ np.ascontiguousarray(predict(base[:n, :3], pose).T).view(np.uint32)
        flags |= PREDICTED
        if rgb.tobytes() == np.ascontiguousarray(base[:n, 3:].T, dtype=np.float32).tobytes():
            rgb, flags = rgb[:, :0], flags | RGB_SAME
    whole = rgb.size and not np.signbit(rgb).any() and rgb.max() <= 255  # -0.0 would read back 0.0
    if whole and np.array_equal(rgb, np.round(rgb)):
        rgb, flags = rgb.astype(np.uint8), flags | RGB_U8
    first = _blosc().encode(xyz)  # arrays, not bytes: the shuffle works on their element size
    return _HEADER.pack(MAGIC, flags, n, len(first)) + first + _blosc().encode(rgb)


def encode(
    clouds: np.ndarray, counts: np.ndarray, relative: tuple[np.ndarray, np.ndarray] | None = None
) -> pa.Array:
    """(T, N, 6) float32 clouds and their (T,) point counts → a binary array of T stored frames;
    ``relative``: the (T, N, 6) base clouds and (T, 7) poses to store them against."""
    bases, poses = relative if relative is not None else ([None] * len(clouds), [None] * len(clouds))
    frames = zip(clouds, counts, bases, poses, strict=True)
    return pa.array([encode_frame(c, int(k), b, p) for c, k, b, p in frames], pa.binary())


def decode_frame(
    value: bytes, points: int, out: np.ndarray, base: np.ndarray | None = None, pose: np.ndarray | None = None
) -> None:
    """A stored frame into ``out`` (``points`` × 6 float32, zeroed by the caller); a frame stored
    against a base cloud needs that ``base`` (decoded) and ``pose``."""
    magic, flags, n, first = _HEADER.unpack_from(value)
    if magic != MAGIC or n > points:
        raise ValueError(f"not a stored cloud frame of at most {points} points")
    if n == 0:
        return  # a frame without real points: all padding
    body = memoryview(value)[_HEADER.size :]
    xyz = np.frombuffer(_blosc().decode(body[:first]), np.float32, 3 * n).reshape(3, n)
    if flags & PREDICTED:
        if base is None or pose is None:
            raise ValueError("a frame stored against its base cloud, read without it")
        xyz = xyz.view(np.uint32) ^ np.ascontiguousarray(predict(base[:n, :3], pose).T).view(np.uint32)
        xyz = xyz.view(np.float32)
    out[:n, :3] = xyz.T
    if flags & RGB_SAME:
        out[:n, 3:] = base[:n, 3:]
        return
    rgb_type = np.uint8 if flags & RGB_U8 else np.float32
    out[:n, 3:] = np.frombuffer(_blosc().decode(body[first:]), rgb_type, 3 * n).reshape(3, n).T


def decode(
    column: pa.Array | pa.ChunkedArray, points: int, relative: tuple[np.ndarray, np.ndarray] | None = None
) -> np.ndarray:
    """A binary array of stored frames (no nulls) → (rows, points, 6) float32; ``relative``: the
    decoded (rows, N, 6) base clouds and (rows, 7) poses of frames stored against them."""
    out = np.zeros((len(column), points, CHANNELS), np.float32)
    chunks = column.chunks if isinstance(column, pa.ChunkedArray) else [column]
    values = (value.as_buffer() for chunk in chunks for value in chunk)
    if relative is None:
        for row, value in enumerate(values):
            decode_frame(value, points, out[row])
    else:
        for row, value in enumerate(values):
            decode_frame(value, points, out[row], relative[0][row], relative[1][row])
    return out


def read(table: pa.Table, name: str) -> np.ndarray | None:
    """The cloud column ``name`` of frame rows ``table``, either layout → (rows, N, 6) float32 (None
    when every row is null); a compact column stored against a base cloud and pose needs those
    columns in ``table`` too (``relative_to``)."""
    column, field = table[name], table.schema.field(name)
    if column.null_count == len(column):
        return None
    points = field_points(field)
    if not is_encoded(field):
        flat = column.combine_chunks().flatten().to_numpy(zero_copy_only=False)
        return flat.astype(np.float32, copy=False).reshape(len(column), points, CHANNELS)
    names = relative_to(field)
    if names is None or table[names[1]].null_count == table.num_rows:
        return decode(column, points)
    base, poses = read(table, names[0]), table[names[1]].combine_chunks()
    values = poses.values.slice(poses.offset * 7, len(poses) * 7)  # a null pose's slots: NaN, unused
    return decode(column, points, (base, values.to_numpy(zero_copy_only=False).reshape(-1, 7)))
