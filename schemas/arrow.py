"""The pyarrow calls whose stubs leave a type unknown, each made once here with the type it returns.

pyarrow's stubs return and take a bare ``Field`` (its data type unknown) in a schema's methods, a
bare ``np.ndarray`` from ``to_numpy``, and leave ``Table.sort_by``'s options, the values of
``ListArray.from_arrays`` and ``FixedSizeListArray.from_arrays`` and the type arguments of a narrowed
``FixedSizeListType`` unknown: the ``# pyright: ignore`` below are those.
"""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any, Literal, TypeAlias, TypeVar, cast

import pyarrow as pa
from numpy.typing import NDArray

Field: TypeAlias = "pa.Field[pa.DataType]"
Order: TypeAlias = Literal["ascending", "descending"]
V = TypeVar("V")


def field(schema: pa.Schema, name: str) -> Field:
    """The field ``name`` of ``schema`` (KeyError when it has none)."""
    return schema.field(name)  # pyright: ignore[reportUnknownMemberType, reportUnknownVariableType]


def fields(schema: pa.Schema) -> Iterator[Field]:
    """The fields of ``schema``, in order."""
    for i in range(len(schema)):
        yield schema.field(i)  # pyright: ignore[reportUnknownMemberType]


def same_field(a: Field, b: Field) -> bool:
    """Whether ``a`` and ``b`` agree in name, type, nullability and metadata."""
    return a.equals(b, check_metadata=True)  # pyright: ignore[reportUnknownMemberType]


def list_size(field: Field) -> int:
    """The width of a fixed-size list column (TypeError naming it for another column)."""
    typ = field.type
    if not isinstance(typ, pa.FixedSizeListType):
        raise TypeError(f"column {field.name}: {typ}, not a fixed-size list")
    # isinstance leaves the type's arguments (its value type, its size: an int) unknown
    return typ.list_size  # pyright: ignore[reportUnknownMemberType, reportUnknownVariableType]


def to_numpy(column: pa.Array[Any] | pa.ChunkedArray[Any]) -> NDArray[Any]:
    """``column``'s values as a NumPy array (a copy where Arrow's layout needs one)."""
    return column.to_numpy(zero_copy_only=False)  # pyright: ignore[reportUnknownMemberType, reportUnknownVariableType]


def list_values(column: pa.ChunkedArray[Any]) -> NDArray[Any]:
    """The values of a list column's rows, concatenated, as a NumPy array."""
    lists = column.combine_chunks()
    if not isinstance(lists, pa.ListArray | pa.FixedSizeListArray):
        raise TypeError(f"{column.type}: not a list column")
    # isinstance leaves the type arguments unknown; flatten's values are those of the column's value type
    return to_numpy(lists.flatten())  # pyright: ignore[reportUnknownMemberType, reportUnknownArgumentType]


def list_slots(column: pa.ChunkedArray[Any]) -> NDArray[Any]:
    """Every value slot of a fixed-size list column's rows, a null row's (unspecified values) too, as a
    NumPy array of rows × width values."""
    lists = column.combine_chunks()
    if not isinstance(lists, pa.FixedSizeListArray):
        raise TypeError(f"{column.type}: not a fixed-size list column")
    known = cast("pa.FixedSizeListArray[Any, int]", lists)  # isinstance leaves its type arguments unknown
    width = known.type.list_size
    return to_numpy(known.values.slice(known.offset * width, len(known) * width))


def sort_by(table: pa.Table, keys: str | list[tuple[str, Order]]) -> pa.Table:
    """``table``'s rows sorted by column ``keys`` (ascending), or by ``(column, order)`` pairs."""
    return table.sort_by(keys)  # pyright: ignore[reportUnknownMemberType]


def fixed_size_lists(values: pa.Array[Any], width: int) -> pa.FixedSizeListArray[Any, int]:
    """``values`` as rows of ``width`` each."""
    return pa.FixedSizeListArray.from_arrays(values, width)  # pyright: ignore[reportUnknownMemberType, reportUnknownVariableType]


def lists(offsets: pa.Int32Array, values: pa.Array[Any]) -> pa.ListArray[Any]:
    """``values`` as rows, row ``i`` holding ``values[offsets[i]:offsets[i + 1]]``."""
    return pa.ListArray.from_arrays(offsets, values)  # pyright: ignore[reportUnknownMemberType]


def column_list(table: pa.Table, name: str, kind: type[V]) -> list[V]:
    """Column ``name`` of ``table`` as Python values of type ``kind`` (``str``, ``int``): ValueError
    naming the column when one is null or of another type."""
    values = table[name].to_pylist()
    out = [v for v in values if isinstance(v, kind)]
    if len(out) != len(values):
        raise ValueError(f"column {name}: a null or a value that is not {kind.__name__}")
    return out
