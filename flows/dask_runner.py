"""prefect-dask's task runner, with a worker plugin that lets workers import this project's packages.

A Dask worker puts its local directory first on ``sys.path`` (for ``Client.upload_file``), and that
directory holds a ``storage/`` folder, its spill space. ``import storage`` in a worker then finds that
folder as a namespace package instead of this project's ``storage`` package (an editable install's
finder comes after the path search), and unpickling any task of ours fails with "cannot import name
… from 'storage' (unknown location)": the worker drops the task and the flow waits forever.
``ProjectImports`` takes the worker's directories off ``sys.path`` and forgets a ``storage`` namespace
imported by mistake; ``ProjectDaskTaskRunner`` registers it on every cluster it uses.
"""

from __future__ import annotations

import importlib
import os
import sys

from distributed import WorkerPlugin
from prefect_dask.client import PrefectDaskClient
from prefect_dask.task_runners import DaskTaskRunner

SHADOWED = ("storage",)
"""Top-level packages of ours whose names a worker's local directory shadows."""


class ProjectImports(WorkerPlugin):
    """Registered on a client (``client.register_plugin``): runs ``setup`` on every worker, new ones too."""

    name = "umigen-project-imports"

    def setup(self, worker) -> None:
        local = os.path.abspath(worker.local_directory)
        sys.path[:] = [p for p in sys.path if not os.path.abspath(p or ".").startswith(local)]
        for name in list(sys.modules):
            if name.split(".")[0] in SHADOWED and getattr(sys.modules[name], "__file__", None) is None:
                del sys.modules[name]
        importlib.invalidate_caches()


class ProjectDaskTaskRunner(DaskTaskRunner):
    """``DaskTaskRunner`` whose client registers ``ProjectImports`` on the cluster's workers (a local
    cluster it starts, or the one at ``address``) before any task is submitted."""

    @property
    def client(self) -> PrefectDaskClient:
        fresh = self._client is None
        client = super().client
        if fresh:
            client.register_plugin(ProjectImports())
        return client
