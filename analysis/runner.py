"""Run independent tasks one after the other here, or as tasks on a Dask cluster.

    from analysis.runner import connect, run_tasks
    client, owned = connect("tcp://scheduler:8786")     # or a Client, or None (here)
    results = run_tasks(fn, [(a,), (b,)], client)        # [fn(a), fn(b)], in task order

The engine of the chaos maps ([`analysis.sweep.chaos_map`][analysis.sweep.chaos_map], one task per block) and of the
multi-seed training and evaluation ([`agents.distributed`][agents.distributed], one task per run). It knows
nothing of the oscillator: it needs only ``distributed`` when a client is given.
"""

from __future__ import annotations

import os
import uuid

__all__ = ["connect", "run_tasks"]


def connect(client):
    """``(client, owned)``: a distributed.Client from a Client or a scheduler address."""
    if client is None:
        return None, False
    if isinstance(client, (str, os.PathLike)):
        from distributed import Client  # lazy: an optional extra, needed only here

        return Client(str(client)), True
    if not hasattr(client, "submit"):
        raise ValueError(f"client must be None, a distributed.Client or a scheduler address, got "
                         f"{type(client).__name__}")
    return client, False


def run_tasks(fn, tasks, client=None, *, on_result=None, name: str = "task", retries: int | None = None):
    """Run ``fn(*args)`` for every ``args`` tuple of ``tasks``: sequentially here, or on Dask.

    With a client each call is one task (``client.submit``; a worker lost mid-task makes the
    scheduler rerun it), and results are handed over in completion order
    (``distributed.as_completed``) to ``on_result(index, result)`` as they arrive; locally, in
    order. An exception in a task (or in ``on_result``) cancels the tasks not yet finished and is
    raised. Returns the list of results in task order when ``on_result`` is None, else None.
    """
    tasks = [tuple(t) for t in tasks]
    results = [None] * len(tasks) if on_result is None else None

    def take(i, res):
        if results is not None:
            results[i] = res
        else:
            on_result(i, res)

    if client is None:
        for i, args in enumerate(tasks):
            take(i, fn(*args))
        return results
    from distributed import as_completed  # lazy: an optional extra, needed only here

    token = uuid.uuid4().hex[:12]
    futures = {}
    for i, args in enumerate(tasks):
        fut = client.submit(fn, *args, key=f"{name}-{token}-{i}", retries=retries)
        futures[fut] = i
    pending = set(futures)
    try:
        for fut in as_completed(list(futures)):
            res = fut.result()
            pending.discard(fut)
            take(futures[fut], res)
            fut.release()
    finally:
        if pending:
            client.cancel(list(pending))
    return results
