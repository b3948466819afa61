"""Non-invasive chaos suppression: a learned approach to the unstable periodic orbits (UPOs),
OGY locks on them.

    python -m agents.noninvasive --timesteps 1000000 --out runs/noninvasive

A controller is non-invasive when its force vanishes on an orbit the uncontrolled system
already has (OGY, delayed feedback). [`agents.controllers.OGY`][agents.controllers.OGY] is: it acts only near a UPO
and its force decays to zero there. Its cost is the wait: the chaotic motion must first bring the
state into the lock's neighbourhood on its own (tens of periods). The agent here learns the
approach: a policy that steers the state into the neighbourhood of one of the locks' orbits with
small force, after which the lock ([`agents.controllers.OGYLock`][agents.controllers.OGYLock]) takes over and the force
vanishes.

Training reward (per env step of length dt, [`LockedApproach`][agents.noninvasive.LockedApproach]):

    r = -(u^2 dt) / effort_scale - time_weight * dt / T * [state outside every lock's neighbourhood]

the force ``u`` being the one applied (the lock's near an orbit, the policy's elsewhere): total
effort in units of ``effort_scale`` plus the time to capture in forcing periods times
``time_weight``. The policy cannot act inside a neighbourhood, so it is paid only for bringing
the state there soon and cheaply.
"""

from __future__ import annotations

import argparse
import json
import shutil
import time
from pathlib import Path

import numpy as np

from dwo_env import OscillatorParams
from dwo_env.vector_env import make_sb3_vec_env

from . import pretrained
from .controllers import (OGY, OGYLock, build_agent, lock_spec, locks_from_spec,  # noqa: F401
                          tuned_ogy, upo_locks)  # re-exported: they live with the controllers
from .evaluate import evaluate, evaluation_kwargs, format_table
from .threads import resolve_torch_threads
from .train import make_model

__all__ = ["upo_locks", "LockedApproach", "train_approach", "APPROACH_PPO", "build_agent", "lock_spec", "locks_from_spec",
           "tuned_ogy"]

#: Training defaults of the shipped agent (see :func:`train_approach`).
DEFAULTS = dict(mu=0.24, u_max=0.1, radius=0.1, R=1000.0, max_period=2, effort_scale=1e-3,
                time_weight=0.1, max_periods=50)


#: PPO settings of the approach (the shipped agent's card): the suppress entry of
#: ``agents/hyperparams/ppo.yml`` before issue 19 retuned that entry for the suppress task. With
#: the retuned entry (256 envs x 32 steps, batch 1024, 5 epochs, lr 1e-3; gamma 0.995 and
#: log_std_init -4.5 as here) 1.5e6 steps took 199 s instead of 833 s, but the model captured
#: later (median 27.5 vs 26 periods), with more effort (median 4.7e-5 vs 3.5e-5) and fewer regular
#: starts (0.94 vs 1.0) on the card's evaluation, so the approach keeps these.
APPROACH_PPO = dict(n_envs=16, policy="MlpPolicy", n_steps=512, batch_size=512, gae_lambda=0.95, gamma=0.995,
                    n_epochs=10, ent_coef=0.0, learning_rate=3e-4, clip_range=0.2, use_sde=False)

#: How the shipped agent was obtained (its model card's history).
HISTORY = ("Six PPO runs over the locks' radius (0.1, 0.05, 0.03, 0.02 twice, 0.015) and the reward "
           "weights, each evaluated on 32 starts of seed 0 against the same locks with u = 0 away "
           "from the orbits (docs/noninvasive.md); this one (r = 0.02, time_weight 0.01) came "
           "closest to the targets relative to the tuned single-orbit OGY on those starts. On the "
           "evaluation starts (seed 1000) it is as cheap as tuned OGY and 3.6x faster, but "
           "indistinguishable from OGY on all UPOs at once.")


def _wrapper_class():
    from stable_baselines3.common.vec_env import VecEnvWrapper  # lazy: an optional extra, needed only here

    class _LockedApproach(VecEnvWrapper):
        """SB3 VecEnv wrapper: the locks act near their orbits; the approach reward."""

        def __init__(self, venv, locks, effort_scale, time_weight):
            super().__init__(venv)
            self.lock = OGYLock(None, locks)
            self.u_max = locks[0].u_max
            self.effort_scale, self.time_weight = float(effort_scale), float(time_weight)
            self.dt = float(venv.venv.dt)
            self.period = float(venv.venv.params.period)
            self._obs = None
            self._u = None

        def reset(self):
            self._obs = self.venv.reset()
            return self._obs

        def step_async(self, actions):
            a = np.clip(np.asarray(actions, dtype=np.float64).reshape(self.num_envs), -1.0, 1.0)
            u_lock, near = self.lock.lock_force(self._obs)
            u = np.where(near, u_lock, self.u_max * a)
            self._u = u
            self.venv.step_async((u / self.u_max)[:, None].astype(np.float32))

        def step_wait(self):
            obs, _, dones, infos = self.venv.step_wait()
            # the state after the step (the terminal one where an episode ended)
            after = np.asarray(obs, dtype=np.float64).copy()
            for i in np.flatnonzero(dones):
                after[i] = infos[i]["terminal_observation"]
            _, near = self.lock.lock_force(after)
            r = -(self._u ** 2) * self.dt / self.effort_scale \
                - self.time_weight * (self.dt / self.period) * (~near)
            self._obs = obs
            return obs, r.astype(np.float32), dones, infos

    return _LockedApproach


def LockedApproach(venv, locks, effort_scale: float = 1e-3, time_weight: float = 0.1):
    """Wrap an SB3 VecEnv of the suppress task ([`dwo_env.vector_env.make_sb3_vec_env`][dwo_env.vector_env.make_sb3_vec_env]) so
    the locks act near their orbits and the reward is the approach cost (module docstring)."""
    return _wrapper_class()(venv, locks, effort_scale, time_weight)


def train_approach(*, timesteps: int = 1_000_000, seed: int = 0, out: str = "runs/noninvasive",
                   mu: float = DEFAULTS["mu"], u_max: float = DEFAULTS["u_max"],
                   radius: float = DEFAULTS["radius"], R: float = DEFAULTS["R"],
                   max_period: int = DEFAULTS["max_period"], effort_scale: float = DEFAULTS["effort_scale"],
                   time_weight: float = DEFAULTS["time_weight"], max_periods: float = DEFAULTS["max_periods"],
                   log_std_init: float = -2.5, gamma: float = 0.995, progress_bar: bool = True,
                   hyperparams: dict | None = None):
    """Train the approach policy (PPO with `APPROACH_PPO`, updated by ``hyperparams``; ``gamma``
    and ``log_std_init`` last) in [`LockedApproach`][agents.noninvasive.LockedApproach]; returns the run folder
    (``model.zip``, ``config.json`` with the locks' spec)."""
    import torch  # lazy: an optional extra, needed only here
    from stable_baselines3.common.logger import configure  # lazy: an optional extra, needed only here
    from stable_baselines3.common.vec_env import VecMonitor  # lazy: an optional extra, needed only here

    k = resolve_torch_threads()  # the kit's rule (agents.threads): 1 unless told otherwise
    if k is not None:
        torch.set_num_threads(k)
    P = OscillatorParams(mu=mu)
    locks = upo_locks(P, u_max, max_period=max_period, radius=radius, R=R)
    hp = dict(APPROACH_PPO, **(hyperparams or {}))
    hp["gamma"] = gamma
    hp["policy_kwargs"] = f"dict(log_std_init={log_std_init}, net_arch=dict(pi=[64, 64], vf=[64, 64]))"
    env_kwargs = {"task": "suppress", "mu": mu, "u_max": u_max, "max_periods": max_periods}
    base = make_sb3_vec_env(int(hp["n_envs"]), seed=seed, max_episode_steps=int(max_periods * 20), **env_kwargs)
    venv = VecMonitor(LockedApproach(base, locks, effort_scale, time_weight))
    model = make_model("ppo", hp, venv, seed)
    run = Path(out)
    run.mkdir(parents=True, exist_ok=True)
    model.set_logger(configure(str(run), ["csv"]))
    cfg = {"algo": "ppo", "seed": seed, "timesteps": int(timesteps), "env_kwargs": env_kwargs,
           "log_std_init": log_std_init,
           "reward": {"effort_scale": effort_scale, "time_weight": time_weight},
           "hyperparams": {k: v for k, v in hp.items() if k not in ("env_kwargs", "n_timesteps")},
           "locks": lock_spec(locks)}
    t0 = time.perf_counter()
    model.learn(int(timesteps), progress_bar=progress_bar)
    cfg["wall_s"] = time.perf_counter() - t0
    model.save(run / "model.zip")
    (run / "config.json").write_text(json.dumps(cfg, indent=2))
    return run


def package(run: str | Path, name: str = "suppress_noninvasive", *, n: int = 32, periods: float = 500,
            seed: int = 1000, history: str = "") -> dict:
    """Ship the approach run ``run`` (from [`train_approach`][agents.noninvasive.train_approach]) as ``agents/pretrained/{name}``:
    the model zip, a model card ``{name}.md`` with its evaluation (``n`` starts, ``periods``,
    ``seed``; the closed-loop Lyapunov diagnostic included) and the card ``{name}.json`` (kind
    ``"ogy_lock"``: the locks' spec, the reward, the hyperparameters) through
    [`agents.pretrained.write_card`][agents.pretrained.write_card] (checksums and spaces)."""
    from stable_baselines3 import PPO  # lazy: an optional extra, needed only here

    run = Path(run)
    cfg = json.loads((run / "config.json").read_text())
    cfg["hyperparams"].pop("n_timesteps", None)  # the yml's budget; the run's is cfg["timesteps"]
    env_kwargs = cfg["env_kwargs"]
    P = OscillatorParams(mu=env_kwargs["mu"])
    model = PPO.load(run / "model.zip", device="cpu")
    agent = build_agent(model, P, env_kwargs["u_max"], cfg["locks"])
    ekw = evaluation_kwargs(env_kwargs)
    res = evaluate(agent, "suppress", env_kwargs=ekw, name=name, n=n, periods=periods, seed=seed)
    d = pretrained._DIR
    shutil.copy(run / "model.zip", d / f"{name}.zip")
    m = res.metrics
    r = cfg["reward"]
    locks = cfg["locks"]
    md = [f"# Pretrained `{name}` agent (PPO approach + OGY locks, task `suppress`)", "",
          "A learned policy that brings the chaotic state near one of the unstable periodic orbits",
          "(UPOs) of the stroboscopic map, and OGY locks (per-control-interval periodic LQR,",
          "`agents.controllers.OGY`) that stabilise the orbit once the state is within the lock's",
          "radius: the force then decays to zero (non-invasive). `agents.pretrained.load` returns",
          "the `OGYLock` (SB3's `predict`); the PPO network alone is the zip.", "",
          f"* Locks: {len(locks)} unstable orbits of period <= 2 at mu = {env_kwargs['mu']}, radius "
          f"{locks[0]['radius']}, R = {locks[0]['R']:g} (the least unstable orbit first where "
          "neighbourhoods overlap)",
          f"* Training env: `{env_kwargs}` wrapped in `agents.noninvasive.LockedApproach`; reward per "
          f"step `-(u^2 dt)/{r['effort_scale']:g} - {r['time_weight']:g} dt/T` while outside every "
          "lock's neighbourhood",
          f"* PPO, {cfg['timesteps']:,} steps, seed {cfg['seed']}, {cfg['wall_s']:.0f} s wall time on "
          "the 2-core dev machine (torch single-threaded); hyperparameters "
          f"`{cfg['hyperparams']}`",
          f"* Retrain: `python -m agents.noninvasive --timesteps {cfg['timesteps']} --radius "
          f"{locks[0]['radius']} --time-weight {r['time_weight']:g} --effort-scale "
          f"{r['effort_scale']:g} --log-std-init {cfg.get('log_std_init', -4.5)} --out RUN`", "",
          f"## Evaluation (unshaped task, {n} starts, {periods:g} periods, seed {seed})", "",
          f"captured {m['captured']:.2f} [{m['captured_lo']:.2f}, {m['captured_hi']:.2f}], median time "
          f"to capture {m['capture_time_median']:.1f} periods, median total effort "
          f"{m['effort_median']:.3g}, median steady-state RMS force {m['u_rms_steady_median']:.2g}, "
          f"regular {m['regular']:.2f}.", "", "```", format_table([res]), "```", ""]
    if history:
        md += ["## How it was obtained", "", history, ""]
    (d / f"{name}.md").write_text("\n".join(md))
    meta = {"algo": "ppo", "task": "suppress", "kind": "ogy_lock", "name": name,
            "env_kwargs": env_kwargs, "locks": locks, "reward": r, "hyperparams": cfg["hyperparams"],
            "n_timesteps": cfg["timesteps"], "seed": cfg["seed"], "wall_s": cfg["wall_s"],
            "source_run": run.name, "history": history,
            "evaluation": {"env_kwargs": ekw, "n": n, "periods": periods, "seed": seed, "metrics": m}}
    return pretrained.write_card(name, meta, model)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--timesteps", type=int, default=1_000_000)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", default="runs/noninvasive")
    ap.add_argument("--time-weight", type=float, default=DEFAULTS["time_weight"])
    ap.add_argument("--effort-scale", type=float, default=DEFAULTS["effort_scale"])
    ap.add_argument("--radius", type=float, default=DEFAULTS["radius"])
    ap.add_argument("--log-std-init", type=float, default=-2.5)
    ap.add_argument("--package", metavar="RUN", default=None,
                    help="ship RUN as agents/pretrained/suppress_noninvasive instead of training")
    args = ap.parse_args(argv)
    if args.package:
        meta = package(args.package, history=HISTORY)
        print(json.dumps(meta["evaluation"]["metrics"], indent=1, default=float))
        return
    run = train_approach(timesteps=args.timesteps, seed=args.seed, out=args.out,
                         time_weight=args.time_weight, effort_scale=args.effort_scale,
                         radius=args.radius, log_std_init=args.log_std_init)
    print(run)


if __name__ == "__main__":
    main()
