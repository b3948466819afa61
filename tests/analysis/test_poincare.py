"""Poincare sections and orbits: sampling times, batching, closed loop, bad inputs."""

import math

import numpy as np
import pytest

from dwo_env import OscillatorParams, simulate
from dwo_env.dynamics import physics_record, rk4_step
from analysis.poincare import orbit, poincare_section
from dwo_env.policies import zero_policy

PAPER = OscillatorParams()


def test_period_one_is_one_point_and_chaos_a_cloud():
    x, v = poincare_section(PAPER.replace(mu=0.05), 0.45, 0.1, 300, 100)
    assert x.shape == v.shape == (100,)
    assert np.ptp(x) < 1e-10 and np.ptp(v) < 1e-10
    x, v = poincare_section(PAPER.replace(mu=0.24), 0.45, 0.1, 300, 300)
    assert np.ptp(x) > 1.0 and np.any(x > 0) and np.any(x < 0)  # visits both wells


def test_section_samples_the_orbit_at_the_right_times():
    P = PAPER.replace(mu=0.24)
    o = orbit(P, 0.45, 0.1, 10, 20)
    assert o.t[0] == pytest.approx(10 * P.period) and o.t[-1] == pytest.approx(30 * P.period)
    x, v = poincare_section(P, 0.45, 0.1, 10, 20)
    assert np.array_equal(o.x[:-1:200], x) and np.array_equal(o.v[:-1:200], v)
    # a phase on the grid: 50 of 200 steps into the period
    x, _ = poincare_section(P, 0.45, 0.1, 10, 20, phase=2 * math.pi * 50 / 200)
    assert np.array_equal(o.x[50:-1:200], x)


def test_off_grid_phase_is_an_rk4_substep():
    P = PAPER.replace(mu=0.24)
    ph = 2 * math.pi * 50.3 / 200  # 50.3 steps into the period
    x, v = poincare_section(P, 0.45, 0.1, 10, 4, phase=ph)
    o = orbit(P, 0.45, 0.1, 10, 4)
    h = P.period / 200
    A = physics_record(P)
    for k in range(4):
        g = k * 200 + 50
        xs, vs = rk4_step(o.t[g], o.x[g], o.v[g], 0.0, 0.3 * h, A)
        assert abs(xs - x[k]) < 1e-13 and abs(vs - v[k]) < 1e-13
    # and the section converges with the step (regular orbit; RK4 is order ~1+p for p < 1)
    P = PAPER.replace(mu=0.05)
    ph = 2 * math.pi * 101 / 400
    x1, v1 = poincare_section(P, 0.45, 0.1, 200, 5, phase=ph)
    x2, v2 = poincare_section(P, 0.45, 0.1, 200, 5, phase=ph, steps_per_period=400)
    assert np.max(np.abs(x1 - x2)) < 2e-5 and np.max(np.abs(v1 - v2)) < 2e-5


def test_orbit_agrees_with_simulate():
    P = PAPER.replace(mu=0.05)
    o = orbit(P, 0.45, 0.1, 0, 3, every=5)
    t, x, v = simulate(P, 0.45, 0.1, t_end=3 * P.period, dt=P.period / 200)
    assert np.allclose(o.t, t[::5])
    assert np.max(np.abs(o.x - x[::5])) < 1e-12 and np.max(np.abs(o.v - v[::5])) < 1e-12
    assert np.all(o.u == 0.0)


def test_batched_initial_conditions_and_closed_loop_zero_policy():
    P = PAPER.replace(mu=0.24)
    x0 = np.array([0.45, -0.7, 1.1])
    xs, vs = poincare_section(P, x0, 0.1, 20, 30, phase=1.0)
    assert xs.shape == (30, 3)
    x1, v1 = poincare_section(P, -0.7, 0.1, 20, 30, phase=1.0)
    assert np.array_equal(xs[:, 1], x1)
    xc, vc = poincare_section(P, x0, 0.1, 20, 30, phase=1.0, policy=zero_policy)
    assert np.array_equal(xc, xs) and np.array_equal(vc, vs)


@pytest.mark.parametrize("kw,match", [({"phase": -0.1}, "phase"), ({"phase": 2 * math.pi}, "phase"),
                                      ({"periods": 0}, "periods"), ({"v0": np.inf}, "v0")])
def test_bad_inputs(kw, match):
    args = dict(x0=0.45, v0=0.1, transient_periods=1, periods=2)
    args.update(kw)
    with pytest.raises(ValueError, match=match):
        poincare_section(PAPER, **args)
    with pytest.raises(ValueError, match="every"):
        orbit(PAPER, 0.45, 0.1, 1, 2, every=0)
