"""Parameter studies on a Dask cluster (``pip install railstoch[dask]``).

The grid of cases (:class:`~railstoch.study.CaseGrid`: the base scenario and one
1-D array per varied field, a few kilobytes) is sent to the workers once; each task
generates its own chunk of cases from the grid by index, evaluates it with the batched
engine and returns the chunk's :class:`~railstoch.study.StudyResult`. At most
``max_in_flight`` chunks are submitted and not yet consumed, and the results are
handed on in grid order, so that the memory of the client and of the cluster is
bounded by the chunk size whatever the number of cases; with a ``sink`` (for
instance :class:`~railstoch.study.CsvSink`) nothing is accumulated at all.

The numbers are those of the local run: the same engine evaluates the same
chunks of cases.
"""

from __future__ import annotations

import uuid

from ._errors import ParameterError
from ._output import ProgressBar
from .loads import level
from ._study_engine import evaluate_chunk
from ._bogie_study import evaluate_chunk as evaluate_bogie_chunk
from ._study_grid import CaseGrid
from ._study_result import StudyResult

__all__ = ["connect", "sweep_distributed"]

#: Seconds to wait for a remote scheduler before giving up [s].
CONNECT_TIMEOUT = 10


def _import_distributed():
    try:
        import distributed
    except ImportError:
        raise ParameterError(
            "a Dask `scheduler` needs the optional dependency dask[distributed] "
            "(pip install 'railstoch[dask]')"
        ) from None
    return distributed


def connect(scheduler="local", *, n_workers=None, processes=True):
    """A ``distributed.Client`` for ``scheduler`` and whether the caller must close it.

    Parameters
    ----------
    scheduler : "local", str or distributed.Client
        ``"local"``: an embedded ``LocalCluster`` on 127.0.0.1 (no dashboard), closed
        with the client; a string: the address of a running scheduler
        (``"tcp://host:8786"``); a ``Client``: used as it is.
    n_workers : int, optional
        Workers of the embedded cluster (one thread each); Dask's default if omitted.
    processes : bool
        Worker processes (True) or threads of this process (False) for the embedded
        cluster.

    Returns
    -------
    (client, owned) : (distributed.Client, bool)
    """
    distributed = _import_distributed()
    if isinstance(scheduler, distributed.Client):
        return scheduler, False
    if scheduler == "local":
        # Worker processes listen on the loopback interface only, threads use in-process
        # comms; the scheduler's HTTP routes (no dashboard) go to a free loopback port.
        network = {"host": "127.0.0.1"} if processes else {}
        cluster = distributed.LocalCluster(
            n_workers=n_workers, threads_per_worker=1, processes=processes, dashboard_address=None,
            scheduler_kwargs={"dashboard_address": "127.0.0.1:0", "dashboard": False}, **network,
        )
        client = distributed.Client(cluster)
        client._railstoch_cluster = cluster
        return client, True
    if isinstance(scheduler, str):
        return distributed.Client(scheduler, timeout=CONNECT_TIMEOUT), True
    raise ParameterError(f"`scheduler` must be 'local', an address or a distributed.Client, got {scheduler!r}")


def _close(client):
    cluster = getattr(client, "_railstoch_cluster", None)
    client.close()
    if cluster is not None:
        cluster.close()


def sweep_distributed(grid, *, outputs=("M",), k=3.0, chunk_size=100_000, scheduler="local",
                      progress=False, sink=None, max_in_flight=None, n_workers=None):
    """Evaluate a :class:`~railstoch.study.CaseGrid` chunk by chunk on Dask.

    Parameters
    ----------
    grid : CaseGrid
    outputs, k
        As for :func:`railstoch.study.evaluate`.
    chunk_size : int
        Cases per task [-].
    scheduler : "local", str or distributed.Client
        See :func:`connect`.
    progress : bool or None
        Progress bar on stderr (``None``: if stderr is a terminal).
    sink : callable, optional
        Called with each chunk's result in grid order; then nothing is kept and
        ``None`` is returned.
    max_in_flight : int, optional
        Chunks submitted but not yet handed on; twice the number of worker threads by
        default. Bounds the memory to about ``max_in_flight × chunk_size`` cases.
    n_workers : int, optional
        Workers of the embedded ``LocalCluster``.

    Returns
    -------
    StudyResult or None
    """
    if not isinstance(grid, CaseGrid):
        raise ParameterError("`grid` must be a railstoch.study.CaseGrid")
    k = level(k)
    distributed = _import_distributed()
    chunks = grid.chunks(chunk_size)
    client, owned = connect(scheduler, n_workers=n_workers)
    bar = ProgressBar(len(grid), "cases", enabled=None if progress is None else bool(progress))
    parts = []
    try:
        if max_in_flight is None:
            threads = sum(client.nthreads().values()) or 1
            max_in_flight = 2 * threads
        max_in_flight = max(int(max_in_flight), 1)
        [grid_future] = client.scatter([grid], broadcast=True, hash=False)
        outputs = tuple(outputs)
        run_id = uuid.uuid4().hex
        task = evaluate_chunk if getattr(grid.scenario, "bogie", None) is None else evaluate_bogie_chunk
        pending = distributed.as_completed()
        index_of = {}
        ready = {}
        next_submit = next_emit = 0
        while next_emit < len(chunks):
            while next_submit < len(chunks) and next_submit < next_emit + max_in_flight:
                start, stop = chunks[next_submit]
                future = client.submit(task, grid_future, start, stop, outputs=outputs, k=k,
                                       pure=False, key=f"railstoch-chunk-{run_id}-{next_submit}")
                index_of[future.key] = next_submit
                pending.add(future)
                next_submit += 1
            future = next(pending)
            ready[index_of.pop(future.key)] = future.result()
            future.release()
            while next_emit in ready:
                part = ready.pop(next_emit)
                if sink is None:
                    parts.append(part)
                else:
                    sink(part)
                bar.update(len(part))
                next_emit += 1
    finally:
        bar.close()
        if owned:
            _close(client)
    return StudyResult.concatenate(parts) if sink is None else None
