"""The Lance calls whose annotations name pandas (``asof``, ``ReaderLike``), which is not installed, so
that a type checker sees those parameters as unknown: each made once here, with the types it returns.

Lance's ``LanceDataset`` derives from ``pa.dataset.Dataset`` spelled through ``import pyarrow as pa``,
which pyarrow's stubs do not resolve: its base class is unknown to a type checker, and so is an
attribute of a class (a dataclass field) declared as a ``LanceDataset``. Classes that hold one assign
it in ``__init__`` instead (``storage.read.Version``).
"""

from __future__ import annotations

import dataclasses

import lance
import lance.fragment
import pyarrow as pa
from lance.dataset import MergeInsertBuilder

from storage.location import storage_options


def open_table(uri: str, version: int | str | None = None) -> lance.LanceDataset:
    """The Lance table at ``uri`` (a folder or an object-store URI) at ``version`` (None: the latest)."""
    # unknown to pyright: the type of ``asof`` (pandas.Timestamp)
    return lance.dataset(uri, version=version, storage_options=storage_options(uri))  # pyright: ignore[reportUnknownMemberType]


def with_properties(txn: lance.Transaction, props: dict[str, str]) -> lance.Transaction:
    """``txn`` with ``props`` added to its transaction properties."""
    return dataclasses.replace(txn, transaction_properties={**(txn.transaction_properties or {}), **props})


def create_transaction(uri: str, table: pa.Table) -> lance.Transaction:
    """The uncommitted transaction creating the table at ``uri`` that holds ``table``."""
    # unknown to pyright: the pandas member of the type of ``data`` (lance.types.ReaderLike)
    return lance.fragment.write_fragments(  # pyright: ignore[reportUnknownMemberType]
        table, uri, mode="create", return_transaction=True, storage_options=storage_options(uri)
    )


def merge_transaction(
    builder: MergeInsertBuilder, rows: pa.Table, props: dict[str, str]
) -> lance.Transaction:
    """The uncommitted transaction of the merge-insert ``builder`` of ``rows``, with ``props``."""
    # unknown to pyright: the pandas member of the type of ``data_obj`` (lance.types.ReaderLike)
    txn, _ = builder.execute_uncommitted(rows)  # pyright: ignore[reportUnknownMemberType]
    return with_properties(txn, props)
