"""Train stable-baselines3 agents on DoubleWell-v0 through the native vector env.

    dwo train --algo ppo --task suppress --seed 0 [--timesteps N] [--env-kwargs mu:0.24 u_max:0.1]
              [--shaping] [--tensorboard] [--out runs]

Hyperparameters come from ``agents/hyperparams/{algo}.yml`` (rl-zoo3 style, keyed by registered
env id: ``DoubleWell-v0`` (= ``DoubleWellSuppress-v0``) for suppress, ``DoubleWellJump-v0`` for
jump, each with ``env_kwargs``; rl-zoo3 reads the same files with ``-conf``). Every
run folder holds ``config.yml`` (hyperparameters and env_kwargs as used), ``command.txt``,
``args.json`` (seed, ...), ``versions.json``, ``progress.csv`` (SB3's logger: the learning curve),
optionally TensorBoard logs (``tb/``), and ``model.zip``; with periodic evaluation
``evaluations.csv``, ``best_model.zip`` and ``best.json``; with checkpoints
``checkpoints/model_{steps}_steps.zip`` (``resume`` continues from the latest). A run is
reproducible from its config and seed (same machine and versions; single-threaded torch).
"""

from __future__ import annotations

import csv
import hashlib
import json
import math
import os
import sys
import time
from pathlib import Path

import gymnasium
import numba
import numpy as np

import dwo_env
from dwo_env.vector_env import make_sb3_vec_env

from .evaluate import EVAL_SEED, evaluate, evaluation_kwargs
from .rollout import fast_policy
from .threads import torch_threads as _threads

HYPERPARAMS_DIR = Path(__file__).parent / "hyperparams"
ALGOS = ("ppo", "sac", "td3")

__all__ = ["load_hyperparams", "train", "make_model", "LinearSchedule", "widen_inputs", "algo_class", "load_run", "ALGOS",
           "make_eval_callback", "make_checkpoint_callback", "latest_checkpoint", "learning_curve",
           "TASK_METRIC", "parse_seeds", "parameters_sha256", "reset_log_std",
           "checked_log_std"]


def algo_class(algo: str):
    """The stable-baselines3 class of ``algo`` ("ppo", "sac" or "td3"); for "ppo",
    [`FastPPO`][agents.fast_ppo.FastPPO] (SB3's PPO with the same update, computed faster)."""
    if algo not in ALGOS:
        raise ValueError(f"algo={algo!r}: allowed {ALGOS}")
    import stable_baselines3 as sb3  # lazy: an optional extra, needed only here

    from .fast_ppo import FastPPO

    return {"ppo": FastPPO, "sac": sb3.SAC, "td3": sb3.TD3}[algo]


#: task -> the registered env id whose entry in the hyperparameter files is the task's
TASK_ENV_IDS = {"suppress": "DoubleWell-v0", "jump": "DoubleWellJump-v0"}


def _hp_key(task: str) -> str:
    if task not in TASK_ENV_IDS:
        raise ValueError(f"task={task!r}: allowed {sorted(TASK_ENV_IDS)}")
    return TASK_ENV_IDS[task]


def load_hyperparams(algo: str, task: str, path: str | os.PathLike | None = None) -> dict:
    """The hyperparameter dict for ``algo`` and ``task`` (a copy; ``env_kwargs`` included)."""
    import yaml  # lazy: an optional extra, needed only here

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
    import importlib

    import torch  # noqa: F401  (rl-zoo3 style strings may name torch.nn activations)

    # rl-zoo3's convention; its eval also knows importlib (agents.nets.FastTanh is named that way)
    return eval(spec, {"dict": dict, "nn": torch.nn, "torch": torch, "importlib": importlib})


class LinearSchedule:
    """rl-zoo3's ``lin_<value>`` schedule: ``value * progress_remaining`` (from ``value`` at the
    start of ``learn`` to 0 at its end), held at 0 past the end; a class, so a saved model
    pickles it.

    SB3 finishes the rollout that crosses the step budget, so the last update sees a
    ``progress_remaining`` below 0 (by up to a rollout over the budget: -8191 for a 1-step run of
    256 envs x 32 steps). rl-zoo3's schedule, ``progress_remaining * value``, turns the learning
    rate negative there (gradient ascent); this one gives 0."""

    def __init__(self, initial_value):
        self.initial_value = float(initial_value)

    def __call__(self, progress_remaining: float) -> float:
        return max(float(progress_remaining), 0.0) * self.initial_value

    def __repr__(self):
        return f"LinearSchedule({self.initial_value:g})"


#: Hyperparameters that may be given as rl-zoo3 schedules (``lin_3e-4``).
SCHEDULED = ("learning_rate", "clip_range")


def _schedule(key, value):
    """``value`` of hyperparameter ``key``, a ``lin_<x>`` string read as [`LinearSchedule`][agents.train]."""
    if isinstance(value, str) and value.startswith("lin_"):
        try:
            return LinearSchedule(float(value[4:]))
        except ValueError:
            pass
        raise ValueError(f"{key}={value!r}: a schedule is 'lin_<number>', e.g. 'lin_3e-4'")
    return value


def make_model(algo: str, hp: dict, venv, seed: int, tensorboard_log: str | None = None):
    """Build the SB3 model for ``algo`` with hyperparameters ``hp`` on ``venv`` (CPU);
    ``learning_rate`` and ``clip_range`` may be rl-zoo3 linear schedules (``lin_1e-3``:
    [`LinearSchedule`][agents.train])."""
    cls = algo_class(algo)
    skip = {"n_envs", "n_timesteps", "env_kwargs", "policy", "policy_kwargs", "normalize",
            "init_log_std"}
    kwargs = {k: _schedule(k, v) if k in SCHEDULED else v for k, v in hp.items() if k not in skip}
    return cls(hp.get("policy", "MlpPolicy"), venv, seed=seed, device="cpu", verbose=0,
               policy_kwargs=_policy_kwargs(hp.get("policy_kwargs")),
               tensorboard_log=tensorboard_log, **kwargs)


def _versions() -> dict:
    import stable_baselines3  # lazy: an optional extra, needed only here
    import torch  # lazy: an optional extra, needed only here

    return {"python": sys.version.split()[0], "numpy": np.__version__, "numba": numba.__version__,
            "gymnasium": gymnasium.__version__, "stable_baselines3": stable_baselines3.__version__,
            "torch": torch.__version__, "dwo_env": dwo_env.__version__}


#: The metric by which :func:`make_eval_callback` keeps the best model (higher is better; ties are
#: broken by the mean return): the fraction of regular starts (suppress), of commands met (jump).
TASK_METRIC = {"suppress": "regular", "jump": "met"}


def make_eval_callback(run, task: str, env_kwargs: dict, eval_freq: int, *, n: int = 8,
                       periods: float = 200, transient: int = 100, seed: int | None = None,
                       lyapunov: bool = True):
    """An SB3 callback evaluating the model every ``eval_freq`` steps (EvalCallback-style, with
    the project's own evaluation).

    Every ``eval_freq`` environment steps the model is evaluated (deterministic actions) with
    [`agents.evaluate.evaluate`][agents.evaluate.evaluate] on the unshaped task at fixed parameters
    ([`agents.evaluate.evaluation_kwargs`][agents.evaluate.evaluation_kwargs] of the training env kwargs); the metrics are
    logged as ``eval/*`` (``progress.csv``, TensorBoard) and appended to ``evaluations.csv``, and
    the model is saved as ``best_model.zip`` when it beats the best so far by
    [`TASK_METRIC`][agents.train] (ties broken by the return; ``best.json`` records which).

    Parameters
    ----------
    run : path
        The run folder (``evaluations.csv``, ``best_model.zip``, ``best.json``); an existing
        ``best.json`` (a resumed run) sets the score to beat.
    task : {"suppress", "jump"}
    env_kwargs : dict
        The training env kwargs; evaluated through ``evaluation_kwargs``.
    eval_freq : int
        Environment steps between evaluations (> 0).
    n, periods, transient, seed, lyapunov
        [`agents.evaluate.evaluate`][agents.evaluate.evaluate]'s arguments (seed: [`agents.evaluate.EVAL_SEED`][agents.evaluate]).
    """
    from stable_baselines3.common.callbacks import BaseCallback  # lazy: an optional extra, needed only here

    if int(eval_freq) <= 0:
        raise ValueError(f"eval_freq={eval_freq}: allowed > 0")
    run = Path(run)
    ekw = {k: v for k, v in evaluation_kwargs(env_kwargs).items() if k != "task"}
    metric = TASK_METRIC[task]

    class _Eval(BaseCallback):
        def __init__(self):
            super().__init__(verbose=0)
            self.next_eval = None
            self.best = None
            best = run / "best.json"
            if best.exists():
                b = json.loads(best.read_text())
                self.best = (b["metric_value"], b["return"])

        def _on_training_start(self):
            self.next_eval = (self.num_timesteps // int(eval_freq) + 1) * int(eval_freq)

        def _on_step(self) -> bool:
            if self.num_timesteps >= self.next_eval:
                while self.next_eval <= self.num_timesteps:
                    self.next_eval += int(eval_freq)
                self.evaluate_now()
            return True

        def evaluate_now(self):
            res = evaluate(fast_policy(self.model), task, env_kwargs=ekw, n=n, periods=periods, transient=transient,
                           seed=EVAL_SEED if seed is None else seed, lyapunov=lyapunov, keep_traces=0)
            m = res.metrics
            for key in ("return", "u_rms", "in_target", metric):
                self.logger.record(f"eval/{key}", float(m[key]))
            score = tuple(float(v) if math.isfinite(v) else -math.inf for v in (m[metric], m["return"]))
            is_best = self.best is None or score > self.best
            if is_best:
                self.best = score
                self.model.save(run / "best_model.zip")
                (run / "best.json").write_text(json.dumps(
                    {"timesteps": int(self.num_timesteps), "metric": metric, "metric_value": score[0],
                     "return": score[1], "n": n, "periods": periods}, indent=2))
            path = run / "evaluations.csv"
            new = not path.exists()
            with open(path, "a") as f:
                if new:
                    f.write(f"timesteps,{metric},return,u_rms,in_target,best\n")
                f.write(f"{self.num_timesteps},{m[metric]:.6g},{m['return']:.6g},{m['u_rms']:.6g},"
                        f"{m['in_target']:.6g},{int(is_best)}\n")

    return _Eval()


def make_checkpoint_callback(run, checkpoint_freq: int):
    """An SB3 callback saving ``checkpoints/model_{steps}_steps.zip`` every ``checkpoint_freq``
    environment steps and at the end of training (off-policy algorithms: also the replay buffer,
    ``checkpoints/replay_buffer.pkl``, the latest only), for [`train`][agents.train.train]'s ``resume``."""
    from stable_baselines3.common.callbacks import BaseCallback  # lazy: an optional extra, needed only here

    if int(checkpoint_freq) <= 0:
        raise ValueError(f"checkpoint_freq={checkpoint_freq}: allowed > 0")
    folder = Path(run) / "checkpoints"

    class _Checkpoint(BaseCallback):
        def _on_training_start(self):
            folder.mkdir(parents=True, exist_ok=True)
            self.next_save = (self.num_timesteps // int(checkpoint_freq) + 1) * int(checkpoint_freq)

        def _on_step(self) -> bool:
            if self.num_timesteps >= self.next_save:
                self.save()
                while self.next_save <= self.num_timesteps:
                    self.next_save += int(checkpoint_freq)
            return True

        def _on_training_end(self):
            self.save()

        def save(self):
            self.model.save(folder / f"model_{self.num_timesteps}_steps.zip")
            if hasattr(self.model, "replay_buffer") and self.model.replay_buffer is not None:
                self.model.save_replay_buffer(folder / "replay_buffer.pkl")

    return _Checkpoint()


def latest_checkpoint(run) -> tuple[Path, int] | None:
    """``(path, steps)`` of the run's checkpoint with the most steps, or None."""
    best = None
    for p in (Path(run) / "checkpoints").glob("model_*_steps.zip"):
        try:
            steps = int(p.name[len("model_"):-len("_steps.zip")])
        except ValueError:
            continue
        if best is None or steps > best[1]:
            best = (p, steps)
    return best


def _make_logger(run: Path, tensorboard: bool):
    # lazy: an optional extra, needed only here
    from stable_baselines3.common.logger import CSVOutputFormat, Logger, make_output_format

    formats = [CSVOutputFormat(str(run / "progress.csv"))]
    if tensorboard:
        try:
            formats.append(make_output_format("tensorboard", str(run / "tb")))
        except (ImportError, AssertionError) as exc:  # SB3 asserts that tensorboard is importable
            raise ImportError("tensorboard=True needs the tensorboard package: "
                              "pip install -e .[agents] (or pip install tensorboard)") from exc
    return Logger(str(run), formats)


def train(algo: str = "ppo", task: str = "suppress", seed: int = 0, *, timesteps: int | None = None,
          env_kwargs: dict | None = None, hyperparams: dict | None = None, out: str = "runs",
          name: str | None = None, tensorboard: bool = False, progress_bar: bool = True,
          torch_threads: int | None = None, command: str | None = None, callback=None,
          init_model: str | os.PathLike | None = None, config: dict | None = None,
          eval_freq: int = 0, eval_n: int = 8, eval_periods: float = 200, eval_transient: int = 100,
          checkpoint_freq: int = 0, resume: str | os.PathLike | None = None) -> Path:
    """Train one agent; returns its run folder (see the module docstring for its contents).

    Parameters
    ----------
    algo : {"ppo", "sac", "td3"}
    task : {"suppress", "jump"}
    seed : int
        Seeds SB3 (torch, numpy) and the envs (env i gets ``seed + i``).
    timesteps : int, optional
        Overrides the config's ``n_timesteps`` (with ``resume``: the new total).
    env_kwargs : dict, optional
        Updates the config's ``env_kwargs`` (DoubleWell-v0 arguments).
    hyperparams : dict, optional
        Updates the config (e.g. ``{"learning_rate": 1e-4}``).
    config : dict, optional
        The complete hyperparameter dict (``env_kwargs`` included), used instead of
        ``agents/hyperparams/{algo}.yml`` (a model card's, for ``dwo reproduce``).
    callback : SB3 callback, optional
        Passed to ``model.learn``.
    init_model : path, optional
        Start from this saved model's weights (fine-tuning, e.g. a curriculum over effort
        weights or ``u_max``); recorded in the config. A model with fewer observation columns
        (no ``observe_params``) is widened by [`widen_inputs`][agents.train.widen_inputs] (zero weights on the new
        columns: the same policy to start with). The hyperparameter ``init_log_std`` (a float)
        then sets the warm start's exploration: the Gaussian policy's state-independent
        ``log_std`` (every action dimension) is set to it after the weights are loaded (a
        fine-tune for a wider task needs more exploration than the converged warm start keeps;
        [`reset_log_std`][agents.train.reset_log_std]). It is refused without ``init_model``:
        a fresh model takes ``policy_kwargs``' ``log_std_init``.
    eval_freq : int
        > 0: evaluate every ``eval_freq`` steps with [`agents.evaluate.evaluate`][agents.evaluate.evaluate] (``eval_n``
        starts, ``eval_periods`` periods, ``eval_transient``) and keep ``best_model.zip`` by
        [`TASK_METRIC`][agents.train] ([`make_eval_callback`][agents.train.make_eval_callback]). 0: no periodic evaluation.
    checkpoint_freq : int
        > 0: save ``checkpoints/model_{steps}_steps.zip`` every ``checkpoint_freq`` steps and at
        the end ([`make_checkpoint_callback`][agents.train.make_checkpoint_callback]). 0: no checkpoints.
    resume : path, optional
        A run folder to continue from its latest checkpoint: its config, seed and callbacks'
        state (best score) are reused and training runs on to ``timesteps`` (or the config's
        ``n_timesteps``) in total; the step count continues from the checkpoint's. The earlier
        ``progress.csv`` is kept as ``progress.part{k}.csv`` ([`learning_curve`][agents.train.learning_curve] joins them).
        Not bitwise identical to an uninterrupted run: the envs restart from fresh initial
        conditions (seeded ``seed + steps``) and the torch RNG is reseeded likewise.
    torch_threads : int, optional
        torch's thread count during the run (restored after). None: the kit's rule
        (`agents.threads`: ``DWO_TORCH_THREADS`` if set, torch's own setting if
        ``OMP_NUM_THREADS`` is set, else 1; torch's default threads made PPO slower on the
        2-core machine: ``benchmarks/bench_train.py`` prints the ratio).
    """
    import torch  # noqa: F401  (loaded before the thread count is set)

    with _threads(torch_threads):
        return _train(algo, task, seed, timesteps, env_kwargs, hyperparams, out, name, tensorboard,
                      progress_bar, command, callback, init_model, config, eval_freq, eval_n,
                      eval_periods, eval_transient, checkpoint_freq, resume)


def _train(algo, task, seed, timesteps, env_kwargs, hyperparams, out, name, tensorboard, progress_bar,
           command, callback, init_model, config, eval_freq, eval_n, eval_periods, eval_transient,
           checkpoint_freq, resume) -> Path:
    """[`train`][agents.train.train]'s body, under its torch thread count."""
    import yaml  # lazy: an optional extra, needed only here
    from stable_baselines3.common.vec_env import VecMonitor  # lazy: an optional extra, needed only here

    start = None
    if resume is not None:
        run = Path(resume)
        if not (run / "config.yml").exists():
            raise ValueError(f"resume={str(resume)!r}: not a run folder (no config.yml)")
        start = latest_checkpoint(run)
        if start is None:
            raise ValueError(f"resume={str(resume)!r}: no checkpoints/model_*_steps.zip (train with "
                             "checkpoint_freq > 0)")
        cfg = yaml.safe_load((run / "config.yml").read_text())
        algo, task = cfg.pop("algo"), cfg.pop("task")
        hp = cfg
        seed = int(json.loads((run / "args.json").read_text())["seed"])
        if timesteps is not None:
            hp["n_timesteps"] = int(timesteps)
        if int(float(hp["n_timesteps"])) <= start[1]:
            raise ValueError(f"resume: the latest checkpoint has {start[1]} steps, the target is "
                             f"{int(float(hp['n_timesteps']))}; pass a larger timesteps")
    else:
        if config is not None:
            hp = dict(config)
            hp["env_kwargs"] = dict(hp.get("env_kwargs") or {})
            hp["env_kwargs"].setdefault("task", task)
        else:
            hp = load_hyperparams(algo, task)
        if hyperparams:
            hp.update(hyperparams)
        if env_kwargs:
            hp["env_kwargs"].update(env_kwargs)
        if timesteps is not None:
            hp["n_timesteps"] = int(timesteps)
        if hp.get("init_log_std") is not None:  # refused before the run folder is made
            if init_model is None:
                raise ValueError(f"init_log_std={hp['init_log_std']!r}: only with init_model (a "
                                 "fresh model takes policy_kwargs' log_std_init)")
            checked_log_std(hp["init_log_std"])
        run = Path(out) / (name or f"{algo}_{task}_s{seed}_{time.strftime('%Y%m%d-%H%M%S')}")
        run.mkdir(parents=True, exist_ok=True)
    n_timesteps = int(float(hp["n_timesteps"]))
    done = start[1] if start else 0
    # info_keys=(): the learner reads no per-step info key (building the dicts costs as much as
    # the batched step); SB3's terminal_observation and TimeLimit.truncated are still passed
    venv = VecMonitor(make_sb3_vec_env(int(hp.get("n_envs", 1)), seed=seed + done, info_keys=(),
                                       **hp["env_kwargs"]))
    if start:
        model = algo_class(algo).load(start[0], env=venv, device="cpu")
        model.set_random_seed(seed + done)
        buf = run / "checkpoints" / "replay_buffer.pkl"
        if hasattr(model, "replay_buffer") and buf.exists():
            model.load_replay_buffer(buf)
        k = len(list(run.glob("progress.part*.csv")))
        if (run / "progress.csv").exists():
            (run / "progress.csv").rename(run / f"progress.part{k}.csv")
    else:
        model = make_model(algo, hp, venv, seed)
        if init_model is not None:
            src = algo_class(algo).load(init_model, device="cpu")
            if src.observation_space.shape == model.observation_space.shape:
                model.set_parameters(src.get_parameters())
            else:
                widen_inputs(src.policy, model.policy)
            hp["init_model"] = str(init_model)
            if hp.get("init_log_std") is not None:
                reset_log_std(model.policy, hp["init_log_std"])
    model.set_logger(_make_logger(run, tensorboard))
    if not start:
        (run / "config.yml").write_text(yaml.safe_dump({"algo": algo, "task": task, **hp}, sort_keys=True))
        (run / "command.txt").write_text((command or " ".join(sys.argv)) + "\n")
        (run / "versions.json").write_text(json.dumps(_versions(), indent=2))
        first = {"algo": algo, "task": task, "seed": seed, "n_timesteps": n_timesteps}
        if eval_freq:  # what chose best_model.zip: a card shipped from it records this (dwo reproduce)
            first["eval"] = {"eval_freq": int(eval_freq), "eval_n": int(eval_n),
                             "eval_periods": float(eval_periods), "eval_transient": int(eval_transient)}
        (run / "args.json").write_text(json.dumps(first, indent=2))
    else:
        with open(run / "command.txt", "a") as f:
            f.write((command or " ".join(sys.argv)) + f"  # resumed at {done} steps\n")
    callbacks = [c for c in (callback,) if c is not None]
    if eval_freq:
        callbacks.append(make_eval_callback(run, task, hp["env_kwargs"], eval_freq, n=eval_n,
                                            periods=eval_periods, transient=eval_transient))
    if checkpoint_freq:
        callbacks.append(make_checkpoint_callback(run, checkpoint_freq))
    t0 = time.perf_counter()
    model.learn(n_timesteps - done, progress_bar=progress_bar, callback=callbacks or None,
                reset_num_timesteps=not start)
    wall = time.perf_counter() - t0
    model.save(run / "model.zip")
    args = json.loads((run / "args.json").read_text())  # the start's record (and a resumed run's totals)
    wall_total = wall + float(args.get("wall_s", 0.0))
    args.update({"algo": algo, "task": task, "seed": seed, "n_timesteps": int(model.num_timesteps),
                 "wall_s": wall_total, "steps_per_s": (model.num_timesteps - done) / wall})
    if start:
        args.setdefault("resumed_from", []).append(done)
    (run / "args.json").write_text(json.dumps(args, indent=2))
    venv.close()
    return run


def parameters_sha256(model) -> str:
    """sha256 of a model's policy weights: each tensor of ``model.policy.state_dict()`` in order,
    its name, dtype, shape and bytes. Two models with bitwise equal weights share it whatever
    their zip files hold besides (SB3's zips record when and where they were written), so it tells
    whether a retrain rebuilt the same model (``dwo reproduce``)."""
    h = hashlib.sha256()
    for name, t in model.policy.state_dict().items():
        t = t.detach().cpu().contiguous()
        h.update(f"{name}:{t.dtype}:{tuple(t.shape)}:".encode())
        h.update(t.numpy().tobytes())
    return h.hexdigest()


def checked_log_std(value) -> float:
    """``value`` (an ``init_log_std``) as a float; a ValueError naming it unless it is a finite
    number in [-20, 2]."""
    try:
        v = float(value)
    except (TypeError, ValueError):
        v = math.nan
    if not (math.isfinite(v) and -20.0 <= v <= 2.0):
        raise ValueError(f"init_log_std={value!r}: allowed a finite number in [-20, 2]")
    return v


def reset_log_std(policy, value) -> None:
    """Set an actor-critic policy's state-independent ``log_std`` (a Gaussian policy without
    gSDE: PPO's default) to ``value`` in every action dimension, in place (the ``init_log_std``
    of [`train`][agents.train.train]'s warm start).

    Raises
    ------
    ValueError
        ``value`` is not a finite number in [-20, 2], or the policy has no such ``log_std``.
    """
    import torch  # lazy: an optional extra, needed only here

    v = checked_log_std(value)
    log_std = getattr(policy, "log_std", None)
    if not isinstance(log_std, torch.nn.Parameter) or getattr(policy, "use_sde", False):
        raise ValueError(f"init_log_std: {type(policy).__name__} has no state-independent "
                         "log_std (only a Gaussian actor-critic policy without gSDE, PPO's "
                         "default, has one)")
    with torch.no_grad():
        log_std.fill_(v)


def widen_inputs(src_policy, dst_policy) -> None:
    """Copy ``src_policy``'s weights into ``dst_policy`` whose observations have extra trailing
    columns (e.g. ``observe_params``): the new input columns get zero weights, so ``dst``
    computes exactly ``src``'s outputs on the old columns (a warm start for a domain-randomized
    agent from a single-point one). Every other tensor must have the same shape. Only for PPO's
    actor-critic policies, whose first layers read the observation alone (SAC and TD3 critics
    read (observation, action), so the new columns would not be the last ones)."""
    import torch  # lazy: an optional extra, needed only here
    # lazy: an optional extra, needed only here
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
    """``(timesteps, mean episode reward)`` from a run's ``progress.csv`` (a resumed run's
    earlier parts ``progress.part{k}.csv`` first)."""
    run = Path(run)
    parts = sorted(run.glob("progress.part*.csv"), key=lambda p: int(p.name[len("progress.part"):-4]))
    ts, rew = [], []
    for path in parts + [run / "progress.csv"]:
        with open(path) as f:
            for row in csv.DictReader(f):
                if row.get("rollout/ep_rew_mean"):
                    ts.append(float(row["time/total_timesteps"]))
                    rew.append(float(row["rollout/ep_rew_mean"]))
    return np.array(ts), np.array(rew)


def parse_seeds(spec) -> list[int]:
    """Seeds from ``"0-4"``, ``"0,2,5"``, ``"1-3,7"`` or an int (non-negative, no repeats)."""
    if isinstance(spec, (int, np.integer)):
        return [int(spec)]
    seeds = []
    for part in str(spec).split(","):
        part = part.strip()
        try:
            if "-" in part:
                a, b = (int(x) for x in part.split("-", 1))
                if b < a:
                    raise ValueError
                seeds += list(range(a, b + 1))
            else:
                seeds.append(int(part))
        except ValueError:
            raise ValueError(f"seeds={spec!r}: expected e.g. '0-4' or '0,2,5' (non-negative integers)") from None
    if any(x < 0 for x in seeds) or len(set(seeds)) != len(seeds):
        raise ValueError(f"seeds={spec!r}: seeds must be non-negative and distinct")
    return seeds


def load_run(run) -> tuple:
    """``(model, env_kwargs, name)`` of a run folder written by [`agents.train.train`][agents.train.train]."""
    import yaml  # lazy: an optional extra, needed only here

    run = Path(run)
    cfg = yaml.safe_load((run / "config.yml").read_text())
    kw = {k: v for k, v in dict(cfg.get("env_kwargs") or {}).items() if k != "task"}
    return algo_class(cfg["algo"]).load(run / "model.zip", device="cpu"), kw, run.name
