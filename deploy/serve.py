"""``umigen serve``: run the deployments (and the inbox watcher) until interrupted."""

from __future__ import annotations

import subprocess
import sys
import threading
from pathlib import Path

from deploy.deployments import DEFAULT_CRON, deploy_to_pool, served_deployments
from deploy.watcher import watch
from flows.models import RegenerateParams


def serve(
    template: Path,
    recorded: str,
    out: str,
    cron: str | None = DEFAULT_CRON,
    inbox: Path | None = None,
    calibration: Path | None = None,
    results: Path | None = None,
    pool: str | None = None,
    poll_s: float = 5.0,
) -> None:
    """Serve the ``on-collection`` and ``scheduled`` deployments of ``regenerate`` (``recorded`` →
    ``out``).

    With ``pool`` they are registered on that ``process`` work pool and a worker of it runs them;
    without, this process serves them. With ``inbox`` a watcher thread ingests new sessions into
    ``recorded``, which triggers ``on-collection``.
    """
    params = RegenerateParams(template=template.resolve(), recorded=recorded, out=out, results=results)
    if inbox is not None:
        threading.Thread(
            target=watch,
            args=(inbox, recorded, calibration, results, poll_s),
            name="umigen-inbox",
            daemon=True,
        ).start()
    if pool is None:
        from prefect import serve as prefect_serve

        prefect_serve(*served_deployments(params, cron))
        return
    deploy_to_pool(params, pool, cron)
    subprocess.run(
        [sys.executable, "-m", "prefect", "worker", "start", "--pool", pool, "--type", "process"], check=True
    )
