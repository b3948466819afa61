"""Numba cache warm-up for the test run (``tests/conftest.py`` starts it before the workers).

With a cold cache each pytest-xdist worker compiles the kernels its tests call first, and the
kernels of the default physics (the env's step, the probed closed loop, the open-loop lanes,
the batched RK4) are called by tests in both workers, so both compile them: minutes of
duplicated work on a fresh clone. Two processes, one per core, compile those kernels once into
the on-disk cache (``cache=True``) before the workers start; the workers then load them.
Nothing is tested here and nothing is skipped: a failure only means the workers compile
again.

    python -m tests._warmup PART      # PART 0: the env kernels, 1: the diagnostics' lanes
"""

from __future__ import annotations

import sys

import numpy as np


def envs():
    """The env's step kernel (single, vector, per-row under randomization, both tasks), the
    probed closed-loop kernel of the diagnostics and the batched RK4."""
    import gymnasium as gym

    import dwo_env  # noqa: F401  (registers the IDs)
    from analysis.lyapunov import max_lyapunov_batch
    from dwo_env import OscillatorParams, dynamics

    for kw in ({}, {"task": "jump"}):
        env = gym.make("DoubleWell-v0", **kw)
        env.reset(seed=0)
        env.step(np.zeros(1, np.float32))
    for kw in ({}, {"randomize": {"mu": (0.2, 0.3)}}):
        envs = gym.make_vec("DoubleWell-v0", num_envs=4, vectorization_mode="vector_entry_point", **kw)
        envs.reset(seed=0)
        envs.step(np.zeros((4, 1), np.float32))
    P = OscillatorParams()
    max_lyapunov_batch(P, [0.45, -0.5], [0.1, 0.0], 1, 2, policy=lambda obs: np.zeros((len(obs), 1)),
                       progress=False)
    # the batched RK4 here, not with the lanes: the two parts then take about as long (cold
    # caches, run side by side: 27.5 s and 36.3 s with it in the lanes' part)
    x = np.array([0.45, -0.5])
    dynamics.rk4_batch(x, x.copy(), np.ones(2), np.zeros(2), np.zeros(2), 0.01, 2,
                       dynamics.physics_record(P))


def lanes():
    """The open-loop lanes (shared and own phase, serial and parallel)."""
    from analysis.bifurcation import bifurcation_diagram
    from analysis.lyapunov import max_lyapunov_batch
    from analysis.poincare import poincare_section
    from dwo_env import OscillatorParams

    P = OscillatorParams()
    for par in (False, True):
        max_lyapunov_batch(P, [0.45, -0.5], [0.1, 0.0], 1, 2, progress=False, parallel=par)
        poincare_section(P, [0.45, -0.5], [0.1, 0.0], 1, 2, progress=False, parallel=par)
    bifurcation_diagram(P, "omega", [1.0, 1.1], x0=0.45, v0=0.1, transient_periods=1, periods=2,
                        lyapunov=True, progress=False)


if __name__ == "__main__":
    (envs, lanes)[int(sys.argv[1])]()
