"""Parameter sweeps: lanes equal single runs, the paper's chaotic windows, bad inputs."""

import numpy as np
import pytest

from dwo_env import OscillatorParams
from analysis.bifurcation import bifurcation_diagram, lyapunov_sweep
from analysis.lyapunov import max_lyapunov
from analysis.poincare import poincare_section

PAPER = OscillatorParams()
SWEEP = dict(x0=0.45, v0=0.1)


def test_sweep_lanes_equal_single_runs_bitwise():
    mus = [0.05, 0.24, 0.35]
    lam = lyapunov_sweep(PAPER, "mu", mus, transient_periods=20, periods=80, **SWEEP)
    for m, lm in zip(mus, lam):
        assert lm == max_lyapunov(PAPER.replace(mu=m), 0.45, 0.1, 20, 80)


def test_omega_sweep_gives_every_lane_its_own_phase():
    ws = [0.9, 1.1, 1.3]
    lam = lyapunov_sweep(PAPER, "omega", ws, transient_periods=10, periods=40, **SWEEP)
    for w, lw in zip(ws, lam):
        assert lw == max_lyapunov(PAPER.replace(omega=w), 0.45, 0.1, 10, 40)
    d = bifurcation_diagram(PAPER, "omega", ws, transient_periods=10, periods=5, phase=1.0,
                            lyapunov=True, **SWEEP)
    x, _ = poincare_section(PAPER.replace(omega=1.3), 0.45, 0.1, 10, 5, phase=1.0)
    assert np.array_equal(d.x[:, 2], x)


def test_generic_power_lanes_when_an_exponent_is_swept():
    # p not all equal -> the pow() path; the regular orbit agrees with the sqrt specialisation
    lam = lyapunov_sweep(PAPER.replace(mu=0.05), "p", [0.5, 1.0], transient_periods=100,
                         periods=100, **SWEEP)
    ref = max_lyapunov(PAPER.replace(mu=0.05), 0.45, 0.1, 100, 100)
    assert abs(lam[0] - ref) < 1e-8
    assert lam[1] < 0


def test_paper_chaotic_windows():
    # Fig. 5 (300 + 1500 periods): the paper reports lambda_1 > 0 on [0.23, 0.27] and
    # [0.33, 0.38]. Sample inside and outside (the full sweep is in the figure script).
    chaotic = [0.24, 0.25, 0.34, 0.36, 0.38]
    regular = [0.05, 0.15, 0.20, 0.30, 0.40, 0.45]
    lam = lyapunov_sweep(PAPER, "mu", chaotic + regular, transient_periods=300, periods=1500, **SWEEP)
    assert np.all(lam[:5] > 0.05), lam
    assert np.all(lam[5:] < 0), lam


def test_bifurcation_diagram_shapes_and_consistency():
    mus = np.array([0.05, 0.24])
    d = bifurcation_diagram(PAPER, "mu", mus, transient_periods=100, periods=50, lyapunov=True, **SWEEP)
    assert d.x.shape == d.v.shape == (50, 2) and d.name == "mu"
    assert np.ptp(d.x[:, 0]) < 1e-10  # period 1: one point
    assert np.ptp(d.x[:, 1]) > 0.3    # chaos: a cloud
    assert np.all(d.x_min <= d.x.min(axis=0)) and np.all(d.x_max >= d.x.max(axis=0))
    assert np.array_equal(d.lam, lyapunov_sweep(PAPER, "mu", mus, transient_periods=100, periods=50, **SWEEP))
    vals, xs = d.points(last=10)
    assert vals.shape == xs.shape == (20,)
    x, v = poincare_section(PAPER.replace(mu=0.24), 0.45, 0.1, 100, 50)
    assert np.array_equal(d.x[:, 1], x) and np.array_equal(d.v[:, 1], v)


def test_parallel_sweep_is_bitwise_serial():
    mus = np.linspace(0.2, 0.4, 130)
    a = lyapunov_sweep(PAPER, "mu", mus, transient_periods=2, periods=5, parallel=False, **SWEEP)
    b = lyapunov_sweep(PAPER, "mu", mus, transient_periods=2, periods=5, parallel=True, **SWEEP)
    assert np.array_equal(a, b)


def test_progress_bar_chunks_give_the_same_numbers(capsys):
    mus = [0.24, 0.3]
    a = lyapunov_sweep(PAPER, "mu", mus, transient_periods=10, periods=30, progress=True, **SWEEP)
    b = lyapunov_sweep(PAPER, "mu", mus, transient_periods=10, periods=30, progress=False, **SWEEP)
    assert np.array_equal(a, b)


@pytest.mark.parametrize("kw,match", [
    ({"name": "beta"}, "name"), ({"name": "u_max"}, "name"), ({"values": [0.1, -0.2]}, "mu"),
    ({"values": []}, "values"), ({"periods": 0}, "periods"), ({"transient_periods": -2}, "transient_periods"),
    ({"steps_per_period": 1}, "steps_per_period"), ({"x0": [0.1, 0.2]}, "x0"),
])
def test_bad_sweep_inputs_name_the_parameter(kw, match):
    args = dict(name="mu", values=[0.1, 0.2], x0=0.45, v0=0.1, transient_periods=1, periods=2)
    args.update(kw)
    name, values = args.pop("name"), args.pop("values")
    with pytest.raises(ValueError, match=match):
        lyapunov_sweep(PAPER, name, values, **args)


def test_bad_values_for_other_fields():
    with pytest.raises(ValueError, match="omega"):
        lyapunov_sweep(PAPER, "omega", [1.0, 0.0], transient_periods=1, periods=1, **SWEEP)
    with pytest.raises(ValueError, match="phase"):
        bifurcation_diagram(PAPER, "mu", [0.1], transient_periods=1, periods=1, phase=7.0, **SWEEP)


def test_sweep_without_a_field_name_is_refused_not_ignored():
    # lyapunov_sweep(P, None, values) used to return one lane of P, ignoring the values
    with pytest.raises(TypeError, match="name=None must be the name of the swept"):
        lyapunov_sweep(PAPER, None, [0.1, 0.2], transient_periods=1, periods=1, **SWEEP)
    with pytest.raises(TypeError, match="name=None"):
        bifurcation_diagram(PAPER, None, [0.1, 0.2], transient_periods=1, periods=1, **SWEEP)
    with pytest.raises(TypeError, match="params=None"):
        lyapunov_sweep(None, "mu", [0.1], transient_periods=1, periods=1, **SWEEP)


def test_sweep_refuses_lanes_whose_step_is_too_long():
    # omega = 0.01 at 200 steps per period: h = 3.1 against the well's time scale 1/2.4
    with pytest.raises(ValueError, match=r"omega=0.01: the RK4 step h = T/steps_per_period = T/200"):
        lyapunov_sweep(PAPER, "omega", [1.1, 0.01], transient_periods=1, periods=1, **SWEEP)
