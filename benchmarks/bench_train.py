"""Training benchmark (issue 19): time-to-solution per task, training throughput, and the two
ceilings (env only, policy only), every ratio taken in this run.

    python benchmarks/bench_train.py [--tasks suppress jump noninvasive] [--seeds 0,1,2]
                                     [--tts-configs [old] [prev] new] [--quick]

**Time-to-solution** of a task and configuration is the wall time of
[`agents.train.train`][agents.train.train] (what ``dwo train --task X`` runs, in this process: model and envs
built, training) until the model passes the task's own criterion, judged by the kit's
evaluation ([`agents.evaluate.evaluate`][agents.evaluate.evaluate], the model cards' evaluation: 32 held-out starts of
seed 1000, 500 forcing periods, the unshaped task at the training parameters):

* suppress: at least 90% of the starts regular (lambda1 < 0 and K < 0.1) with RMS u <= 0.01
  (the mean over starts) at mu = 0.24;
* jump: at least 95% of the switch commands met within 5 periods at u_max = 0.1;
* noninvasive (the PPO approach of [`agents.noninvasive`][agents.noninvasive] with its OGY locks, the shipped
  card's radius and reward, PPO with its own settings `agents.noninvasive.APPROACH_PPO`): at least
  95% of the starts captured. The untrained approach network already meets it (its actions are
  ~0 at log_std_init -4.5, and the locks on all 8 orbits capture every start within 500 periods
  on their own, docs/noninvasive.md): its time-to-solution is the setup, a first pass at 0 steps.

The model is judged before training (step 0: a criterion that the untrained policy already
meets shows as a first pass at 0 steps), every ``--check-every`` environment steps (default: an
eighth of the run) and at the end; the clock stops while it is judged (a cheap screen, 8 starts of 200 periods,
first; the full judge only when the screen is within reach), so the time is training alone.
A run trains to its configuration's ``n_timesteps`` (``--stop-at-pass``: to the first pass);
the table gives the first passing check (steps, seconds) and whether the final model passes,
which is what ``dwo train`` with that configuration delivers. Several seeds: median and worst.
The judge evaluates through [`agents.rollout.numpy_policy`][agents.rollout] (the deterministic MLP forward
in numpy; the same statistics as ``predict``, tested).

**Throughput** (env-steps/s of ``train``, in alternating blocks, medians of ``--repeats``):
the configuration before issue 19 (`OLD`, 16 envs, n_steps 512, batch 512, 10 epochs), the
first tuning (`PREV`, 256 envs x 32 steps, tanh, SB3's Adam) and the tuned one of
``agents/hyperparams/ppo.yml`` (``new``), all trained by the kit's
[`FastPPO`][agents.fast_ppo.FastPPO]; the tuned one with SB3's own ``PPO.train`` (the same update,
bitwise: the ratio is FastPPO's gain); the tuned one with torch's default
thread count against one thread; a plain SB3 PPO (SB3's defaults on ``make_sb3_vec_env``) with
torch's default threads against one thread (the README's note).

**Ceilings**: env only, ``make_sb3_vec_env(n_envs)`` stepping uniform random actions (the SB3
adapter over the native vector env, what training steps); policy only, the same MLP and batch in
torch: the rollout forward (``n_envs`` rows per env step) and the update (``n_epochs`` passes of
minibatches of ``batch_size`` over a rollout of ``n_envs * n_steps`` samples: forward, PPO loss,
backward, Adam step), expressed as env-steps/s (``policy``: the two in series; an estimate
of SB3's own loop, which a run can beat by a few percent); and the numpy forward against
torch's ``predict`` on 32 rows (the judge's batch).

The two cores here are shared: the machine's load (``os.getloadavg``) is printed before and
after; compare ratios of one run, not absolute numbers across runs.
"""

from __future__ import annotations

import argparse
import copy
import math
import os
import sys
import tempfile
import time
import types
import warnings
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # a checkout's agents/ first

#: The PPO configuration before issue 19 (agents/hyperparams/ppo.yml then), env_kwargs included.
OLD = {
    "suppress": {"n_envs": 16, "n_timesteps": 4e6, "policy": "MlpPolicy", "n_steps": 512, "batch_size": 512,
                 "gae_lambda": 0.95, "gamma": 0.995, "n_epochs": 10, "ent_coef": 0.0, "learning_rate": 3e-4,
                 "clip_range": 0.2, "use_sde": False,
                 "policy_kwargs": "dict(log_std_init=-1.0, net_arch=dict(pi=[64, 64], vf=[64, 64]))",
                 "env_kwargs": {"task": "suppress", "mu": 0.24, "u_max": 0.1, "max_periods": 50,
                                "effort_weight": 3.0}},
    "jump": {"n_envs": 16, "n_timesteps": 2e6, "policy": "MlpPolicy", "n_steps": 512, "batch_size": 512,
             "gae_lambda": 0.95, "gamma": 0.99, "n_epochs": 10, "ent_coef": 0.0, "learning_rate": 3e-4,
             "clip_range": 0.2, "use_sde": True, "sde_sample_freq": 4,
             "policy_kwargs": "dict(log_std_init=-0.5, squash_output=True, net_arch=dict(pi=[64, 64], "
                              "vf=[64, 64]))",
             "env_kwargs": {"task": "jump", "mu": 0.05, "u_max": 0.1, "max_periods": 50,
                            "command_periods": 10, "shaping": True, "shaping_weight": 5.0}},
}
OLD["noninvasive"] = OLD["suppress"]

#: The first tuning of issue 19 (agents/hyperparams/ppo.yml at commit 513efb9): 256 envs x 32
#: steps, tanh 64x64, SB3's Adam; its env_kwargs are those of OLD.
PREV = {
    "suppress": dict(OLD["suppress"], n_envs=256, n_timesteps=2e6, n_steps=32, batch_size=1024, gamma=0.98,
                     n_epochs=5, learning_rate=1e-3),
    "jump": dict(OLD["jump"], n_envs=256, n_timesteps=1e6, n_steps=32, batch_size=2048, n_epochs=5,
                 learning_rate=1e-3),
}

#: The shipped non-invasive agent's approach settings (its model card) used for its task here.
NONINVASIVE = {"radius": 0.02, "time_weight": 0.01, "effort_scale": 1e-4, "log_std_init": -4.5,
               "gamma": 0.995, "mu": 0.24, "u_max": 0.1, "max_periods": 50}

#: The criteria of issue 19: (metric, threshold) pairs that must all hold.
CRITERIA = {"suppress": "regular >= 0.90 and u_rms <= 0.01", "jump": "met >= 0.95",
            "noninvasive": "captured >= 0.95"}
JUDGE = dict(n=32, periods=500, seed=1000)
SCREEN = dict(n=8, periods=200, seed=1000)


def _passes(task, m, screen=False):
    """Whether metrics ``m`` meet the task's criterion (``screen``: within reach of it on the
    8-start screen, one start short allowed)."""
    slack = 1.0 / SCREEN["n"] + 1e-9 if screen else 0.0
    if task == "suppress":
        return m["regular"] >= 0.90 - slack and m["u_rms"] <= 0.01 * (1.2 if screen else 1.0)
    if task == "jump":
        return m["met"] >= 0.95 - (0.1 if screen else 0.0)
    return m["captured"] >= 0.95 - slack


def load():
    """``os.getloadavg()`` as text."""
    return "load average %.2f %.2f %.2f" % os.getloadavg()


def new_config(task):
    """The tuned configuration of ``agents/hyperparams/ppo.yml`` for ``task`` (noninvasive: the
    approach's own, [`agents.noninvasive.APPROACH_PPO`][agents.noninvasive], with the card's 1.5e6 steps)."""
    from agents.train import load_hyperparams

    if task == "noninvasive":
        from agents.noninvasive import APPROACH_PPO

        return dict(copy.deepcopy(APPROACH_PPO), n_timesteps=1.5e6,
                    env_kwargs=load_hyperparams("ppo", "suppress")["env_kwargs"])
    return load_hyperparams("ppo", task)


def config(task, which):
    """The configuration ``which`` ("old", "prev" or "new") of ``task``."""
    if which == "new":
        return new_config(task)
    return copy.deepcopy({"old": OLD, "prev": PREV}[which][task])


class Judge:
    """Judges a model (or an approach policy with its locks) against the task's criterion."""

    def __init__(self, task, env_kwargs, locks_spec=None):
        from agents.evaluate import evaluation_kwargs

        self.task = task
        self.eval_task = "suppress" if task == "noninvasive" else task
        self.ekw = {k: v for k, v in evaluation_kwargs(env_kwargs).items() if k != "task"}
        self.locks_spec = locks_spec
        self.seconds = 0.0
        self.calls = 0

    def policy(self, model):
        from agents.rollout import numpy_policy

        pol = numpy_policy(model)
        if self.task != "noninvasive":
            return pol
        from agents.controllers import OGYLock
        from agents.noninvasive import locks_from_spec
        from dwo_env import OscillatorParams

        P = OscillatorParams(mu=self.ekw["mu"])
        return OGYLock(pol, locks_from_spec(P, self.ekw["u_max"], self.locks_spec))

    def __call__(self, model, full=True):
        """``(passed, metrics)``; ``full=False``: the screen only."""
        from agents.evaluate import evaluate

        t0 = time.perf_counter()
        pol = self.policy(model)
        lyap = self.task == "suppress"  # regular needs lambda1; the others' criteria do not
        res = evaluate(pol, self.eval_task, env_kwargs=self.ekw, lyapunov=lyap, keep_traces=0, **SCREEN)
        ok = _passes(self.task, res.metrics, screen=True)
        if ok and full:
            res = evaluate(pol, self.eval_task, env_kwargs=self.ekw, lyapunov=lyap, keep_traces=0, **JUDGE)
            ok = _passes(self.task, res.metrics)
        elif full:
            ok = False
        self.seconds += time.perf_counter() - t0
        self.calls += 1
        return ok, res.metrics


def _judge_callback(judge, check_every, t0, stop_at_pass, record):
    """An SB3 callback judging the model every ``check_every`` steps, the clock (started at
    ``t0``) stopped meanwhile; fills ``record``."""
    from stable_baselines3.common.callbacks import BaseCallback

    class _Cb(BaseCallback):
        def _on_training_start(self):
            self.next = check_every
            self.check()  # the untrained policy: is the criterion met before any learning?

        def _on_step(self):
            if stop_at_pass and record["first"] is not None:  # passed before training
                return False
            if self.num_timesteps < self.next:
                return True
            while self.next <= self.num_timesteps:
                self.next += check_every
            return self.check()

        def check(self):
            elapsed = time.perf_counter() - t0 - judge.seconds
            ok, m = judge(self.model)
            record["checks"].append((int(self.num_timesteps), elapsed, ok, m))
            if ok and record["first"] is None:
                record["first"] = (int(self.num_timesteps), elapsed)
                if stop_at_pass:
                    return False
            return True

    return _Cb()


def time_to_solution(task, hp, seed, *, check_every=None, max_steps=None, stop_at_pass=False, out=None):
    """One run of ``task`` with configuration ``hp``: a dict with ``first`` (steps, seconds of
    the first passing check, or None), ``final_ok``, ``steps``, ``train_s`` (training wall time,
    the judging excluded), ``steps_per_s``, ``judge_s`` and the checks."""
    import torch  # noqa: F401

    from agents.threads import torch_threads

    hp = copy.deepcopy(hp)
    steps = int(float(hp["n_timesteps"]))
    if max_steps:
        steps = min(steps, int(max_steps))
    hp["n_timesteps"] = steps
    check_every = int(check_every or max(steps // 8, 1))
    if out is None:
        with tempfile.TemporaryDirectory(prefix="bench_train_") as tmp:
            return time_to_solution(task, hp, seed, check_every=check_every, stop_at_pass=stop_at_pass,
                                    out=tmp)
    record = {"first": None, "checks": []}
    with torch_threads():
        if task == "noninvasive":
            return _noninvasive_run(hp, seed, steps, check_every, stop_at_pass, out, record)
        from agents.train import train

        judge = Judge(task, hp["env_kwargs"])
        t0 = time.perf_counter()
        cb = _judge_callback(judge, check_every, t0, stop_at_pass, record)
        run = train("ppo", task, seed, config=hp, out=out, name=f"{task}_s{seed}", progress_bar=False,
                    callback=cb, command="benchmarks/bench_train.py")
        train_s = time.perf_counter() - t0 - judge.seconds
        return _finish(task, run, judge, record, train_s, stop_at_pass)


def _finish(task, run, judge, record, train_s, stop_at_pass, model=None):
    import json

    from agents.train import algo_class

    if model is None:
        model = algo_class("ppo").load(Path(run) / "model.zip", device="cpu")
        done = int(json.loads((Path(run) / "args.json").read_text())["n_timesteps"])
    else:
        done = int(model.num_timesteps)
    last = record["checks"][-1] if record["checks"] else None
    if last is not None and last[0] == done:
        final_ok, final_m = last[2], last[3]
    elif stop_at_pass and record["first"] is not None:
        final_ok, final_m = True, record["checks"][-1][3]
    else:
        final_ok, final_m = judge(model)
        if final_ok and record["first"] is None:
            record["first"] = (done, train_s)
    return {"first": record["first"], "final_ok": final_ok, "final_metrics": final_m, "steps": done,
            "train_s": train_s, "steps_per_s": done / train_s, "judge_s": judge.seconds,
            "checks": record["checks"]}


def _noninvasive_run(hp, seed, steps, check_every, stop_at_pass, out, record):
    """[`agents.noninvasive.train_approach`][agents.noninvasive.train_approach]'s setup (the card's settings, ``hp`` for PPO)
    with the judging callback."""
    from stable_baselines3.common.vec_env import VecMonitor

    from agents.noninvasive import LockedApproach, lock_spec, upo_locks
    from agents.train import make_model
    from dwo_env import OscillatorParams
    from dwo_env.vector_env import make_sb3_vec_env

    s = NONINVASIVE
    t0 = time.perf_counter()
    P = OscillatorParams(mu=s["mu"])
    locks = upo_locks(P, s["u_max"], max_period=2, radius=s["radius"], R=1000.0)
    hp["gamma"] = s["gamma"]
    hp["policy_kwargs"] = f"dict(log_std_init={s['log_std_init']}, net_arch=dict(pi=[64, 64], vf=[64, 64]))"
    env_kwargs = {"task": "suppress", "mu": s["mu"], "u_max": s["u_max"], "max_periods": s["max_periods"]}
    base = make_sb3_vec_env(int(hp["n_envs"]), seed=seed, max_episode_steps=int(s["max_periods"] * 20),
                            **env_kwargs)
    venv = VecMonitor(LockedApproach(base, locks, s["effort_scale"], s["time_weight"]))
    model = make_model("ppo", hp, venv, seed)
    judge = Judge("noninvasive", env_kwargs, locks_spec=lock_spec(locks))
    cb = _judge_callback(judge, check_every, t0, stop_at_pass, record)
    model.learn(steps, callback=cb)
    train_s = time.perf_counter() - t0 - judge.seconds
    return _finish("noninvasive", None, judge, record, train_s, stop_at_pass, model=model)


def train_throughput(hp, task, steps, threads=None, sb3_update=False):
    """Env-steps/s of [`agents.train.train`][agents.train.train] with ``hp`` for ``steps`` steps (model and envs
    built outside the clock: one rollout first, then ``steps`` timed); ``sb3_update``: with SB3's
    ``PPO.train`` in place of [`FastPPO`][agents.fast_ppo.FastPPO]'s (the same update, bitwise)."""
    import torch  # noqa: F401
    from stable_baselines3.common.vec_env import VecMonitor

    from agents.threads import torch_threads
    from agents.train import make_model
    from dwo_env.vector_env import make_sb3_vec_env

    hp = copy.deepcopy(hp)
    with torch_threads(threads):
        venv = VecMonitor(make_sb3_vec_env(int(hp["n_envs"]), seed=0, info_keys=(), **hp["env_kwargs"]))
        model = make_model("ppo", hp, venv, 0)
        if sb3_update:
            from stable_baselines3 import PPO

            model.train = types.MethodType(PPO.train, model)
        model.learn(int(hp["n_envs"]) * int(hp["n_steps"]))  # warm-up rollout and update
        t0 = time.perf_counter()
        model.learn(steps, reset_num_timesteps=False)
        return steps / (time.perf_counter() - t0)


def plain_sb3_seconds(steps, threads):
    """Seconds of a plain SB3 PPO (SB3's defaults) on ``make_sb3_vec_env(4)`` for ``steps``
    steps with ``threads`` torch threads (None: torch's default count at start-up)."""
    import stable_baselines3 as sb3
    import torch

    from dwo_env.vector_env import make_sb3_vec_env

    old = torch.get_num_threads()
    torch.set_num_threads(threads or _DEFAULT_THREADS)
    try:
        model = sb3.PPO("MlpPolicy", make_sb3_vec_env(4, seed=0, task="suppress"), n_steps=steps // 4,
                        seed=0, device="cpu")
        t0 = time.perf_counter()
        model.learn(steps)
        return time.perf_counter() - t0
    finally:
        torch.set_num_threads(old)


def env_ceiling(n_envs, env_kwargs, steps):
    """Env-steps/s of ``make_sb3_vec_env(n_envs)`` stepping uniform random actions."""
    from dwo_env.vector_env import make_sb3_vec_env

    venv = make_sb3_vec_env(n_envs, seed=0, info_keys=(), **env_kwargs)
    venv.reset()
    rng = np.random.default_rng(0)
    acts = rng.uniform(-1, 1, size=(64, n_envs, 1)).astype(np.float32)
    n = max(steps // n_envs, 1)
    for k in range(8):
        venv.step(acts[k])
    t0 = time.perf_counter()
    for k in range(n):
        venv.step(acts[k % 64])
    return n * n_envs / (time.perf_counter() - t0)


def policy_ceiling(hp, reps=3):
    """``(rollout forward, update, combined)`` env-steps/s of the PPO policy of ``hp`` in torch:
    the forward on ``n_envs`` rows per env step, the update of one rollout
    (``n_epochs * n_envs * n_steps / batch_size`` minibatches of forward, loss, backward, Adam)."""
    import torch
    from agents.threads import torch_threads
    from agents.train import make_model
    from dwo_env.vector_env import make_sb3_vec_env

    hp = copy.deepcopy(hp)
    n_envs, n_steps, bs, ep = int(hp["n_envs"]), int(hp["n_steps"]), int(hp["batch_size"]), int(hp["n_epochs"])
    with torch_threads(), warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)  # the 2-env buffer is smaller than a batch
        model = make_model("ppo", hp, make_sb3_vec_env(2, seed=0, **hp["env_kwargs"]), 0)
        pol = model.policy
        d = pol.observation_space.shape[0]
        g = torch.Generator().manual_seed(0)
        obs = torch.randn(n_envs, d, generator=g)
        k = 200
        fw = []
        for _ in range(reps):
            t0 = time.perf_counter()
            with torch.no_grad():
                for _ in range(k):
                    if hp.get("use_sde"):
                        pol.reset_noise(n_envs)
                    pol(obs)
            fw.append(k * n_envs / (time.perf_counter() - t0))
        b_obs = torch.randn(bs, d, generator=g)
        b_act = torch.rand(bs, 1, generator=g) * 1.8 - 0.9
        b_old = torch.randn(bs, generator=g)
        b_adv = torch.randn(bs, generator=g)
        b_ret = torch.randn(bs, generator=g)
        n_mb = max(ep * (n_envs * n_steps) // bs, 1)
        up = []
        for _ in range(reps):
            t0 = time.perf_counter()
            for _ in range(n_mb):
                values, logp, ent = pol.evaluate_actions(b_obs, b_act)
                ratio = torch.exp(logp - b_old)
                loss = -torch.min(b_adv * ratio, b_adv * torch.clamp(ratio, 0.8, 1.2)).mean() \
                    + 0.5 * ((b_ret - values.flatten()) ** 2).mean()
                pol.optimizer.zero_grad()
                loss.backward()
                torch.nn.utils.clip_grad_norm_(pol.parameters(), 0.5)
                pol.optimizer.step()
            up.append(n_envs * n_steps / (time.perf_counter() - t0))
    f, u = float(np.median(fw)), float(np.median(up))
    return f, u, 1.0 / (1.0 / f + 1.0 / u)


def numpy_vs_predict_us(hp, reps=300):
    """``(predict us, numpy us)`` per call on 32 rows for the PPO policy of ``hp``."""
    from agents.rollout import numpy_policy
    from agents.threads import torch_threads
    from agents.train import make_model
    from dwo_env.vector_env import make_sb3_vec_env

    with torch_threads(), warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)  # the 2-env buffer is smaller than a batch
        model = make_model("ppo", copy.deepcopy(hp), make_sb3_vec_env(2, seed=0, **hp["env_kwargs"]), 0)
        obs = np.random.default_rng(0).uniform(-1, 1, (32, model.observation_space.shape[0])).astype(np.float32)
        f = numpy_policy(model)
        out = []
        for fn in (lambda: model.predict(obs, deterministic=True), lambda: f(obs)):
            fn()
            t0 = time.perf_counter()
            for _ in range(reps):
                fn()
            out.append((time.perf_counter() - t0) / reps * 1e6)
    return tuple(out)


TORCH_TANH = "new, torch's tanh"  # the row of the tuned entry with nn.Tanh in place of FastTanh


def with_torch_tanh(hp):
    """``hp`` with [`agents.nets.FastTanh`][agents.nets.FastTanh] replaced by ``nn.Tanh`` (SB3's
    default), or None when ``hp`` does not use it."""
    pk = hp.get("policy_kwargs")
    name = "activation_fn=importlib.import_module('agents.nets').FastTanh, "
    if not isinstance(pk, str) or name not in pk:
        return None
    return dict(copy.deepcopy(hp), policy_kwargs=pk.replace(name, ""))


def _activation(cfg):
    """The hidden activation named in ``cfg``'s policy_kwargs ("tanh", SB3's default, "relu", or
    "fast tanh": [`agents.nets.FastTanh`][agents.nets.FastTanh])."""
    pk = str(cfg.get("policy_kwargs"))
    return "relu" if "ReLU" in pk else "fast tanh" if "FastTanh" in pk else "tanh"


def _fmt_s(x):
    return "-" if x is None or not math.isfinite(x) else f"{x:.1f}"


_DEFAULT_THREADS = None


def main(argv=None):
    global _DEFAULT_THREADS
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--tasks", nargs="+", default=["suppress", "jump"],
                    choices=("suppress", "jump", "noninvasive"), help="tasks timed to solution")
    ap.add_argument("--seeds", default="0,1,2", help="training seeds of the time-to-solution runs")
    ap.add_argument("--tts-configs", nargs="*", default=["new"], choices=("old", "prev", "new"),
                    help="configurations timed to solution (old: hours for three seeds on two cores)")
    ap.add_argument("--check-every", type=float, default=None, help="steps between judgements "
                    "(default: an eighth of the run)")
    ap.add_argument("--max-steps", type=float, default=None, help="cap on each run's steps")
    ap.add_argument("--stop-at-pass", action="store_true", help="stop each run at its first pass")
    ap.add_argument("--repeats", type=int, default=3, help="repeats of each throughput measurement")
    ap.add_argument("--no-throughput", action="store_true", help="time-to-solution only")
    ap.add_argument("--quick", action="store_true", help="smoke run (< 1 min): small budgets, one "
                    "seed, 20k-step runs that are not expected to pass")
    args = ap.parse_args(argv)
    import torch

    _DEFAULT_THREADS = torch.get_num_threads()
    from agents.train import parse_seeds

    seeds = parse_seeds(args.seeds)
    quick = args.quick
    if quick:
        seeds, args.repeats = seeds[:1], 1
    print(f"bench_train: {os.cpu_count()} cores, torch {torch.__version__} (default threads "
          f"{_DEFAULT_THREADS}); {load()}")
    t_start = time.perf_counter()
    tasks_tp = [t for t in args.tasks if t != "noninvasive"] or ["suppress"]
    if not args.no_throughput:
        rates, torch_tanh = {}, {}  # torch_tanh[task]: with_torch_tanh of its new entry (or None)
        print("\n== throughput (env-steps/s of train, medians of %d; same run)" % args.repeats)
        print(f"{'task':<10}{'config':<52}{'steps/s':>10}{'vs old':>9}")
        for task in tasks_tp:
            cfgs = {w: config(task, w) for w in ("old", "prev", "new")}
            rs = {"old": [], "prev": [], "new": [], "new, SB3's PPO.train": [], "new, torch default threads": []}
            plain = torch_tanh[task] = with_torch_tanh(cfgs["new"])
            if plain is not None:  # the same configuration with nn.Tanh: what FastTanh buys
                rs[TORCH_TANH] = []
            b_old = int(cfgs["old"]["n_envs"]) * int(cfgs["old"]["n_steps"])

            def n_steps_of(w):  # whole rollouts: 6 old ones, or about 24 old rollouts' worth of steps
                b = int(cfgs[w]["n_envs"]) * int(cfgs[w]["n_steps"])
                return b if quick else (6 * b if w == "old" else b * max(1, round(24 * b_old / b)))

            if quick:  # torch's default threads take minutes on a loaded machine
                del rs["new, torch default threads"]
            for _ in range(args.repeats):
                for w in ("old", "prev", "new"):
                    rs[w].append(train_throughput(cfgs[w], task, n_steps_of(w)))
                rs["new, SB3's PPO.train"].append(train_throughput(cfgs["new"], task, n_steps_of("new"),
                                                                   sb3_update=True))
                if plain is not None:
                    rs[TORCH_TANH].append(train_throughput(plain, task, n_steps_of("new")))
                if not quick:
                    rs["new, torch default threads"].append(train_throughput(cfgs["new"], task,
                                                                             n_steps_of("new"),
                                                                             _DEFAULT_THREADS))
            base = float(np.median(rs["old"]))
            rates[task] = {k: float(np.median(v)) for k, v in rs.items()}
            for key, v in rs.items():
                cfg = plain if key == TORCH_TANH else cfgs[key.split(",")[0]]
                label = f"{key} ({cfg['n_envs']}x{cfg['n_steps']}, b{cfg['batch_size']}, e{cfg['n_epochs']}, " \
                        f"{_activation(cfg)})"
                med = float(np.median(v))
                print(f"{task:<10}{label:<52}{med:>10.0f}{med / base:>8.2f}x", flush=True)
        if not quick:
            steps = 8192
            t1, td = [], []
            for _ in range(args.repeats):
                t1.append(plain_sb3_seconds(steps, 1))
                td.append(plain_sb3_seconds(steps, None))
            print(f"plain SB3 PPO (defaults, make_sb3_vec_env(4), {steps} steps): {np.median(td):.1f} s "
                  f"with torch's {_DEFAULT_THREADS} threads, {np.median(t1):.1f} s with 1: "
                  f"{np.median(td) / np.median(t1):.1f}x", flush=True)
        print("\n== ceilings (env-steps/s; same run)")
        print(f"{'task':<10}{'config':<18}{'env only':>12}{'policy fwd':>12}{'update':>12}{'policy':>12}"
              f"{'train':>10}{'train/min':>11}")
        for task in tasks_tp:
            plain = torch_tanh[task]
            for which in ("old", "prev", "new") + ((TORCH_TANH,) if plain is not None else ()):
                hp = plain if which == TORCH_TANH else config(task, which)
                env = env_ceiling(int(hp["n_envs"]), hp["env_kwargs"], 20_000 if quick else 400_000)
                f, u, c = policy_ceiling(hp, reps=1 if quick else args.repeats)
                tr = rates[task][which]
                print(f"{task:<10}{which:<18}{env:>12.0f}{f:>12.0f}{u:>12.0f}{c:>12.0f}{tr:>10.0f}"
                      f"{tr / min(env, c):>10.2f}x", flush=True)
        pu, nu = numpy_vs_predict_us(config(tasks_tp[0], "new"))
        print(f"deterministic action, 32 rows: predict {pu:.0f} us, numpy_policy {nu:.0f} us ({pu / nu:.1f}x)")
    every = "1/8 of the run" if args.check_every is None else f"{int(float(args.check_every))}"
    print(f"\n== time-to-solution (s of training to the first passing check; judged every {every} steps "
          "and at the end)" if not quick else "\n== time-to-solution (quick: one rollout, judged once)")
    for task in args.tasks:
        print(f"criterion {task}: {CRITERIA[task]} ({JUDGE['n']} starts of seed {JUDGE['seed']}, "
              f"{JUDGE['periods']} periods)")
    head = f"{'task':<12}{'config':<7}{'seed':>5}{'steps':>10}{'first pass':>15}{'s':>8}{'final':>7}" \
           f"{'steps/s':>9}{'judge s':>9}  final metrics"
    print(head)
    summary = []
    max_steps, check_every, tts_tasks = args.max_steps, args.check_every, args.tasks
    if quick:  # one short run judged once at its end (not expected to pass)
        max_steps, check_every, tts_tasks = 1, 10**12, args.tasks[:1]
    for task in tts_tasks:
        for which in args.tts_configs:
            if which == "prev" and task not in PREV:  # the approach kept its own settings
                print(f"{task:<12}{which:<7}  (the same configuration as new: the approach's own settings)")
                continue
            firsts, oks, rates = [], [], []
            for seed in seeds:
                r = time_to_solution(task, config(task, which), seed, max_steps=max_steps,
                                     check_every=check_every, stop_at_pass=args.stop_at_pass)
                fp = r["first"]
                m = r["final_metrics"]
                keys = {"suppress": ("regular", "u_rms"), "jump": ("met", "u_rms"),
                        "noninvasive": ("captured", "capture_time_median")}[task]
                mt = " ".join(f"{k}={m[k]:.4g}" for k in keys)
                print(f"{task:<12}{which:<7}{seed:>5}{r['steps']:>10}{(fp[0] if fp else '-'):>15}"
                      f"{_fmt_s(fp[1] if fp else None):>8}{('pass' if r['final_ok'] else 'FAIL'):>7}"
                      f"{r['steps_per_s']:>9.0f}{r['judge_s']:>9.1f}  {mt}", flush=True)
                firsts.append(fp[1] if fp else math.inf)
                oks.append(r["final_ok"])
                rates.append(r["steps_per_s"])
            summary.append((task, which, firsts, oks, rates))
    print(f"\n{'task':<12}{'config':<7}{'seeds':>6}{'passed':>8}{'median s':>10}{'worst s':>9}{'steps/s':>9}"
          f"{'final pass':>12}")
    for task, which, firsts, oks, rates in summary:
        npass = sum(math.isfinite(x) for x in firsts)
        print(f"{task:<12}{which:<7}{len(firsts):>6}{npass:>8}{_fmt_s(float(np.median(firsts))):>10}"
              f"{_fmt_s(max(firsts)):>9}{np.median(rates):>9.0f}{sum(oks):>8}/{len(oks)}")
    print(f"\nbench_train done in {time.perf_counter() - t_start:.0f} s; {load()}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
