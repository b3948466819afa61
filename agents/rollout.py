"""Batched closed-loop rollouts of a policy in the native vector env (one policy call per step)."""

from __future__ import annotations

import numpy as np

from dwo_env.vector_env import DoubleWellVectorEnv

__all__ = ["rollout"]


def rollout(policy, env_kwargs: dict, *, n_envs: int = 32, periods: float = 500, seed: int = 0,
            x0=None, v0=None, target_well=None, record_every: int = 1, progress: bool = False) -> dict:
    """Run ``policy`` (``a = policy(obs[n, d])``) for ``periods`` forcing periods in ``n_envs`` envs.

    One episode per env over the horizon (an env that terminates early, i.e. diverges, is reset
    by the vector env's next-step autoreset and flagged in ``terminated``). Initial states come from the env's
    reset distribution with ``seed`` (env i seeded ``seed + i``) unless ``x0``/``v0`` are given.

    Returns a dict of arrays with a leading time axis (every ``record_every`` steps, plus the
    initial state): ``t``, ``x``, ``v``, ``u`` (applied force), ``saturated``, ``reward``,
    ``energy``, ``well``, ``target`` (jump) and ``terminated`` (per env, bool).
    """
    kw = dict(env_kwargs)
    kw["max_periods"] = periods
    venv = DoubleWellVectorEnv(n_envs, **kw)
    opts = {}
    if x0 is not None:
        opts["x0"] = x0
    if v0 is not None:
        opts["v0"] = v0
    if target_well is not None:
        opts["target_well"] = target_well
    obs, info = venv.reset(seed=seed, options=opts or None)
    n_steps = venv.max_steps
    rec = {k: [info[k]] for k in ("t", "x", "v", "energy", "well")}
    rec["u"] = [np.zeros(n_envs)]
    rec["saturated"] = [np.zeros(n_envs, bool)]
    rec["reward"] = [np.zeros(n_envs)]
    if venv.task == "jump":
        rec["target"] = [info["target_well"]]
    terminated = np.zeros(n_envs, bool)
    it = range(n_steps)
    if progress:
        from tqdm.auto import tqdm

        it = tqdm(it, desc="rollout", unit="step")
    for k in it:
        a = np.asarray(policy(obs), dtype=np.float32).reshape(n_envs, 1)
        obs, r, term, trunc, info = venv.step(a)
        terminated |= term
        if (k + 1) % record_every == 0 or k == n_steps - 1:
            for key in ("t", "x", "v", "energy", "well", "u", "saturated"):
                rec[key].append(info[key])
            rec["reward"].append(r)
            if venv.task == "jump":
                rec["target"].append(info["target_well"])
    out = {k: np.array(v) for k, v in rec.items()}
    out["terminated"] = terminated
    out["dt"] = venv.dt * record_every
    out["period"] = venv.params.period
    out["u_max"] = venv.u_max
    return out
