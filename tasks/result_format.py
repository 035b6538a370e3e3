"""The format of cached task results: data only (JSON and Arrow IPC), with a checksum that is checked
before a result is read.

Nothing in a result file can make the reader run code: a result is a JSON document of plain values,
our pydantic models and dataclasses (named by class, and only classes of UMIGen's own packages that
are already imported: nothing is imported to read one), and episodes, each an Arrow table in the
frames layout of DESIGN.md §6 (``storage.arrow_codec``) after the document. A file is::

    MAGIC · body · crc32(body) (4 bytes)      body = u64 len(json) · json · (u64 len(arrow) · arrow)*

``check`` verifies the checksum (the key store does, before Prefect reads a cached result:
``tasks.caching.CacheKeys``); ``loads`` refuses (``BadResultError``) a file whose framing, JSON, Arrow
data or types do not check, so a truncated, corrupted or planted file is never half read. The checksum
finds truncation and corruption (as in zip and PNG files); what makes a planted file harmless is that
the format holds nothing but data, so it needs no cryptographic digest (CRC-32 costs a third of
SHA-256 on a 50 MB branch result here: ``bench/result_format.py``).
"""

from __future__ import annotations

import dataclasses
import json
import sys
import zlib
from pathlib import Path
from typing import Any

import pyarrow as pa
from pydantic import BaseModel, ValidationError

from schemas.episode import Episode
from storage.arrow_codec import episode_from_tables, frames_table

MAGIC = b"umigen-result/1\n"
DIGEST = 4
OURS = ("schemas", "storage", "tasks", "umigen", "flows")
"""Packages whose (already imported) models and dataclasses a result may hold."""
META = b"umigen.meta_json"


class BadResultError(ValueError):
    """A result file that is not (or no longer) a complete result in this format."""


def dumps(value: Any) -> bytes:
    """``value`` as a result file (see the module); TypeError for a value it cannot hold. The file is
    written into one buffer of its final size (each array's bytes are copied once)."""
    tables: list[pa.Table] = []
    doc = json.dumps({"value": _encode(value, tables)}, separators=(",", ":")).encode()
    sizes = [_ipc_size(t) for t in tables]
    total = len(MAGIC) + 8 + len(doc) + sum(8 + n for n in sizes) + DIGEST
    buffer = pa.allocate_buffer(total)
    out = pa.FixedSizeBufferWriter(buffer)
    out.write(MAGIC + len(doc).to_bytes(8, "little") + doc)
    for table, size in zip(tables, sizes, strict=True):
        out.write(size.to_bytes(8, "little"))
        with pa.ipc.new_stream(out, table.schema) as writer:
            writer.write_table(table)
    view = memoryview(buffer)
    out.write(zlib.crc32(view[len(MAGIC) : total - DIGEST]).to_bytes(DIGEST, "little"))
    return buffer.to_pybytes()


def _ipc_size(table: pa.Table) -> int:
    counter = pa.MockOutputStream()
    with pa.ipc.new_stream(counter, table.schema) as writer:
        writer.write_table(table)
    return counter.size()


def _body(blob: bytes | memoryview) -> memoryview:
    view = memoryview(blob)
    if view[: len(MAGIC)] != MAGIC or len(view) < len(MAGIC) + DIGEST:
        raise BadResultError("not a umigen result file")
    return view[len(MAGIC) : len(view) - DIGEST]


def check(blob: bytes | memoryview) -> None:
    """``BadResultError`` unless ``blob`` is a result file whose checksum matches its content."""
    body = _body(blob)
    if zlib.crc32(body).to_bytes(DIGEST, "little") != memoryview(blob)[len(blob) - DIGEST :]:
        raise BadResultError("its checksum does not match its content (truncated or corrupted)")


def loads(blob: bytes) -> Any:
    """The value of a result file (see the module); ``BadResultError`` if it does not parse."""
    chunks = _chunks(_body(blob))
    try:
        doc = json.loads(bytes(chunks[0]))
        tables = [_table(c) for c in chunks[1:]]
        return _decode(doc["value"], tables)
    except (ValueError, KeyError, TypeError, IndexError, pa.ArrowException) as err:
        raise BadResultError(f"unreadable content ({type(err).__name__}: {err})") from None


def _chunks(body: memoryview) -> list[memoryview]:
    out, at = [], 0
    while at < len(body):
        size = int.from_bytes(body[at : at + 8], "little")
        if at + 8 + size > len(body):
            raise BadResultError("its framing runs past its end")
        out.append(body[at + 8 : at + 8 + size])
        at += 8 + size
    if not out:
        raise BadResultError("empty")
    return out


def _table(chunk: memoryview) -> pa.Table:
    table = pa.ipc.open_stream(pa.py_buffer(chunk)).read_all()
    table.validate(full=True)
    return table


def _name(cls: type) -> str:
    return f"{cls.__module__}:{cls.__qualname__}"


def _class(name: str) -> type:
    """A model or dataclass of one of ``OURS`` by ``module:qualname``, from modules already imported."""
    module, _, qualname = name.partition(":")
    if module.split(".")[0] not in OURS or module not in sys.modules:
        raise TypeError(f"{name}: not a class of an imported UMIGen module")
    obj: Any = sys.modules[module]
    for part in qualname.split("."):
        obj = getattr(obj, part)
    if not isinstance(obj, type) or not (issubclass(obj, BaseModel) or dataclasses.is_dataclass(obj)):
        raise TypeError(f"{name}: not a model or dataclass")
    return obj


def _encode(value: Any, tables: list[pa.Table]) -> Any:
    if value is None or isinstance(value, bool | int | float | str):
        return value
    if isinstance(value, Episode):
        table = frames_table(value)
        tables.append(table.replace_schema_metadata({META: value.meta.model_dump_json().encode()}))
        return {"$episode": len(tables) - 1}
    if isinstance(value, BaseModel):
        return {"$model": _name(type(value)), "json": value.model_dump(mode="json")}
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        fields = {f.name: _encode(getattr(value, f.name), tables) for f in dataclasses.fields(value)}
        return {"$dataclass": _name(type(value)), "fields": fields}
    if isinstance(value, Path):
        return {"$path": str(value)}
    if isinstance(value, list):
        return [_encode(v, tables) for v in value]
    if isinstance(value, tuple):
        return {"$tuple": [_encode(v, tables) for v in value]}
    if isinstance(value, dict):
        return {"$dict": [[_encode(k, tables), _encode(v, tables)] for k, v in value.items()]}
    raise TypeError(f"a cached result cannot hold a {type(value).__name__}")


def _decode(doc: Any, tables: list[pa.Table]) -> Any:
    if doc is None or isinstance(doc, bool | int | float | str):
        return doc
    if isinstance(doc, list):
        return [_decode(v, tables) for v in doc]
    if not isinstance(doc, dict) or len(doc) not in (1, 2):
        raise TypeError("not a value of this format")
    if "$episode" in doc:
        table = tables[doc["$episode"]]
        return episode_from_tables(table.schema.metadata[META].decode(), table.replace_schema_metadata(None))
    if "$model" in doc:
        try:
            return _class(doc["$model"]).model_validate(doc["json"])
        except ValidationError as err:
            raise TypeError(f"{doc['$model']}: {err.errors()[0]['msg']}") from None
    if "$dataclass" in doc:
        return _class(doc["$dataclass"])(**{k: _decode(v, tables) for k, v in doc["fields"].items()})
    if "$path" in doc:
        return Path(doc["$path"])
    if "$tuple" in doc:
        return tuple(_decode(v, tables) for v in doc["$tuple"])
    if "$dict" in doc:
        return {_decode(k, tables): _decode(v, tables) for k, v in doc["$dict"]}
    raise TypeError("not a value of this format")
