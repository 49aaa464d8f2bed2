"""Where the heavy evaluations run: in this process, or on dask.distributed.

``make tune`` and ``make compare`` hand lists of independent closed-loop runs to an
:class:`Engine`. :func:`engine` picks one:

* ``SCHEDULER=tcp://host:8786`` (or ``scheduler=``): the dask.distributed cluster
  whose scheduler listens there (start one with ``dask scheduler`` and workers with
  ``dask worker tcp://host:8786 --nthreads 1``; every worker needs this workspace on
  its ``PYTHONPATH``, e.g. ``scripts/with-env.sh dask worker ...``);
* otherwise a local dask cluster with one single-threaded worker process per core
  (``workers=`` to choose the number);
* ``workers=0``: no cluster, every run in this process (the serial reference).

Every run is deterministic (seeded noise, fixed-step integration), and results come
back in the order submitted, so a given seed gives the same numbers whatever the
engine and the number of workers (a test checks it).
"""

from __future__ import annotations

import os
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from typing import Any, TypeVar

__all__ = ["Engine", "engine"]

T = TypeVar("T")
R = TypeVar("R")


class Engine:
    """``map(fn, items)`` -> results in order; serial when there is no client."""

    def __init__(self, client: Any = None, description: str = "serial, in this process") -> None:
        self.client = client
        self.description = description

    @property
    def workers(self) -> int:
        if self.client is None:
            return 0
        return len(self.client.scheduler_info(n_workers=-1).get("workers", {}))

    def map(self, fn: Callable[[T], R], items: Sequence[T]) -> list[R]:
        if self.client is None or len(items) == 0:
            return [fn(item) for item in items]
        futures = self.client.map(fn, list(items), pure=False)
        return list(self.client.gather(futures))


@contextmanager
def engine(workers: int | None = None, scheduler: str | None = None) -> Iterator[Engine]:
    """The engine for this run (see the module docstring); closed on exit."""
    address = scheduler if scheduler is not None else os.environ.get("SCHEDULER") or None
    if address is None and workers == 0:
        yield Engine()
        return
    from distributed import Client, LocalCluster  # untyped: the calls below are Any

    make_client: Any = Client
    make_cluster: Any = LocalCluster

    if address is not None:
        client = make_client(address)
        try:
            yield Engine(client, f"dask cluster at {address}")
        finally:
            client.close()
        return
    n = workers if workers is not None else (os.cpu_count() or 1)
    cluster = make_cluster(
        n_workers=n,
        threads_per_worker=1,
        processes=True,
        dashboard_address=":0",
        silence_logs=40,
    )
    client = make_client(cluster)
    try:
        yield Engine(client, f"local dask cluster, {n} worker processes")
    finally:
        client.close()
        cluster.close()
