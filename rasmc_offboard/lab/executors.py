"""Where the laboratory's independent tasks run: this machine's cores, or a Dask cluster.

Campaigns (``campaign.py``) and gain searches (``tune.py``) are both a map of one module-level
function over chunks of indices, with the same payload for every chunk. Each result depends only on
the payload and its index, never on which process computed it, so every executor and worker count
gives the same results. ``local``: ``concurrent.futures.ProcessPoolExecutor`` (in process when one
worker). ``dask``: ``dask.distributed``, a ``LocalCluster`` on loopback unless ``scheduler`` names an
existing cluster (workers there need this package installed). Why Dask and not Ray: ``RAY_REFUSAL``.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from typing import Any

from rasmc_offboard.core.config import InputError

EXECUTORS = ("local", "dask", "ray")
RAY_REFUSAL = ("--executor ray is not supported here: campaigns run on Dask (dask.distributed), which attaches "
               "to an existing cluster with --executor dask --scheduler ADDRESS; Ray would add a second runtime "
               "(GCS server, raylets, object store) to install, secure and test for the same map of pure-Python "
               "tasks (rasmc_offboard/lab/executors.py)")

Task = Callable[[Any, Sequence[int]], list[dict[str, Any]]]


def chunks_of(indices: Sequence[int], workers: int) -> list[list[int]]:
    """About 32 chunks per worker: small enough that the last ones finish together, large enough to amortise."""
    size = max(1, math.ceil(len(indices) / (32 * workers)))
    return [list(indices[i:i + size]) for i in range(0, len(indices), size)]


def map_chunks(task: Task, payload: Any, chunks: list[list[int]], executor: str, workers: int,
               scheduler: str | None, done: Callable[[int], None]) -> list[dict[str, Any]]:
    """``task(payload, chunk)`` for every chunk, results concatenated in completion order."""
    if executor == "ray":
        raise InputError(RAY_REFUSAL)
    if executor == "local":
        return _local(task, payload, chunks, min(workers, len(chunks)), done)
    if executor == "dask":
        return _dask(task, payload, chunks, workers, scheduler, done)
    raise InputError(f"unknown executor '{executor}'; expected local or dask")


def _local(task: Task, payload: Any, chunks: list[list[int]], workers: int, done: Callable[[int], None]
           ) -> list[dict[str, Any]]:
    results: list[dict[str, Any]] = []
    if workers == 1:  # in process: nothing to gain from a pool, and it is the reference the others must match
        for chunk in chunks:
            results.extend(task(payload, chunk))
            done(len(chunk))
        return results
    with ProcessPoolExecutor(max_workers=workers) as pool:
        futures = {pool.submit(task, payload, chunk): len(chunk) for chunk in chunks}
        for future in as_completed(futures):
            results.extend(future.result())
            done(futures[future])
    return results


def _dask(task: Task, payload: Any, chunks: list[list[int]], workers: int, scheduler: str | None,
          done: Callable[[int], None]) -> list[dict[str, Any]]:
    import logging

    from dask.distributed import Client, LocalCluster
    from dask.distributed import as_completed as dask_completed

    cluster = None
    if scheduler is None:
        cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, host="127.0.0.1",
                               dashboard_address=None, silence_logs=logging.ERROR)
    client = Client(cluster if cluster is not None else scheduler)
    try:
        futures = client.map(task, [payload] * len(chunks), chunks, pure=False)
        sizes = {f.key: len(c) for f, c in zip(futures, chunks, strict=True)}
        results: list[dict[str, Any]] = []
        for future in dask_completed(futures):
            results.extend(future.result())
            done(sizes[future.key])
        return results
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
