"""Policy adapters: the one home of every policy protocol and adapter (no Gymnasium import).

Two protocols (``DESIGN.md``):

* the **observation policy** of the closed-loop diagnostics (`analysis`) and the env::

      policy(obs: ndarray[n, obs_dim] float32) -> ndarray[n, act_dim]     # act_dim = 1

  with the observations built exactly as ``DoubleWell-v0`` builds them (task ``"suppress"``:
  ``[x, v, cos(omega t), sin(omega t), x(t-T), v(t-T)]``, task ``"jump"``:
  ``[x, v, cos, sin, target_well]``, clipped to the observation box, float32) and the returned
  normalized actions ``a`` applied as the force ``u = u_max*clip(a, -1, 1)``, held over a control
  interval (zero-order hold), as in the env. The diagnostics call the policy once per control
  step with all the trajectories they advance together (a reference and its perturbed companion
  for the Lyapunov exponents, many initial conditions for
  [`analysis.lyapunov.max_lyapunov_batch`][analysis.lyapunov.max_lyapunov_batch]);
* the **state-time policy** of [`dwo_env.melnikov.controlled_melnikov`][dwo_env.melnikov.controlled_melnikov]:
  ``u = policy(x, v, t)`` on arrays of one shape, u of that shape, in physical force units.

Adapters
--------
* [`from_sb3`][dwo_env.policies.from_sb3] -- a stable-baselines3 model (or anything with SB3's ``predict``, such as the
  classical controllers of ``agents/``), deterministic by default.
* [`from_callable`][dwo_env.policies.from_callable] -- a plain function, batched (default) or applied row by row.
* [`zero_policy`][dwo_env.policies.zero_policy] -- ``a = 0`` (open loop through the closed-loop machinery).
* [`as_policy`][dwo_env.policies.as_policy] -- picks one of the above for ``policy=`` arguments.
* [`from_observation_policy`][dwo_env.policies.from_observation_policy] with [`minimal_observer`][dwo_env.policies.minimal_observer] -- an observation policy as a
  state-time policy.
"""

from __future__ import annotations

import math
import sys
from typing import Callable

import numpy as np

__all__ = ["Policy", "StateTimePolicy", "zero_policy", "from_callable", "from_sb3", "as_policy",
           "minimal_observer", "from_observation_policy"]

#: The policy protocol: float32 observations (n, obs_dim) -> normalized actions (n, 1).
Policy = Callable[[np.ndarray], np.ndarray]

#: A state-time policy: ``u = policy(x, v, t)`` on arrays of one shape, u of the same shape.
StateTimePolicy = Callable[[np.ndarray, np.ndarray, np.ndarray], np.ndarray]
def zero_policy(obs: np.ndarray) -> np.ndarray:
    """``a = 0`` for every row: the uncontrolled oscillator driven through the closed loop."""
    return np.zeros((np.shape(obs)[0], 1), dtype=np.float32)


def from_callable(fn: Callable, *, batched: bool = True) -> Policy:
    """Wrap a function of the observations.

    Parameters
    ----------
    fn : callable
        ``fn(obs) -> actions``. With ``batched=True`` (default) it gets the whole
        ``(n, obs_dim)`` batch and returns ``(n, 1)`` or ``(n,)``; with ``batched=False`` it gets
        one observation row at a time and returns one action (slower: a Python call per row).
    """
    if not callable(fn):
        raise ValueError(f"fn must be callable, got {type(fn).__name__}")
    if batched:
        def policy(obs):
            return fn(obs)
    else:
        def policy(obs):
            return np.array([np.asarray(fn(o), dtype=np.float64).reshape(-1)[0] for o in obs]
                            ).reshape(-1, 1)
    policy.__wrapped__ = fn
    return policy


def from_sb3(model, deterministic: bool = True, torch_threads: int | None = 1) -> Policy:
    """Adapter for a stable-baselines3 model: one ``model.predict`` call on the batch.

    Works for anything with SB3's ``predict(obs, state=None, episode_start=None,
    deterministic=False) -> (actions, state)`` (``PolicyPredictor``), such as SB3 algorithms,
    their policies, or the classical controllers of ``agents/``. Recurrent state is not carried.

    ``torch_threads``: torch's intra-op thread count during each ``predict`` call (restored
    afterwards; ignored when torch is not loaded). The diagnostics call predict once per control
    step on small batches, where thread hand-offs cost more than they give
    (``benchmarks/bench_train.py`` prints the ratio on your machine). None
    leaves torch's setting alone.
    """
    if not hasattr(model, "predict"):
        raise ValueError(f"model has no predict method (got {type(model).__name__}); "
                         "use from_callable for plain functions")
    if torch_threads is not None:
        torch_threads = int(torch_threads)
        if torch_threads < 1:
            raise ValueError(f"torch_threads={torch_threads!r}: allowed None or an integer >= 1")

    def policy(obs):
        torch = sys.modules.get("torch") if torch_threads is not None else None
        if torch is None:
            actions, _ = model.predict(obs, deterministic=deterministic)
            return actions
        old = torch.get_num_threads()
        torch.set_num_threads(torch_threads)
        try:
            actions, _ = model.predict(obs, deterministic=deterministic)
        finally:
            torch.set_num_threads(old)
        return actions

    policy.__wrapped__ = model
    return policy


def as_policy(obj) -> Policy | None:
    """``None`` stays None (open loop); an object with ``predict`` goes through [`from_sb3`][dwo_env.policies.from_sb3];
    any other callable is used as a batched policy."""
    if obj is None:
        return None
    if hasattr(obj, "predict"):
        return from_sb3(obj)
    if callable(obj):
        return obj
    raise ValueError(f"policy must be None, a callable policy(obs) -> actions or an object with "
                     f"an SB3-style predict method; got {type(obj).__name__}")


def minimal_observer(omega: float) -> Callable[[np.ndarray, np.ndarray, np.ndarray], np.ndarray]:
    """Observation builder ``(x, v, t) -> obs[n, 4] = (x, v, cos(omega t), sin(omega t))`` (float32).

    The minimal Markov observation of DESIGN.md: the first four columns of DoubleWell-v0's
    observation. A policy that also reads the task's columns (jump: the target well; suppress:
    the delayed state, which is not a function of (x, v, t)) needs an observer that supplies
    them, passed to [`from_observation_policy`][dwo_env.policies.from_observation_policy] in place of this one.
    """
    omega = float(omega)

    def observe(x, v, t):
        ph = omega * np.asarray(t, dtype=float)
        return np.stack([x, v, np.cos(ph), np.sin(ph)], axis=-1).astype(np.float32)

    return observe


def from_observation_policy(
    obs_policy: Callable[[np.ndarray], np.ndarray],
    observe: Callable[[np.ndarray, np.ndarray, np.ndarray], np.ndarray],
    *,
    u_max: float,
    clip: bool = True,
) -> StateTimePolicy:
    """Adapt an env-observation policy to the state-time protocol of [`controlled_melnikov`][dwo_env.melnikov.controlled_melnikov].

    Parameters
    ----------
    obs_policy : callable
        ``a = obs_policy(obs)`` with ``obs`` of shape ``(n, obs_dim)`` and a of shape ``(n, 1)``
        or ``(n,)``: the normalised action in [-1, 1] (DESIGN.md's analysis protocol).
    observe : callable
        ``obs = observe(x, v, t)`` for 1-D arrays of length n, shape ``(n, obs_dim)``; e.g.
        [`minimal_observer`][dwo_env.policies.minimal_observer] or the env's own observation builder.
    u_max : float
        Force scale: ``u = u_max * a``.
    clip : bool
        Clip a to [-1, 1] (the env's convention for out-of-range actions).

    Returns
    -------
    callable
        ``u = policy(x, v, t)`` on arrays of any (equal) shape; one obs_policy call per call.
    """
    u_max = float(u_max)
    if not (math.isfinite(u_max) and u_max >= 0):
        raise ValueError(f"u_max={u_max!r}: from_observation_policy needs finite u_max >= 0")

    def policy(x, v, t):
        x, v, t = np.broadcast_arrays(np.asarray(x, float), np.asarray(v, float), np.asarray(t, float))
        shape = x.shape
        obs = observe(x.ravel(), v.ravel(), t.ravel())
        a = np.asarray(obs_policy(obs), dtype=float)
        if a.size != x.size:
            raise ValueError(f"obs_policy returned {a.shape} for {x.size} observations; need (n, 1) or (n,)")
        a = a.reshape(shape)
        if clip:
            a = np.clip(a, -1.0, 1.0)
        return u_max * a

    return policy
