"""The tests' Dask cluster: 2 single-threaded worker processes, on 127.0.0.1 only."""

from __future__ import annotations

from typing import Any


def local_cluster() -> Any:
    """A new ``distributed.LocalCluster`` (a context manager); its dashboard on a free port."""
    import distributed

    return distributed.LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1", dashboard_address=":0"
    )
