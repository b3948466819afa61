"""Policy adapters for the closed-loop diagnostics.

The diagnostics evaluate a controller through one protocol (see ``DESIGN.md``)::

    policy(obs: ndarray[n, obs_dim] float32) -> ndarray[n, act_dim]     # act_dim = 1

with the observations built exactly as ``DoubleWell-v0`` builds them (task ``"suppress"``:
``[x, v, cos(omega t), sin(omega t), x(t-T), v(t-T)]``, task ``"jump"``:
``[x, v, cos, sin, target_well]``, clipped to the observation box, float32) and the returned
normalized actions ``a`` applied as the force ``u = u_max*clip(a, -1, 1)``, held over a control
interval (zero-order hold), as in the env. The diagnostics call the policy once per control step
with all the trajectories they advance together (a reference and its perturbed companion for
the Lyapunov exponents, many initial conditions for :func:`analysis.lyapunov.max_lyapunov_batch`).

Adapters
--------
* :func:`from_sb3` -- a stable-baselines3 model (or anything with SB3's ``predict``, such as the
  classical controllers of ``agents/``), deterministic by default.
* :func:`from_callable` -- a plain function, batched (default) or applied row by row.
* :func:`zero_policy` -- ``a = 0`` (open loop through the closed-loop machinery).
* :func:`as_policy` -- picks one of the above for ``policy=`` arguments.
"""

from __future__ import annotations

import dataclasses
import sys
from typing import Callable

import numpy as np

__all__ = ["Policy", "zero_policy", "from_callable", "from_sb3", "as_policy", "ControlSettings"]

#: The policy protocol: float32 observations (n, obs_dim) -> normalized actions (n, 1).
Policy = Callable[[np.ndarray], np.ndarray]

_TASK_OPTIONS = ("target_well", "command_periods", "x_bound", "v_bound")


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
    step on small batches, where thread hand-offs cost more than they give: for 64 rows of a
    64x64 MLP on 2 shared cores, 0.3 ms per call with 1 thread against 0.5-4 ms with 2. None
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
    """``None`` stays None (open loop); an object with ``predict`` goes through :func:`from_sb3`;
    any other callable is used as a batched policy."""
    if obj is None:
        return None
    if hasattr(obj, "predict"):
        return from_sb3(obj)
    if callable(obj):
        return obj
    raise ValueError(f"policy must be None, a callable policy(obs) -> actions or an object with "
                     f"an SB3-style predict method; got {type(obj).__name__}")


@dataclasses.dataclass(frozen=True)
class ControlSettings:
    """Closed-loop settings, with the env's meaning and defaults (validated by the env's rules).

    ``control_steps_per_period`` (20), ``u_max`` (0.1), ``task`` ("suppress" or "jump"),
    ``target_well`` (jump: the first commanded well, +1 or -1; default +1), ``command_periods``
    (jump: the command flips every this many forcing periods, 10), ``x_bound``, ``v_bound``
    (10, the observation box; the diagnostics clip observations to it as the env does but do not
    stop a trajectory that leaves it).
    """

    control_steps_per_period: int = 20
    u_max: float = 0.1
    task: str = "suppress"
    target_well: float = 1.0
    command_periods: float = 10.0
    x_bound: float = 10.0
    v_bound: float = 10.0

    @property
    def command_steps(self) -> int:
        return max(1, int(round(self.command_periods * self.control_steps_per_period)))

    @classmethod
    def make(cls, control_steps_per_period=20, u_max=0.1, task="suppress",
             task_options: dict | None = None) -> "ControlSettings":
        """Validate through :func:`dwo_env.settings.make_settings` (same errors as the env's kwargs)."""
        from dwo_env.settings import make_settings

        opts = dict(task_options or {})
        unknown = set(opts) - set(_TASK_OPTIONS)
        if unknown:
            raise ValueError(f"unknown task_options {sorted(unknown)}; allowed {_TASK_OPTIONS}")
        target = opts.pop("target_well", 1.0)
        if target not in (-1, 1):
            raise ValueError(f"target_well={target!r}: allowed -1 or +1")
        st = make_settings(task=task, u_max=u_max, control_steps_per_period=control_steps_per_period,
                           **opts)
        return cls(control_steps_per_period=st.control_steps_per_period, u_max=st.u_max,
                   task=st.task, target_well=float(target), command_periods=st.command_periods,
                   x_bound=st.x_bound, v_bound=st.v_bound)
