"""prefect-dask's task runner, with this project's worker plugin registered on every cluster it uses."""

from __future__ import annotations

from prefect_dask import DaskTaskRunner
from prefect_dask.client import PrefectDaskClient

from flows.dask_workers import ProjectImports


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
