"""Train stable-baselines3 agents on DoubleWell-v0 through the native vector env.

    dwo train --algo ppo --task suppress --seed 0 [--timesteps N] [--env-kwargs mu:0.24 u_max:0.1]
              [--shaping] [--tensorboard] [--out runs]

Hyperparameters come from ``agents/hyperparams/{algo}.yml`` (rl-zoo3 style, keyed by registered
env id: ``DoubleWell-v0`` (= ``DoubleWellSuppress-v0``) for suppress, ``DoubleWellJump-v0`` for
jump, each with ``env_kwargs``; rl-zoo3 reads the same files with ``-conf``). Every
run folder holds ``config.yml`` (hyperparameters and env_kwargs as used), ``command.txt``,
``args.json`` (seed, ...), ``versions.json``, ``progress.csv`` (SB3's logger: the learning curve),
optionally TensorBoard logs, and ``model.zip``. A run is reproducible from its config and seed
(same machine and versions; single-threaded torch).
"""

from __future__ import annotations

import json
import os
import sys
import time
from pathlib import Path

import numpy as np

HYPERPARAMS_DIR = Path(__file__).parent / "hyperparams"
ALGOS = ("ppo", "sac", "td3")

__all__ = ["load_hyperparams", "train", "make_model", "widen_inputs", "algo_class", "ALGOS"]


def algo_class(algo: str):
    """The stable-baselines3 class of ``algo`` ("ppo", "sac" or "td3")."""
    if algo not in ALGOS:
        raise ValueError(f"algo={algo!r}: allowed {ALGOS}")
    import stable_baselines3 as sb3

    return {"ppo": sb3.PPO, "sac": sb3.SAC, "td3": sb3.TD3}[algo]


#: task -> the registered env id whose entry in the hyperparameter files is the task's
TASK_ENV_IDS = {"suppress": "DoubleWell-v0", "jump": "DoubleWellJump-v0"}


def _hp_key(task: str) -> str:
    if task not in TASK_ENV_IDS:
        raise ValueError(f"task={task!r}: allowed {sorted(TASK_ENV_IDS)}")
    return TASK_ENV_IDS[task]


def load_hyperparams(algo: str, task: str, path: str | os.PathLike | None = None) -> dict:
    """The hyperparameter dict for ``algo`` and ``task`` (a copy; ``env_kwargs`` included)."""
    import yaml

    if algo not in ALGOS:
        raise ValueError(f"algo={algo!r}: allowed {ALGOS}")
    path = Path(path) if path else HYPERPARAMS_DIR / f"{algo}.yml"
    with open(path) as f:
        table = yaml.safe_load(f)
    key = _hp_key(task)
    if key not in table:
        raise ValueError(f"no hyperparameters for {key!r} in {path}; keys: {sorted(table)}")
    hp = dict(table[key])
    hp["env_kwargs"] = dict(hp.get("env_kwargs") or {})
    hp["env_kwargs"].setdefault("task", task)
    return hp


def _policy_kwargs(spec):
    if spec is None or isinstance(spec, dict):
        return spec or {}
    import torch  # noqa: F401  (rl-zoo3 style strings may name torch.nn activations)

    return eval(spec, {"dict": dict, "nn": torch.nn, "torch": torch})  # rl-zoo3's convention


def make_model(algo: str, hp: dict, venv, seed: int, tensorboard_log: str | None = None):
    """Build the SB3 model for ``algo`` with hyperparameters ``hp`` on ``venv`` (CPU)."""
    cls = algo_class(algo)
    skip = {"n_envs", "n_timesteps", "env_kwargs", "policy", "policy_kwargs", "normalize"}
    kwargs = {k: v for k, v in hp.items() if k not in skip}
    return cls(hp.get("policy", "MlpPolicy"), venv, seed=seed, device="cpu", verbose=0,
               policy_kwargs=_policy_kwargs(hp.get("policy_kwargs")),
               tensorboard_log=tensorboard_log, **kwargs)


def _versions() -> dict:
    import gymnasium
    import numba
    import stable_baselines3
    import torch

    import dwo_env

    return {"python": sys.version.split()[0], "numpy": np.__version__, "numba": numba.__version__,
            "gymnasium": gymnasium.__version__, "stable_baselines3": stable_baselines3.__version__,
            "torch": torch.__version__, "dwo_env": dwo_env.__version__}


def train(algo: str = "ppo", task: str = "suppress", seed: int = 0, *, timesteps: int | None = None,
          env_kwargs: dict | None = None, hyperparams: dict | None = None, out: str = "runs",
          name: str | None = None, tensorboard: bool = False, progress_bar: bool = True,
          torch_threads: int = 1, command: str | None = None, callback=None,
          init_model: str | os.PathLike | None = None) -> Path:
    """Train one agent; returns its run folder (see the module docstring for its contents).

    Parameters
    ----------
    algo : {"ppo", "sac", "td3"}
    task : {"suppress", "jump"}
    seed : int
        Seeds SB3 (torch, numpy) and the envs (env i gets ``seed + i``).
    timesteps : int, optional
        Overrides the config's ``n_timesteps``.
    env_kwargs : dict, optional
        Updates the config's ``env_kwargs`` (DoubleWell-v0 arguments).
    hyperparams : dict, optional
        Updates the config (e.g. ``{"learning_rate": 1e-4}``).
    callback : SB3 callback, optional
        Passed to ``model.learn``.
    init_model : path, optional
        Start from this saved model's weights (fine-tuning, e.g. a curriculum over effort
        weights or ``u_max``); recorded in the config. A model with fewer observation columns
        (no ``observe_params``) is widened by :func:`widen_inputs` (zero weights on the new
        columns: the same policy to start with).
    torch_threads : int
        ``torch.set_num_threads``; 1 by default (default threading made PPO ~20x slower on the
        shared 2-core machine).
    """
    import torch
    from stable_baselines3.common.logger import configure
    from stable_baselines3.common.vec_env import VecMonitor

    from dwo_env.vector_env import make_sb3_vec_env

    torch.set_num_threads(int(torch_threads))
    hp = load_hyperparams(algo, task)
    if hyperparams:
        hp.update(hyperparams)
    if env_kwargs:
        hp["env_kwargs"].update(env_kwargs)
    if timesteps is not None:
        hp["n_timesteps"] = int(timesteps)
    n_timesteps = int(float(hp["n_timesteps"]))
    run = Path(out) / (name or f"{algo}_{task}_s{seed}_{time.strftime('%Y%m%d-%H%M%S')}")
    run.mkdir(parents=True, exist_ok=True)
    venv = VecMonitor(make_sb3_vec_env(int(hp.get("n_envs", 1)), seed=seed, **hp["env_kwargs"]))
    model = make_model(algo, hp, venv, seed, str(run / "tb") if tensorboard else None)
    if init_model is not None:
        src = algo_class(algo).load(init_model, device="cpu")
        if src.observation_space.shape == model.observation_space.shape:
            model.set_parameters(src.get_parameters())
        else:
            widen_inputs(src.policy, model.policy)
        hp["init_model"] = str(init_model)
    model.set_logger(configure(str(run), ["csv"] + (["tensorboard"] if tensorboard else [])))
    import yaml

    (run / "config.yml").write_text(yaml.safe_dump({"algo": algo, "task": task, **hp}, sort_keys=True))
    (run / "command.txt").write_text(command or " ".join(sys.argv) + "\n")
    (run / "versions.json").write_text(json.dumps(_versions(), indent=2))
    t0 = time.perf_counter()
    model.learn(n_timesteps, progress_bar=progress_bar, callback=callback)
    wall = time.perf_counter() - t0
    model.save(run / "model.zip")
    (run / "args.json").write_text(json.dumps({"algo": algo, "task": task, "seed": seed,
                                               "n_timesteps": n_timesteps, "wall_s": wall,
                                               "steps_per_s": n_timesteps / wall}, indent=2))
    venv.close()
    return run


def widen_inputs(src_policy, dst_policy) -> None:
    """Copy ``src_policy``'s weights into ``dst_policy`` whose observations have extra trailing
    columns (e.g. ``observe_params``): the new input columns get zero weights, so ``dst``
    computes exactly ``src``'s outputs on the old columns (a warm start for a domain-randomized
    agent from a single-point one). Every other tensor must have the same shape. Only for PPO's
    actor-critic policies, whose first layers read the observation alone (SAC and TD3 critics
    read (observation, action), so the new columns would not be the last ones)."""
    import torch
    from stable_baselines3.common.policies import ActorCriticPolicy

    for pol in (src_policy, dst_policy):
        if not isinstance(pol, ActorCriticPolicy):
            raise ValueError(f"widen_inputs needs actor-critic (PPO) policies, got {type(pol).__name__}")
    src, dst = src_policy.state_dict(), dst_policy.state_dict()
    if set(src) != set(dst):
        raise ValueError(f"policies differ in structure: {sorted(set(src) ^ set(dst))}")
    out = {}
    for key, d in dst.items():
        w = src[key]
        if w.shape == d.shape:
            out[key] = w.clone()
        elif w.ndim == 2 and w.shape[0] == d.shape[0] and w.shape[1] < d.shape[1]:
            new = torch.zeros_like(d)
            new[:, : w.shape[1]] = w
            out[key] = new
        else:
            raise ValueError(f"{key}: cannot widen {tuple(w.shape)} to {tuple(d.shape)} (only the "
                             "input columns of a first layer may grow)")
    dst_policy.load_state_dict(out)


def learning_curve(run: str | os.PathLike) -> tuple[np.ndarray, np.ndarray]:
    """``(timesteps, mean episode reward)`` from a run's ``progress.csv``."""
    import csv

    ts, rew = [], []
    with open(Path(run) / "progress.csv") as f:
        for row in csv.DictReader(f):
            if row.get("rollout/ep_rew_mean"):
                ts.append(float(row["time/total_timesteps"]))
                rew.append(float(row["rollout/ep_rew_mean"]))
    return np.array(ts), np.array(rew)
