"""dwo-env: the forced generalized double-well oscillator with fractional damping.

``import dwo_env`` registers ``DoubleWell-v0`` (single env and native vector env) with Gymnasium.
Heavy modules (numba kernels, the env classes) load on first use.
"""

from __future__ import annotations

import importlib

from .params import OscillatorParams

__all__ = ["OscillatorParams", "simulate", "DoubleWellEnv", "DoubleWellVectorEnv", "ENV_ID"]
__version__ = "0.1.0"

ENV_ID = "DoubleWell-v0"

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
    from gymnasium.envs.registration import register, registry

    if ENV_ID not in registry:
        register(
            id=ENV_ID,
            entry_point="dwo_env.env:DoubleWellEnv",
            vector_entry_point="dwo_env.vector_env:DoubleWellVectorEnv",
            # = dwo_env.env.DEFAULT_STEPS (max_periods 100 x control_steps_per_period 20), written
            # out to keep this import light; tests/dwo_env/test_env.py pins the equality
            max_episode_steps=2000,
        )


_register()
