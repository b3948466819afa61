"""Multi-seed training and evaluation on a Dask cluster (or sequentially here).

    from distributed import Client
    from agents.distributed import train_many, evaluate_many
    client = Client("tcp://scheduler:8786")                # or a LocalCluster's client
    runs = train_many([{"algo": "ppo", "task": "suppress", "seed": s} for s in range(8)], client)
    results = evaluate_many([{"policy": r, "task": "suppress"} for r in runs], client)

The engine is [`analysis.runner.run_tasks`][analysis.runner.run_tasks], the one the chaos maps use: one task per run,
results streamed back as they finish; a worker lost mid-run makes the scheduler rerun its task.
Without a client the runs are done one after the other in this process. Run folders are written
by the workers, so ``out`` must be a path every worker sees (a shared file system; on a
LocalCluster any local path). torch runs single-threaded in each task (``train``'s default), so
give each worker one thread per core.
"""

from __future__ import annotations

import os
from pathlib import Path

from analysis.runner import connect, run_tasks

from .evaluate import evaluate
from .policy_names import build_policies
from .train import load_run  # re-exported (its old home)
from .train import train

__all__ = ["train_many", "evaluate_many", "load_run"]


def _train_one(config: dict) -> Path:
    cfg = dict(config)
    cfg.setdefault("progress_bar", False)
    return Path(train(**cfg))


def _run(fn, items, client, name, retries):
    """``fn(item)`` for every item on ``client`` (connected here, closed if we opened it)."""
    cl, owned = connect(client)
    try:
        return run_tasks(fn, [(it,) for it in items], cl, name=name, retries=retries)
    finally:
        if owned:
            cl.close()


def train_many(configs, client=None, *, retries: int | None = None) -> list[Path]:
    """Train one agent per config (``agents.train.train(**config)``); returns the run folders.

    Parameters
    ----------
    configs : sequence of dict
        Keyword arguments of [`agents.train.train`][agents.train.train] (``algo``, ``task``, ``seed``,
        ``timesteps``, ``hyperparams``, ``env_kwargs``, ``out``, ``name``, ...);
        ``progress_bar`` defaults to False here.
    client : distributed.Client or str, optional
        Dask client or scheduler address: one task per run. None: sequentially here.
    retries : int, optional
        Dask: reruns of a run that raised.

    Returns
    -------
    list of Path
        The run folders, in the order of ``configs``.
    """
    configs = [dict(c) for c in configs]
    for i, c in enumerate(configs):
        if "callback" in c and client is not None:
            raise ValueError(f"configs[{i}] has a callback: callbacks run in the worker, pass none "
                             "on Dask")
    return _run(_train_one, configs, client, "train", retries)


def _resolve(job: dict):
    """The evaluate() arguments of a job, with its policy built (in the worker)."""
    job = dict(job)
    if "policy" not in job:
        raise ValueError(f"job {job!r} has no 'policy'")
    spec = job.pop("policy")
    task = job.get("task", "suppress")
    kw = dict(job.get("env_kwargs") or {})
    if isinstance(spec, (str, os.PathLike)) and Path(spec).is_dir():
        model, run_kw, name = load_run(spec)
        job.setdefault("env_kwargs", run_kw)
        job.setdefault("name", name)
        return model, job
    if isinstance(spec, str):
        ((label, pol, pkw),) = build_policies([spec], task, kw)
        job["env_kwargs"] = {k: v for k, v in pkw.items() if k != "task"}
        job.setdefault("name", label)
        return pol, job
    return spec, job


def _evaluate_one(job: dict):
    policy, kwargs = _resolve(job)
    return evaluate(policy, **kwargs)


def evaluate_many(jobs, client=None, *, retries: int | None = None) -> list:
    """Evaluate one policy per job (``agents.evaluate.evaluate``); returns the EvalResults.

    Parameters
    ----------
    jobs : sequence of dict
        Keyword arguments of [`agents.evaluate.evaluate`][agents.evaluate.evaluate] plus ``policy``: a run folder
        (its model, and its ``env_kwargs`` unless the job gives them), a policy name of
        ``dwo evaluate`` (``"zero"``, ``"cancellation"``, ``"pyragas"``, ``"pretrained"``,
        ``"run:DIR"``, ...), or a picklable policy object.
    client : distributed.Client or str, optional
        Dask client or scheduler address: one task per job. None: sequentially here.

    Returns
    -------
    list of agents.evaluate.EvalResult
        In the order of ``jobs`` (``format_table`` prints them side by side).
    """
    jobs = [dict(j) for j in jobs]
    for i, j in enumerate(jobs):
        if "policy" not in j:
            raise ValueError(f"jobs[{i}] has no 'policy'")
    return _run(_evaluate_one, jobs, client, "evaluate", retries)
