"""Batched closed-loop rollouts of a policy in the native vector env (one policy call per step),
and a numpy forward of SB3 MLP policies for fast deterministic evaluation ([`numpy_policy`][agents.rollout])."""

from __future__ import annotations

import numpy as np
from gymnasium import spaces

from dwo_env.policies import as_policy
from dwo_env.vector_env import DoubleWellVectorEnv

__all__ = ["rollout", "numpy_policy", "fast_policy"]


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
        from tqdm.auto import tqdm  # lazy: progress bars only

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


def _numpy_layers(modules) -> list:
    """``modules`` (torch layers applied in order) as ``[(kind, params)]`` for [`numpy_policy`][agents.rollout];
    ValueError naming the first layer it cannot run."""
    from torch import nn  # lazy: an optional extra, needed only here

    from agents.nets import FastTanh  # lazy: needs torch

    out = []
    for mod in modules:
        if isinstance(mod, nn.Sequential):
            out += _numpy_layers(list(mod))
        elif isinstance(mod, nn.Linear):
            b = mod.bias.detach().numpy().copy() if mod.bias is not None else None
            out.append(("linear", (mod.weight.detach().numpy().T.copy(), b)))
        elif isinstance(mod, (nn.Tanh, FastTanh)):  # FastTanh: tanh to 3.5e-7 (agents.nets)
            out.append(("tanh", None))
        elif isinstance(mod, nn.ReLU):
            out.append(("relu", None))
        elif isinstance(mod, nn.Hardtanh):
            out.append(("clip", (np.float32(mod.min_val), np.float32(mod.max_val))))
        elif isinstance(mod, nn.Identity):
            continue
        else:
            raise ValueError(f"numpy_policy: no numpy version of the layer {type(mod).__name__}")
    return out


def _actor_layers(policy) -> tuple[list, bool]:
    """The deterministic actor of an SB3 policy as numpy layers, and whether its action is
    squashed (tanh, then ``unscale_action``) rather than clipped to the box."""
    # lazy: an optional extra, needed only here
    from stable_baselines3.common.policies import ActorCriticPolicy
    # lazy: an optional extra, needed only here
    from stable_baselines3.common.torch_layers import FlattenExtractor

    if isinstance(policy, ActorCriticPolicy):  # PPO, A2C
        if not isinstance(policy.pi_features_extractor, FlattenExtractor):
            raise ValueError("numpy_policy: only the MlpPolicy's flatten feature extractor is supported")
        layers = _numpy_layers([policy.mlp_extractor.policy_net, policy.action_net])
        if getattr(policy.action_dist, "bijector", None) is not None:  # gSDE with squash_output
            layers.append(("tanh", None))
        return layers, bool(policy.squash_output)
    actor = getattr(policy, "actor", None)
    if actor is None or not isinstance(getattr(actor, "features_extractor", None), FlattenExtractor):
        raise ValueError(f"numpy_policy: unsupported policy {type(policy).__name__}")
    if hasattr(actor, "latent_pi"):  # SAC: tanh-squashed Gaussian, the mean in deterministic mode
        if actor.use_sde:
            raise ValueError("numpy_policy: SAC with gSDE is not supported")
        return _numpy_layers([actor.latent_pi, actor.mu]) + [("tanh", None)], True
    return _numpy_layers([actor.mu]), bool(policy.squash_output)  # TD3: mu ends with its tanh


def numpy_policy(model):
    """The deterministic action of an SB3 MLP model (PPO/A2C, SAC, TD3) as a numpy function.

    The same layers as ``model.predict(obs, deterministic=True)`` with the weights copied out of
    torch once (float32 throughout, then SB3's clip or unscale to the action box), without
    torch's per-call overhead (``benchmarks/bench_train.py`` prints the ratio against
    ``predict``). The actions agree with ``predict``'s to
    float32 rounding (a few ulp; torch itself is not bitwise the same across batch sizes), so a
    chaotic closed loop evaluated with it follows a different trajectory than with ``predict``
    while its statistics agree (tested). Later changes to the model's weights are not seen.

    Raises ValueError for anything else (image or dict observations, other layers, SAC with
    gSDE); [`fast_policy`][agents.rollout] falls back to ``predict`` then.
    """
    policy = getattr(model, "policy", model)
    space, obs_space = policy.action_space, policy.observation_space
    if not (isinstance(space, spaces.Box) and isinstance(obs_space, spaces.Box) and len(obs_space.shape) == 1):
        raise ValueError("numpy_policy: needs flat Box observation and action spaces")
    if getattr(model, "_vec_normalize_env", None) is not None:
        raise ValueError("numpy_policy: models trained under VecNormalize are not supported")
    layers, squash = _actor_layers(policy)
    d = obs_space.shape[0]
    act_shape = space.shape
    low, high = space.low, space.high

    def policy_fn(obs):
        h = np.asarray(obs, dtype=np.float32).reshape(-1, d)
        for kind, p in layers:
            if kind == "linear":
                h = h @ p[0]
                if p[1] is not None:
                    h += p[1]
            elif kind == "tanh":
                h = np.tanh(h)
            elif kind == "relu":
                h = np.maximum(h, np.float32(0))
            else:
                h = np.clip(h, p[0], p[1])
        a = h.reshape((-1, *act_shape))
        if squash:
            return low + (0.5 * (a + 1.0) * (high - low))  # SB3's unscale_action
        return np.clip(a, low, high)

    policy_fn.__wrapped__ = model
    return policy_fn


def fast_policy(obj):
    """[`numpy_policy`][agents.rollout] of ``obj`` where it has one (an SB3 MLP model), otherwise
    [`dwo_env.policies.as_policy`][dwo_env.policies.as_policy] (controllers, callables, other models through ``predict``)."""
    if hasattr(obj, "predict") and hasattr(obj, "policy"):
        try:
            return numpy_policy(obj)
        except ValueError:
            pass
    return as_policy(obj)
