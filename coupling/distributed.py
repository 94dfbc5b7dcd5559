"""Dask distributed clients for parameter studies and frequency sweeps.

The heavy loops of metrovib -- the values of a parameter study (`coupling.sweep.run_sweep`), the
frequencies of the FEM sweep (`fem.fem3d.sweep`) -- are independent tasks. They run on Dask
distributed (`docs/distributed.md`): by default a ``LocalCluster`` sized to this machine, one
single-threaded worker process per core (the linear algebra inside a task then uses one core,
which is what two tasks side by side need; Dask's nanny sets ``OMP_NUM_THREADS=1`` and
``MKL_NUM_THREADS=1`` in each worker); or an existing cluster, reached by the address of its
scheduler (``tcp://host:8786``) or by the JSON file a scheduler writes with ``--scheduler-file``.
The libraries take a ``client`` argument and never start a cluster themselves; scripts call
`dask_client`.

Each local worker declares its memory limit as the Dask resource ``MEMORY`` (bytes), by which the
3D FEM bands are routed (`fem.fem3d.parallel`); on a cluster of your own, start each worker with
``--resources MEMORY=<bytes>`` to the same effect.
"""

from __future__ import annotations

import contextlib
import logging
import os
from collections.abc import Iterator
from pathlib import Path

__all__ = ["dask_client", "local_cluster", "local_workers"]

logger = logging.getLogger(__name__)


def local_workers() -> int:
    """Worker processes of the default local cluster: the cores this process may use."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # not Linux
        return max(1, os.cpu_count() or 1)


#: Environment variables that Dask's nanny sets in a worker before it starts, which metrovib's
#: workers must not have: ``MALLOC_TRIM_THRESHOLD_`` (Dask's default 65536). Setting any of glibc's
#: malloc thresholds switches off its dynamic mmap threshold, so every array above 128 kB is
#: mapped and unmapped afresh and each of its pages faulted in again: one 2.5D band (Turin,
#: 241-270 Hz) took 101 s in a Dask worker against 44 s in a plain process, 38 s of it in the
#: kernel for 14.9 million page faults (against 0.1 million). Without it the same band takes 55 s in
#: a worker with 1.3 s in the kernel (`scripts/bench_frf.py` measures the sweep).
UNSET_WORKER_ENVIRONMENT = ("MALLOC_TRIM_THRESHOLD_",)


@contextlib.contextmanager
def local_cluster(n_workers: int, **kwargs) -> Iterator["distributed.LocalCluster"]:  # noqa: F821
    """A ``LocalCluster`` of ``n_workers`` single-threaded worker processes, closed on exit.

    Dask's nanny environment for the workers is kept (one OpenMP, MKL and OpenBLAS thread each)
    except :data:`UNSET_WORKER_ENVIRONMENT`. ``kwargs`` go to ``LocalCluster`` (for example
    ``memory_limit`` and ``resources``).
    """
    import dask
    from distributed import LocalCluster

    environment = {key: value for key, value in dask.config.get("distributed.nanny.pre-spawn-environ", {}).items()
                   if key not in UNSET_WORKER_ENVIRONMENT}
    with dask.config.set({"distributed.nanny.pre-spawn-environ": environment}), \
            LocalCluster(n_workers=n_workers, threads_per_worker=1, processes=True, dashboard_address=":0",
                         **kwargs) as cluster:
        yield cluster


@contextlib.contextmanager
def dask_client(scheduler: str | os.PathLike | None = None, *, workers: int | None = None,
                memory_limit: str | float = "auto") -> Iterator["distributed.Client"]:  # noqa: F821
    """A Dask client, closed (with its local cluster) on exit.

    Parameters
    ----------
    scheduler : str or path-like, optional
        ``None``: start a ``LocalCluster`` of `local_workers` single-threaded processes. An
        address such as ``"tcp://10.0.0.5:8786"``: connect to that scheduler. The path of an
        existing scheduler file (``dask scheduler --scheduler-file FILE``, dask-jobqueue): connect
        through it.
    workers : int, optional
        Worker processes of the local cluster (default `local_workers`); ignored with a
        ``scheduler``.
    memory_limit : str or float, default: "auto"
        Memory limit per local worker (Dask's ``"auto"``: the machine's memory divided among
        the workers); a worker above 95 % of it is restarted by its nanny. Each local worker also
        declares it as the resource ``MEMORY`` (bytes; `fem.fem3d.parallel.MEMORY_RESOURCE`).

    Yields
    ------
    distributed.Client
    """
    from distributed import Client

    if scheduler is not None:
        if workers is not None:
            raise ValueError(f"workers={workers!r} sizes a local cluster; it cannot be combined "
                             f"with scheduler={str(scheduler)!r}")
        target = Path(scheduler)
        if target.is_file():
            client = Client(scheduler_file=str(target))
        else:
            if "://" not in str(scheduler) and ":" not in str(scheduler):
                raise ValueError(f"scheduler must be an address such as 'tcp://host:8786' or an existing "
                                 f"scheduler file, got {str(scheduler)!r}")
            client = Client(str(scheduler))
        logger.info("dask: connected to %s (%d workers)", client.scheduler.address,
                    len(client.scheduler_info()["workers"]))
        with client:
            yield client
        return
    n = local_workers() if workers is None else workers
    if isinstance(n, bool) or not isinstance(n, int) or n < 1:
        raise ValueError(f"workers must be an integer >= 1, got {workers!r}")
    from distributed.worker_memory import parse_memory_limit

    per_worker = parse_memory_limit(memory_limit, 1, logger=logger)  # what each worker takes, bytes
    resources = {"MEMORY": float(per_worker)} if per_worker else None
    with local_cluster(n, memory_limit=per_worker, resources=resources) as cluster, Client(cluster) as client:
        logger.info("dask: local cluster of %d single-threaded workers", n)
        yield client
