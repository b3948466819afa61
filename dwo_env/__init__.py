"""dwo-env: the forced generalized double-well oscillator with fractional damping.

``import dwo_env`` registers with Gymnasium (single env and native vector env each):

* ``DoubleWell-v0``: the suppress task (``task="suppress"`` by default; ``task="jump"`` switches);
* ``DoubleWellSuppress-v0``: the same as ``DoubleWell-v0`` (an explicit name for the task);
* ``DoubleWellJump-v0``: the jump task (``task="jump"``).

The episode length has one source of truth, the env's ``max_periods`` (the env truncates itself
after ``max_periods*control_steps_per_period`` steps): the registrations set no
``max_episode_steps``, so ``gym.make("DoubleWell-v0", max_periods=500)`` runs 500 periods (no
``TimeLimit`` is added). The made env's ``env.spec.max_episode_steps`` states that length
(10000 here), as Gymnasium's time wrappers expect (``DoubleWellEnv.spec``).
Heavy modules (numba kernels, the env classes) load on first use.
"""

from __future__ import annotations

import importlib

from ._version import __version__
from .params import OscillatorParams

__all__ = ["OscillatorParams", "simulate", "DoubleWellEnv", "DoubleWellVectorEnv", "ENV_ID",
           "ENV_IDS", "__version__"]

ENV_ID = "DoubleWell-v0"

#: registered env id -> its default keyword arguments
ENV_IDS = {
    "DoubleWell-v0": {"task": "suppress"},
    "DoubleWellSuppress-v0": {"task": "suppress"},
    "DoubleWellJump-v0": {"task": "jump"},
}

_LAZY = {
    "simulate": ("dwo_env.dynamics", "simulate"),
    "DoubleWellEnv": ("dwo_env.env", "DoubleWellEnv"),
    "DoubleWellVectorEnv": ("dwo_env.vector_env", "DoubleWellVectorEnv"),
}


def __getattr__(name):
    if name in _LAZY:
        mod, attr = _LAZY[name]
        return getattr(importlib.import_module(mod), attr)
    raise AttributeError(f"module 'dwo_env' has no attribute {name!r}")


def _register():
    from gymnasium.envs.registration import register, registry  # lazy: keeps import dwo_env fast

    for env_id, kwargs in ENV_IDS.items():
        if env_id not in registry:
            # no max_episode_steps: the env truncates itself at max_periods (one source of truth)
            register(
                id=env_id,
                entry_point="dwo_env.env:DoubleWellEnv",
                vector_entry_point="dwo_env.vector_env:DoubleWellVectorEnv",
                kwargs=dict(kwargs),
            )


_register()
