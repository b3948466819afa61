"""dwo_env.policies: the policy adapters (observation and state-time protocols)."""

from __future__ import annotations

import ast
import pathlib

import numpy as np

from dwo_env import melnikov as M
from dwo_env import policies
from dwo_env.params import OscillatorParams as P
from dwo_env.policies import from_observation_policy, minimal_observer


def test_module_imports_only_stdlib_and_numpy():
    """dwo_env must not import analysis or agents (dwo_env <- analysis <- agents), nor Gymnasium."""
    src = pathlib.Path(policies.__file__).read_text()
    top = [n for n in ast.parse(src).body if isinstance(n, (ast.Import, ast.ImportFrom))]
    names = {a.name.split(".")[0] for n in top if isinstance(n, ast.Import) for a in n.names}
    names |= {(n.module or "").split(".")[0] for n in top if isinstance(n, ast.ImportFrom)}
    assert names <= {"__future__", "math", "sys", "typing", "numpy"}, names


def test_observation_policy_adapter():
    prm = P()
    u_max, kgain = 0.5, 0.3
    observe = minimal_observer(prm.omega)
    obs = observe(np.array([0.1]), np.array([0.2]), np.array([1.0]))
    assert obs.shape == (1, 4) and obs.dtype == np.float32
    # a = -kgain*v - 0.2*cos(omega t) (normalised), u = u_max*a
    pol = from_observation_policy(lambda o: (-kgain * o[:, 1] - 0.2 * o[:, 2])[:, None], observe, u_max=u_max)
    t0 = np.linspace(0, prm.period, 8)
    got = M.controlled_melnikov(prm, pol, t0)
    ref = M.controlled_melnikov(prm, lambda x, v, t: u_max * (-kgain * v - 0.2 * np.cos(prm.omega * t)), t0)
    np.testing.assert_allclose(got, ref, rtol=1e-5, atol=1e-7)  # float32 observations
    big = from_observation_policy(lambda o: 5 * np.ones((o.shape[0], 1)), observe, u_max=u_max)
    assert np.all(big(np.zeros((2, 3)), np.zeros((2, 3)), np.zeros((2, 3))) == u_max)  # clipped
