"""Where an ensemble's chunks run: this process, a local Dask cluster, or an existing Dask cluster.

    with executor_for(scheduler="local", workers=2, chunks=8) as ex:     # LocalCluster, 2 processes
        ensemble(net, samples, executor=ex)
    executor_for(scheduler="tcp://head:8786")                            # `dask scheduler` elsewhere
    executor_for(scheduler_file="~/scheduler.json")                      # `dask scheduler --scheduler-file`

A local cluster has one worker process per core (``workers``), one thread each (Dask's nanny
sets the BLAS thread counts to 1). Dask reruns the chunk of a worker that dies on another
worker, so a lost worker loses no row. Dask is the optional extra ``rom2fmu[ensemble]``.
"""
from __future__ import annotations

import contextlib
import logging
import os
from pathlib import Path
from typing import Any, Iterator

from ..errors import InputError

log = logging.getLogger("rom2fmu")

#: seconds to wait for an existing scheduler to answer
CONNECT_TIMEOUT_S = 30


def _distributed():
    try:
        import distributed  # noqa: PLC0415 - the optional extra
    except ImportError:
        raise InputError("scheduler=: running chunks on Dask needs dask and distributed; "
                         "pip install 'rom2fmu[ensemble]' (or scheduler=none to run here)", option="scheduler") from None
    return distributed


def dask_available() -> bool:
    try:
        import distributed  # noqa: F401, PLC0415
    except ImportError:
        return False
    return True


@contextlib.contextmanager
def executor_for(scheduler: str | None = "local", scheduler_file: str | os.PathLike[str] | None = None,
                 workers: int | None = None, chunks: int | None = None) -> Iterator[Any]:
    """An executor for ``ensemble(executor=...)`` (None: this process), closed on exit.

    ``scheduler``: ``"local"`` (a ``LocalCluster`` of ``workers`` processes, default the
    machine's cores; this process instead when there is one worker, one chunk (``chunks``) or
    no Dask installed), ``"none"`` (this process) or a scheduler address (``tcp://HOST:8786``);
    ``scheduler_file``: the JSON file a ``dask scheduler --scheduler-file`` wrote (instead of
    an address). ``InputError`` when Dask is missing for a cluster, or the scheduler does not answer.
    """
    if scheduler_file is not None:
        path = Path(scheduler_file).expanduser()
        if not path.is_file():
            raise InputError(f"scheduler_file={scheduler_file}: no such file; give the file `dask scheduler "
                             "--scheduler-file FILE` writes", option="scheduler_file")
        with _connect(scheduler_file=str(path)) as client:
            yield client
        return
    target = (scheduler or "none").strip()
    if target == "none":
        yield None
        return
    if target != "local":
        if "://" not in target:
            raise InputError(f"scheduler={target}: give local, none or a scheduler address such as tcp://HOST:8786",
                             option="scheduler")
        with _connect(address=target) as client:
            yield client
        return
    n_workers = (os.cpu_count() or 1) if workers is None else int(workers)
    if n_workers < 1:
        raise InputError(f"workers={workers}: give at least 1 worker", option="workers")
    if n_workers == 1 or (chunks is not None and chunks <= 1) or not dask_available():
        if not dask_available() and n_workers > 1:
            log.info("ensemble: Dask is not installed (pip install 'rom2fmu[ensemble]'); the chunks run in this process")
        yield None
        return
    n_workers = min(n_workers, chunks) if chunks else n_workers
    log.info("ensemble: a local Dask cluster of %d worker processes", n_workers)
    with local_cluster(n_workers) as client:
        yield client


@contextlib.contextmanager
def local_cluster(n_workers: int) -> Iterator[Any]:
    """A client of a ``LocalCluster`` of ``n_workers`` single-threaded worker processes, closed
    on exit. Its workers run without Dask's statistical profiler: it samples the task's stack
    every 10 ms and took a third of a compiled chunk's time here (a 31-vessel tree's chunk of
    32 rows: 0.16 s against 0.11 s with it off and 0.13 s in this process). A cluster of your
    own keeps its configuration (``distributed.worker.profile.enabled``)."""
    import dask  # noqa: PLC0415 - with Dask only

    distributed = _distributed()
    with dask.config.set({"distributed.worker.profile.enabled": False}), \
            distributed.LocalCluster(n_workers=n_workers, threads_per_worker=1, processes=True,
                                     dashboard_address=":0") as cluster, distributed.Client(cluster) as client:
        yield client


@contextlib.contextmanager
def _connect(**where: str) -> Iterator[Any]:
    distributed = _distributed()
    what = where.get("address") or where["scheduler_file"]
    option = "scheduler" if "address" in where else "scheduler_file"
    try:
        client = distributed.Client(**where, timeout=CONNECT_TIMEOUT_S)
    except (OSError, TimeoutError) as err:
        raise InputError(f"{option}={what}: no Dask scheduler answered ({err}); start one (`dask scheduler`, "
                         "`dask worker ADDRESS`) or check the address", option=option) from None
    with client:
        yield client
