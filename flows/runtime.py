"""How the ``umigen`` command runs flows: Prefect's settings, the temporary API server, task runners.

Without ``PREFECT_API_URL`` Prefect starts a temporary ("ephemeral") API server on the first API call,
after the caller has imported everything, and waits 5–16 s here for it: most of that is the server
process importing Prefect's API. ``start_temporary_server`` starts that same server (Prefect's own
command line) as the command's very first step, so its start-up overlaps the command's imports, input
checks and job loading instead of following them; it stops when the command exits (or dies: the child
gets SIGTERM when its parent does). With ``PREFECT_API_URL`` set, the configured server is used.

A flow run killed with its process (SIGKILL, a lost machine) never reports its end and would show as
RUNNING forever on a lasting server. Every flow of ours starts with ``claim_run``: it records which
process runs it (``infrastructure_pid``, ``host:pid`` as Prefect's runner writes it) and marks Crashed
the RUNNING flow runs recorded on this host whose process is gone.

A local Dask cluster serves no dashboard: its scheduler's HTTP server (health checks only) listens
on a free port of 127.0.0.1, never on :8787 (``dashboard_address=None`` alone still binds it there).
"""

from __future__ import annotations

import atexit
import contextlib
import importlib.util
import logging
import os
import signal
import socket
import subprocess
import sys
import tempfile
import time
from collections.abc import Coroutine
from pathlib import Path
from typing import Any, TypeVar

from tasks.processes import die_with_parent

T = TypeVar("T")

QUIET_ENV = {
    "PREFECT_SERVER_ANALYTICS_ENABLED": "false",
    "PREFECT_LOGGING_HANDLERS_CONSOLE_LEVEL": "CRITICAL",
    "PREFECT_LOGGING_HANDLERS_CONSOLE_FLOW_RUNS_LEVEL": "CRITICAL",
    "PREFECT_LOGGING_HANDLERS_CONSOLE_TASK_RUNS_LEVEL": "CRITICAL",
    "UMIGEN_ROBOSUITE_LOG_LEVEL": "ERROR",
}
"""Defaults the command sets (an explicit environment wins): no telemetry calls; Prefect's console
logs and robosuite's warnings (``umigen.sim``) off, since the command prints its own progress and
one-line errors (``--verbose`` keeps them)."""
VERBOSE_KEEPS = ("PREFECT_LOGGING", "UMIGEN_ROBOSUITE_LOG_LEVEL")

SERVER_START_TIMEOUT_S = 120.0


QUIET_LOGGERS = ("robosuite_logs",)
"""Libraries' own console loggers the command keeps off the terminal unless ``--verbose``: robosuite's
import-time warnings (no private macro file, robosuite_models, mink) and controller notes."""


def synchronous(value: T | Coroutine[Any, Any, T]) -> T:
    """What a Prefect call made from synchronous code returned: its value (Prefect's "sync compatible"
    functions are typed as returning either it or a coroutine)."""
    if isinstance(value, Coroutine):
        value.close()
        raise TypeError("a Prefect call made from synchronous code returned a coroutine")
    return value


def configure_prefect(verbose: bool) -> None:
    """Set the command's Prefect defaults in the environment, before Prefect is imported, and keep the
    ``QUIET_LOGGERS`` quiet unless ``verbose`` (set before the library is imported, which keeps it)."""
    for key, value in QUIET_ENV.items():
        if verbose and key.startswith(VERBOSE_KEEPS):
            continue
        os.environ.setdefault(key, value)
    for name in QUIET_LOGGERS:
        logger = logging.getLogger(name)
        logger.removeFilter(_drop)
        if not verbose:
            logger.addFilter(_drop)  # a filter: logging.config (Prefect's) re-enables disabled loggers


def _drop(record: logging.LogRecord) -> bool:
    """A logging filter that lets nothing through."""
    return False


def _free_port() -> int:
    with contextlib.closing(socket.socket(socket.AF_INET, socket.SOCK_STREAM)) as sock:
        sock.bind(("127.0.0.1", 0))
        return int(sock.getsockname()[1])


class ServerProcess:
    """A Prefect API server in a child process (its own process group) on 127.0.0.1 and a free port.

    ``wait()`` blocks until it answers ``/health``; ``stop()`` (also at exit, and via SIGTERM when
    this process dies) ends the whole group: ``prefect server start`` runs uvicorn in a child of its own.
    """

    def __init__(self, argv: list[str], port: int, env: dict[str, str]) -> None:
        self.port = port
        self.url = f"http://127.0.0.1:{port}/api"
        self.log = tempfile.TemporaryFile()  # noqa: SIM115  (open for the server's lifetime)
        self.process = subprocess.Popen(
            argv,
            env=env,
            stdout=subprocess.DEVNULL,
            stderr=self.log,
            start_new_session=True,
            preexec_fn=die_with_parent,
        )
        atexit.register(self.stop)

    def wait(self, timeout_s: float = SERVER_START_TIMEOUT_S) -> None:
        """Block until the server answers its health check."""
        import httpx

        deadline = time.monotonic() + timeout_s
        with httpx.Client(timeout=2.0) as client:
            while time.monotonic() < deadline:
                if self.process.poll() is not None:
                    self.log.seek(0)
                    err = self.log.read().decode(errors="replace")
                    raise RuntimeError(f"the Prefect server exited: {err.strip()[-2000:]}")
                with contextlib.suppress(httpx.HTTPError):
                    if client.get(f"{self.url}/health").status_code == 200:
                        return
                time.sleep(0.05)
        raise RuntimeError(f"the Prefect server did not answer within {timeout_s:.0f} s")

    def stop(self) -> None:
        """End the group (its leader may be gone while a child it started still runs)."""
        with contextlib.suppress(ProcessLookupError):
            os.killpg(self.process.pid, signal.SIGTERM)
        try:
            self.process.wait(timeout=30)
        except subprocess.TimeoutExpired:
            with contextlib.suppress(ProcessLookupError):
                os.killpg(self.process.pid, signal.SIGKILL)
            self.process.wait()


def temporary_server() -> ServerProcess:
    """Prefect's own temporary ("ephemeral") API app under uvicorn, without the UI: what Prefect
    starts by itself without ``PREFECT_API_URL``, started here so that its start-up can overlap."""
    port = _free_port()
    spec = importlib.util.find_spec("prefect")  # found, not imported: the import is what overlaps
    if spec is None or spec.origin is None:
        raise RuntimeError("prefect is not installed")
    prefect_dir = Path(spec.origin).parent
    env = {**os.environ, "PREFECT_UI_ENABLED": "0", "PREFECT__SERVER_EPHEMERAL": "1"}
    env.pop("PREFECT_API_URL", None)
    app = ["--app-dir", str(prefect_dir.parent), "--factory", "prefect.server.api.server:create_app"]
    options = ["--host", "127.0.0.1", "--port", str(port), "--log-level", "error", "--lifespan", "on"]
    return ServerProcess([sys.executable, "-m", "uvicorn", *app, *options], port, env)


def prefect_server(env: dict[str, str]) -> ServerProcess:
    """``prefect server start`` on 127.0.0.1 and a free port, as a user runs it (dashboard included),
    with ``env`` (e.g. its own ``PREFECT_HOME``; any ``PREFECT_API_URL`` is dropped)."""
    port = _free_port()
    argv = [sys.executable, "-m", "prefect", "server", "start", "--host", "127.0.0.1", "--port", str(port)]
    return ServerProcess(argv, port, {k: v for k, v in env.items() if k != "PREFECT_API_URL"})


def start_temporary_server() -> ServerProcess | None:
    """Start a temporary server and point ``PREFECT_API_URL`` at it, unless an API URL is configured.

    Call before Prefect is imported (its settings read the environment then); call ``wait()`` on the
    result before the first flow runs.
    """
    if os.environ.get("PREFECT_API_URL"):
        return None
    server = temporary_server()
    os.environ["PREFECT_API_URL"] = server.url
    return server


def task_runner(runner: str, address: str | None = None, workers: int | None = None) -> Any:
    """A Prefect task runner: ``thread`` (this process) or ``dask`` (a cluster at ``address``, or a
    local cluster of ``workers`` single-threaded processes)."""
    if runner == "thread":
        from prefect.task_runners import ThreadPoolTaskRunner

        return ThreadPoolTaskRunner(max_workers=workers or os.cpu_count() or 1)
    if runner == "dask":
        from flows.dask_runner import ProjectDaskTaskRunner as DaskTaskRunner

        if address:
            return DaskTaskRunner(address=address)
        n = workers or os.cpu_count() or 1
        return DaskTaskRunner(cluster_kwargs=local_cluster_kwargs(n))
    raise ValueError(f"--runner: expected thread or dask, got {runner!r}")


def local_cluster_kwargs(workers: int) -> dict[str, Any]:
    """``LocalCluster`` options: ``workers`` single-threaded processes and no dashboard (module)."""
    return {
        "n_workers": workers,
        "threads_per_worker": 1,
        "processes": True,
        "dashboard_address": "127.0.0.1:0",
        "scheduler_kwargs": {"dashboard": False},
    }


CRASHED_MESSAGE = "its process ({pid} on {host}) ended without reporting: killed or lost"


def claim_run() -> None:
    """In a running flow: record its process on the flow run, then mark Crashed the RUNNING flow runs
    of this host whose process is gone (module)."""
    from prefect.client.orchestration import get_client
    from prefect.runtime import flow_run

    with get_client(sync_client=True) as client:
        if flow_run.id:
            run = client.read_flow_run(flow_run.id)
            if not run.infrastructure_pid:  # a runner that started it recorded its own already
                client.update_flow_run(run.id, infrastructure_pid=f"{socket.gethostname()}:{os.getpid()}")
        reconcile_crashed(client)


def reconcile_crashed(client: Any) -> list[str]:
    """Mark Crashed every RUNNING flow run recorded on this host whose process is gone; returns their
    ids."""
    from prefect.client.schemas.filters import FlowRunFilter, FlowRunFilterState, FlowRunFilterStateType
    from prefect.client.schemas.objects import StateType
    from prefect.states import Crashed

    running = FlowRunFilter(state=FlowRunFilterState(type=FlowRunFilterStateType(any_=[StateType.RUNNING])))
    host, crashed = socket.gethostname(), []
    for run in client.read_flow_runs(flow_run_filter=running):
        where, _, pid = (run.infrastructure_pid or "").rpartition(":")
        if where == host and pid.isdigit() and not _alive(int(pid)):
            client.set_flow_run_state(
                run.id, Crashed(message=CRASHED_MESSAGE.format(pid=pid, host=host)), force=True
            )
            crashed.append(str(run.id))
    return crashed


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True
