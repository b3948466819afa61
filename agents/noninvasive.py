"""Non-invasive chaos suppression: a learned approach to the unstable periodic orbits (UPOs),
OGY locks on them.

    python -m agents.noninvasive --timesteps 1000000 --out runs/noninvasive

A controller is non-invasive when its force vanishes on an orbit the uncontrolled system
already has (OGY, delayed feedback). :class:`agents.controllers.OGY` is: it acts only near a UPO
and its force decays to zero there. Its cost is the wait: the chaotic motion must first bring the
state into the lock's neighbourhood on its own (tens of periods). The agent here learns the
approach: a policy that steers the state into the neighbourhood of one of the locks' orbits with
small force, after which the lock (:class:`agents.controllers.OGYLock`) takes over and the force
vanishes.

Training reward (per env step of length dt, :class:`LockedApproach`):

    r = -(u^2 dt) / effort_scale - time_weight * dt / T * [state outside every lock's neighbourhood]

the force ``u`` being the one applied (the lock's near an orbit, the policy's elsewhere): total
effort in units of ``effort_scale`` plus the time to capture in forcing periods times
``time_weight``. The policy cannot act inside a neighbourhood, so it is paid only for bringing
the state there soon and cheaply.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from dwo_env import OscillatorParams

from .controllers import OGY, OGYLock

__all__ = ["upo_locks", "LockedApproach", "train_approach", "build_agent", "lock_spec", "locks_from_spec",
           "tuned_ogy"]

#: Training defaults of the shipped agent (see :func:`train_approach`).
DEFAULTS = dict(mu=0.24, u_max=0.1, radius=0.1, R=1000.0, max_period=2, effort_scale=1e-3,
                time_weight=0.1, max_periods=50)


def upo_locks(params: OscillatorParams, u_max: float, *, max_period: int = 2, radius: float = 0.1,
              R: float = 1000.0, control_steps_per_period: int = 20, substeps: int = 10,
              orbits=None) -> list[OGY]:
    """OGY locks on every unstable periodic orbit of period <= ``max_period`` (the stroboscopic
    map's, :func:`analysis.periodic_orbits.find_periodic_orbits`), leading multiplier first
    (the least unstable orbits get priority where neighbourhoods overlap)."""
    from analysis.periodic_orbits import find_periodic_orbits

    if orbits is None:
        orbits = find_periodic_orbits(params, max_period,
                                      steps_per_period=control_steps_per_period * substeps)
    ups = sorted((o for o in orbits if not o.stable), key=lambda o: float(np.abs(o.multipliers[0])))
    return [OGY(params, u_max, o, radius=radius, R=R, control_steps_per_period=control_steps_per_period)
            for o in ups]


def lock_spec(locks: list[OGY]) -> list[dict]:
    """A JSON-able description of the locks (orbit points, gains' settings) for a model card."""
    return [{"period": o.orbit.period, "phase": o.orbit.phase, "steps_per_period": o.orbit.steps_per_period,
             "point": [float(o.orbit.points[0, 0]), float(o.orbit.points[0, 1])], "radius": o.radius,
             "R": o.R, "saturate": o.saturate, "control_steps_per_period": o.m} for o in locks]


def locks_from_spec(params: OscillatorParams, u_max: float, spec: list[dict]) -> list[OGY]:
    """Rebuild the locks of :func:`lock_spec` (each orbit re-converged by Newton from its point)."""
    from analysis.periodic_orbits import refine_orbit

    out = []
    for s in spec:
        orbit = refine_orbit(params, s["point"], s["period"], phase=s["phase"],
                             steps_per_period=s["steps_per_period"])
        out.append(OGY(params, u_max, orbit, radius=s["radius"], R=s["R"], saturate=s["saturate"],
                       control_steps_per_period=s["control_steps_per_period"]))
    return out


def tuned_ogy(params: OscillatorParams, u_max: float, which: str = "single", *,
              control_steps_per_period: int = 20, substeps: int = 10):
    """The tuned OGY of ``agents/hyperparams/ogy.yml``: ``"single"`` (:meth:`OGY.tune`'s orbit,
    radius and gains) or ``"all_upos"`` (:meth:`OGYLock.tune`: every UPO of period <= 2).

    The settings were tuned at mu = 0.24; at other parameters the single orbit is continued by
    Newton from the stored point (a ValueError if it does not converge: tune anew with
    :meth:`OGY.tune`) and ``all_upos`` finds the orbits at the given parameters.
    """
    import yaml

    from analysis.periodic_orbits import refine_orbit

    from .train import HYPERPARAMS_DIR

    cfg = yaml.safe_load((HYPERPARAMS_DIR / "ogy.yml").read_text())["DoubleWell-v0"]
    spp = control_steps_per_period * substeps
    if which == "single":
        s = cfg["single"]
        orbit = refine_orbit(params, s["point"], s["period"], steps_per_period=spp)
        return OGY(params, u_max, orbit, radius=s["radius"], R=s["R"], saturate=s["saturate"],
                   control_steps_per_period=control_steps_per_period)
    if which == "all_upos":
        a = cfg["all_upos"]
        return OGYLock(None, upo_locks(params, u_max, max_period=a["max_period"], radius=a["radius"],
                                       R=a["R"], control_steps_per_period=control_steps_per_period,
                                       substeps=substeps))
    raise ValueError(f"which={which!r}: allowed 'single' or 'all_upos'")


def _wrapper_class():
    from stable_baselines3.common.vec_env import VecEnvWrapper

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
    """Wrap an SB3 VecEnv of the suppress task (:func:`dwo_env.vector_env.make_sb3_vec_env`) so
    the locks act near their orbits and the reward is the approach cost (module docstring)."""
    return _wrapper_class()(venv, locks, effort_scale, time_weight)


def train_approach(*, timesteps: int = 1_000_000, seed: int = 0, out: str = "runs/noninvasive",
                   mu: float = DEFAULTS["mu"], u_max: float = DEFAULTS["u_max"],
                   radius: float = DEFAULTS["radius"], R: float = DEFAULTS["R"],
                   max_period: int = DEFAULTS["max_period"], effort_scale: float = DEFAULTS["effort_scale"],
                   time_weight: float = DEFAULTS["time_weight"], max_periods: float = DEFAULTS["max_periods"],
                   log_std_init: float = -2.5, gamma: float = 0.995, progress_bar: bool = True):
    """Train the approach policy (PPO, the suppress hyperparameters of ``agents/hyperparams/ppo.yml``
    except ``log_std_init`` and ``gamma``) in :class:`LockedApproach`; returns the run folder
    (``model.zip``, ``config.json`` with the locks' spec)."""
    import torch
    from stable_baselines3.common.logger import configure
    from stable_baselines3.common.vec_env import VecMonitor

    from dwo_env.vector_env import make_sb3_vec_env

    from .train import load_hyperparams, make_model

    torch.set_num_threads(1)
    P = OscillatorParams(mu=mu)
    locks = upo_locks(P, u_max, max_period=max_period, radius=radius, R=R)
    hp = load_hyperparams("ppo", "suppress")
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
           "reward": {"effort_scale": effort_scale, "time_weight": time_weight},
           "hyperparams": {k: v for k, v in hp.items() if k != "env_kwargs"},
           "locks": lock_spec(locks)}
    t0 = time.perf_counter()
    model.learn(int(timesteps), progress_bar=progress_bar)
    cfg["wall_s"] = time.perf_counter() - t0
    model.save(run / "model.zip")
    (run / "config.json").write_text(json.dumps(cfg, indent=2))
    return run


def build_agent(model, params: OscillatorParams, u_max: float, locks_spec: list[dict]) -> OGYLock:
    """The deployable agent: ``model``'s approach with the locks of ``locks_spec``."""
    return OGYLock(model, locks_from_spec(params, u_max, locks_spec))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--timesteps", type=int, default=1_000_000)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", default="runs/noninvasive")
    ap.add_argument("--time-weight", type=float, default=DEFAULTS["time_weight"])
    ap.add_argument("--effort-scale", type=float, default=DEFAULTS["effort_scale"])
    ap.add_argument("--radius", type=float, default=DEFAULTS["radius"])
    ap.add_argument("--log-std-init", type=float, default=-2.5)
    args = ap.parse_args(argv)
    run = train_approach(timesteps=args.timesteps, seed=args.seed, out=args.out,
                         time_weight=args.time_weight, effort_scale=args.effort_scale,
                         radius=args.radius, log_std_init=args.log_std_init)
    print(run)


if __name__ == "__main__":
    main()
