"""Cache keys from content, stable across processes, and where cached results live.

A task's key is ``sha256`` over (a) its inputs hashed by CONTENT, never by pickle: a pydantic model by
its class and ``model_dump_json()``, an ``Episode`` by ``storage``'s content hash (metadata + array
bytes), a numpy array by dtype, shape and bytes, a ``Path`` by the bytes of the file or of every file
under the folder (dot-files skipped), containers element by element; an object with a
``cache_fingerprint()`` method by what it returns (to leave out what does not change the result);
anything else is refused rather than guessed; (b) the task function's source (Prefect's TASK_SOURCE);
(c) the source files of every project module the task's module imports, followed through the project
(``tasks.imports``: lazy imports and modules named for ``require`` too), so changing the algorithm, a
schema's default or a reader invalidates its cached results too.

Results are data, never code: ``tasks.result_format`` (JSON and Arrow, with a checksum) in
``<results>/results``, beside the small metadata record that Prefect looks cache keys up in, under
``<results>/keys``. ``<results>`` is ``$UMIGEN_RESULTS_DIR`` or ``~/.umigen/results``; a flow binds
another with ``bind``. The key store checks a record before Prefect trusts it (``CacheKeys``): a
record of another serializer, or whose result is missing, truncated or corrupted, is reported once
(``CacheWarning``) and counts as absent, so the task runs again and its new result replaces the bad
one; a record names its result in the results folder as it is now (copied or moved, it still works).
"""

from __future__ import annotations

import contextlib
import contextvars
import dataclasses
import functools
import hashlib
import json
import os
import shutil
import threading
import uuid
import warnings
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any, Literal

import numpy as np
from prefect import Task
from prefect.cache_policies import TASK_SOURCE, CachePolicy
from prefect.context import TaskRunContext
from prefect.filesystems import LocalFileSystem
from prefect.serializers import Serializer
from pydantic import BaseModel

from schemas.episode import Episode
from storage.write import content_hash
from tasks import result_format
from tasks.imports import ROOT, closure, module_file
from umigen.io.atomic import write_atomic

RESULTS_ENV = "UMIGEN_RESULTS_DIR"
KEY_FORMAT = b"umigen-cache-key/1"


def results_dir(explicit: Path | str | None = None) -> Path:
    """Where cached task results live: ``explicit``, else ``$UMIGEN_RESULTS_DIR``, else ~/.umigen/results."""
    if explicit:
        return Path(explicit).expanduser().resolve()
    env = os.environ.get(RESULTS_ENV)
    return Path(env).expanduser().resolve() if env else Path.home() / ".umigen" / "results"


def _chunk(h: Any, tag: bytes, data: bytes) -> None:
    h.update(tag + len(data).to_bytes(8, "little") + data)


def _feed_path(h: Any, path: Path) -> None:
    if path.is_file():
        _feed_file(h, path)
    elif path.is_dir():
        files = sorted(p for p in path.rglob("*") if p.is_file() and not _hidden(p.relative_to(path)))
        _chunk(h, b"D", str(len(files)).encode())  # so an empty folder still counts as a value
        for f in files:
            _chunk(h, b"n", f.relative_to(path).as_posix().encode())
            _feed_file(h, f)
    else:
        _chunk(h, b"?", str(path).encode())


def _hidden(rel: Path) -> bool:
    return any(part.startswith(".") or part == "__pycache__" for part in rel.parts)


def _feed_file(h: Any, path: Path) -> None:
    inner = hashlib.sha256()
    with path.open("rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            inner.update(block)
    _chunk(h, b"f", inner.digest())


def _feed(h: Any, value: Any) -> None:
    if value is None:
        _chunk(h, b"0", b"")
    elif callable(getattr(value, "cache_fingerprint", None)):
        _chunk(h, b"c", value.cache_fingerprint().encode())
    elif isinstance(value, BaseModel):
        _chunk(h, b"m", f"{type(value).__module__}.{type(value).__qualname__}".encode())
        _chunk(h, b"j", value.model_dump_json().encode())
    elif isinstance(value, Episode):
        _chunk(h, b"e", episode_hash(value).encode())
    elif isinstance(value, np.ndarray):
        _chunk(h, b"a", f"{value.dtype.str}{value.shape}".encode())
        data = np.ascontiguousarray(value).data
        h.update(b"b" + data.nbytes.to_bytes(8, "little"))
        h.update(data)
    elif isinstance(value, Path):
        _feed_path(h, value)
    elif isinstance(value, bool | int | float | str | bytes):
        _chunk(h, type(value).__name__.encode(), value if isinstance(value, bytes) else repr(value).encode())
    elif isinstance(value, list | tuple):
        _chunk(h, b"l", str(len(value)).encode())
        for item in value:
            _feed(h, item)
    elif isinstance(value, dict):
        _chunk(h, b"d", str(len(value)).encode())
        for key in sorted(value, key=lambda k: (type(k).__name__, str(k))):
            _feed(h, key)  # by type and value: {1: x} and {"1": x} differ
            _feed(h, value[key])
    else:
        raise TypeError(f"no content hash for a {type(value).__name__}: give it a cache_fingerprint()")


_episode_hashes: contextvars.ContextVar[dict[int, tuple[Episode, str]] | None] = contextvars.ContextVar(
    "umigen_episode_hashes", default=None
)


def episode_hash(episode: Episode) -> str:
    """``storage``'s content hash of ``episode``, computed once per ``remembering_hashes`` block."""
    memo = _episode_hashes.get()
    if memo is None:
        return content_hash(episode)
    hit = memo.get(id(episode))
    if hit is None or hit[0] is not episode:
        hit = memo[id(episode)] = (episode, content_hash(episode))
    return hit[1]


@contextlib.contextmanager
def remembering_hashes() -> Iterator[None]:
    """Within the block, ``episode_hash`` hashes each episode object once (an enclosing block's memo is
    kept: a flow opens one around a task call, so the task's key and its body share the hashes). The
    episodes must not change inside the block."""
    if _episode_hashes.get() is not None:
        yield
        return
    token = _episode_hashes.set({})
    try:
        yield
    finally:
        _episode_hashes.reset(token)


def fingerprint(*values: Any) -> str:
    """The content hash (hex sha256) of ``values``, equal in every process for equal content."""
    h = hashlib.sha256(KEY_FORMAT)
    for value in values:
        _feed(h, value)
    return h.hexdigest()


@functools.cache
def code_digest(module: str, root: Path = ROOT) -> str:
    """Hash of the sources of every project module that importing ``module`` runs
    (``tasks.imports.closure``), from the checkout at ``root``."""
    h = hashlib.sha256(b"code/2")
    for name in closure(module, root):
        path = module_file(name, root)
        assert path is not None
        _chunk(h, b"n", name.encode())
        _feed_file(h, path)
    return h.hexdigest()


def code_version(task: Task) -> str:
    """``umigen-<version>+<digest of the code task runs>``: the code version recorded in lineage."""
    from umigen import __version__

    return f"umigen-{__version__}+{code_digest(task.fn.__module__)[:12]}"


@dataclasses.dataclass
class ContentInputs(CachePolicy):
    """Key from the task's inputs hashed by content (module docstring); ``exclude`` names are left out."""

    exclude: tuple[str, ...] = ()

    def compute_key(
        self,
        task_ctx: TaskRunContext,
        inputs: dict[str, Any],
        flow_parameters: dict[str, Any],
        **kwargs: Any,
    ) -> str | None:
        return fingerprint({k: v for k, v in (inputs or {}).items() if k not in self.exclude})


@dataclasses.dataclass
class WhileOutputHolds(CachePolicy):
    """The key of ``inner``, for a task whose output lives outside Prefect (files, a dataset): its
    cached result is reused only while ``holds(inputs)`` says that output is still there; otherwise
    (deleted, restored to an older version) the key gets a fresh salt and the task runs again. It must
    be the task's outermost policy: the key it checks the key store for is the task's final key."""

    inner: CachePolicy | None = None
    holds: Callable[[dict[str, Any]], bool] | None = None

    def compute_key(
        self,
        task_ctx: TaskRunContext,
        inputs: dict[str, Any],
        flow_parameters: dict[str, Any],
        **kwargs: Any,
    ) -> str | None:
        assert self.inner is not None and self.holds is not None
        with remembering_hashes():
            key = self.inner.compute_key(task_ctx, inputs, flow_parameters, **kwargs)
            if key is None or not self._recorded(key) or self.holds(inputs):
                return key
        return fingerprint(key, "redo", uuid.uuid4().hex)

    def _recorded(self, key: str) -> bool:
        """Whether the key store (a local folder) holds a record under ``key``."""
        return isinstance(self.key_storage, CacheKeys) and self.key_storage._resolve_path(key).is_file()


@dataclasses.dataclass
class CodeVersion(CachePolicy):
    """Key from the sources of every project module the task's module runs (``code_digest``): its
    imports, followed through the project, so no module it uses is left out by hand."""

    def compute_key(
        self,
        task_ctx: TaskRunContext,
        inputs: dict[str, Any],
        flow_parameters: dict[str, Any],
        **kwargs: Any,
    ) -> str | None:
        return code_digest(task_ctx.task.fn.__module__)


class DataSerializer(Serializer):
    """Results in ``tasks.result_format``: data only, checked on read."""

    type: Literal["umigen-data"] = "umigen-data"

    def dumps(self, obj: Any) -> bytes:
        return result_format.dumps(obj)

    def loads(self, blob: bytes) -> Any:
        return result_format.loads(blob)


class CacheWarning(UserWarning):
    """A cached result could not be used (it is computed again)."""


class CacheKeys(LocalFileSystem):
    """The key store (Prefect's result metadata records) of the results in the folder ``results``.

    Records are read and written in the key folder by their name only, each written whole (a
    temporary file, then renamed). A record is given to Prefect only when its serializer is ours and
    its result file checks (``tasks.result_format``), with the result's location set to ``results``
    (so a copied or moved results folder is read where it is now); otherwise it is reported once
    (``CacheWarning``) and counts as absent: ``read_path`` raises, which Prefect takes as no record,
    so the task runs again and writes a good one."""

    _block_type_name = "UMIGen cache keys"
    results: str

    @property
    def folder(self) -> Path:
        """The key folder."""
        return Path(self.basepath or ".").expanduser().resolve()

    def _resolve_path(self, path: str) -> Path:
        return self.folder if path is None else self.folder / Path(path).name

    def read_path(self, path: str, _sync: bool = True) -> bytes:
        where = self._resolve_path(path)
        try:
            record = json.loads(where.read_bytes())
            if record.get("serializer", {}).get("type") != DataSerializer().type:
                other = record.get("serializer")
                raise result_format.BadResultError(f"written by another serializer ({other})")
            result = Path(self.results) / Path(str(record["storage_key"])).name
            _check_result(result)
        except FileNotFoundError:
            raise
        except (OSError, ValueError, KeyError, AttributeError, result_format.BadResultError) as err:
            _report(where, err)
            raise ValueError(f"{where}: unusable cached result: {err}") from None
        return json.dumps({**record, "storage_key": str(result), "storage_block_id": None}).encode()

    async def aread_path(self, path: str) -> bytes:
        return self.read_path(path)

    def write_path(self, path: str, content: bytes, _sync: bool = True) -> str:
        return str(write_atomic(self._resolve_path(path), content))

    async def awrite_path(self, path: str, content: bytes) -> str:
        return self.write_path(path, content)


_checked: dict[tuple[str, int, int, int], str | None] = {}
"""(result file, inode, size, mtime) → why its record is unusable (None: usable), once per process."""
_checked_lock = threading.Lock()


def _check_result(path: Path) -> None:
    """``result_format.check`` of the file at ``path``, remembered by its identity."""
    st = path.stat()
    key = (str(path), st.st_ino, st.st_size, st.st_mtime_ns)
    with _checked_lock:
        known = key in _checked
        why = _checked.get(key)
    if not known:
        try:
            result_format.check(path.read_bytes())
            why = None
        except result_format.BadResultError as err:
            why = str(err)
        with _checked_lock:
            _checked[key] = why
    if why is not None:
        raise result_format.BadResultError(why)


_reported: set[str] = set()


def _report(record: Path, err: BaseException) -> None:
    """Warn once per process and record that the cached result of ``record`` is recomputed."""
    message = f"{record}: cached result not used ({err}); computing it again"
    if message not in _reported:
        _reported.add(message)
        warnings.warn(message, CacheWarning, stacklevel=2)


def _stores(root: Path) -> tuple[Path, CacheKeys]:
    """Where the results under ``root`` live, and their key store."""
    results = root / "results"
    return results, CacheKeys(basepath=str(root / "keys"), results=str(results))


def cached(
    exclude: tuple[str, ...] = (),
    holds: Callable[[dict[str, Any]], bool] | None = None,
) -> dict[str, Any]:
    """``@task`` options of a cached task: key from the inputs by content (less ``exclude``), the task
    source and the code it runs (``CodeVersion``), reused only while ``holds(inputs)`` (if given);
    ``tasks.result_format`` results; the default results dir."""
    policy = ContentInputs(exclude=exclude) + TASK_SOURCE + CodeVersion()
    if holds is not None:
        policy = WhileOutputHolds(inner=policy, holds=holds)
    results, keys = _stores(results_dir())
    return {
        "cache_policy": policy.configure(key_storage=keys),
        "persist_result": True,
        "result_serializer": DataSerializer(),
        "result_storage": results,
    }


@dataclasses.dataclass(frozen=True)
class Cleaned:
    """What ``clean`` removed: result files and cache key records, and their bytes."""

    results: int
    keys: int
    bytes: int


def clean(results: Path | str | None = None) -> Cleaned:
    """Remove every cached task result under ``results_dir(results)`` and its key records (the
    records first: a record whose result is gone counts as absent, so a run meanwhile recomputes).
    The datasets the results were written into are left alone; the next runs compute again."""
    root = results_dir(results)
    folders, keys = _stores(root)
    counts, total = {}, 0
    for name, folder in (("keys", keys.folder), ("results", folders)):
        files = [f for f in folder.rglob("*") if f.is_file()] if folder.is_dir() else []
        total += sum(f.stat().st_size for f in files)
        counts[name] = len(files)
        shutil.rmtree(folder, ignore_errors=True)
    return Cleaned(counts["results"], counts["keys"], total)


def bind(task: Task, results: Path | str | None) -> Task:
    """``task`` with its results and cache keys under ``results`` (None: the default dir)."""
    results_folder, keys = _stores(results_dir(results))
    policy = task.cache_policy
    if not isinstance(policy, CachePolicy):
        raise TypeError(f"task {task.name} has no cache policy to bind")
    return task.with_options(result_storage=results_folder, cache_policy=policy.configure(key_storage=keys))
