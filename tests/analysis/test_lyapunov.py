"""Lyapunov exponents: known exponents, estimator cross-checks, the paper's two trial points."""

import math

import numpy as np
import pytest

from dwo_env import OscillatorParams
from analysis.lyapunov import lyapunov_spectrum, max_lyapunov, max_lyapunov_batch
from analysis.poincare import orbit

PAPER = OscillatorParams()  # alpha=0.1, p=0.5, q=2.5, delta=-2, gamma=q, omega=1.1
LINEAR = OscillatorParams(alpha=0.1, p=1.0, q=2.5, delta=1.0, gamma=0.0, mu=0.3, omega=1.1)
# classic chaotic Duffing double well x'' + 0.3x' - x + x^3 = 0.5 cos(1.2 t) (smooth: p=1, q=4)
DUFFING = OscillatorParams(alpha=0.3, p=1.0, q=4.0, delta=-1.0, gamma=1.0, mu=0.5, omega=1.2)


def test_linear_damped_oscillator_is_minus_alpha_over_two():
    # x'' + alpha x' + x = mu cos(omega t): both exponents are -alpha/2 (underdamped), forcing
    # or not
    lam = max_lyapunov(LINEAR, 0.45, 0.1, 10, 200)
    assert abs(lam - (-0.05)) < 1e-3
    spec = lyapunov_spectrum(LINEAR, 0.45, 0.1, 10, 200)
    assert np.all(np.abs(spec + 0.05) < 1e-3)


def test_unforced_double_well_contracts():
    # smooth damping: at a well bottom the linearisation is underdamped -> lambda_1 = -alpha/2
    P = PAPER.replace(mu=0.0, p=1.0)  # well stiffness 1 at x_b = 0.64
    lam = max_lyapunov(P, 0.45, 0.1, 100, 400)
    assert abs(lam + 0.05) < 2e-3
    # the paper's fractional damping p = 0.5: negative too (physically -inf: the motion comes to
    # rest in finite time; the value is a property of the RK4 discretisation, see the docs)
    lam_half = max_lyapunov(PAPER.replace(mu=0.0), 0.45, 0.1, 100, 400)
    assert lam_half < 0


def test_paper_regular_and_chaotic_points():
    # the paper's trial points (Fig. 6): mu = 0.05 regular, mu = 0.24 chaotic; 300 + 1500
    # periods from (0.45, 0.1) as Fig. 5. Measured: -0.1110 and +0.1182 (stderr 0.003).
    lam_reg, info_reg = max_lyapunov(PAPER.replace(mu=0.05), 0.45, 0.1, 300, 1500, return_info=True)
    lam_chaos, info = max_lyapunov(PAPER.replace(mu=0.24), 0.45, 0.1, 300, 1500, return_info=True)
    assert lam_reg == pytest.approx(-0.1110, abs=2e-3)
    assert lam_chaos == pytest.approx(0.118, abs=0.015)
    assert lam_chaos > 10 * info["stderr"]
    assert info["u_rms"] == 0.0 and not info["saturated"]


def test_two_trajectory_agrees_with_tangent_space_on_smooth_chaos():
    # the paper's double well with viscous damping (p = 1, q = 2.5: Jacobian continuous) is
    # chaotic at mu = 0.36; lambda_1 = 0.146 by both estimators
    P = PAPER.replace(p=1.0, mu=0.36)
    lam = max_lyapunov(P, 0.45, 0.1, 100, 1000)
    spec = lyapunov_spectrum(P, 0.45, 0.1, 100, 1000)
    assert spec[0] > 0.05  # chaotic
    assert spec[0] >= spec[1]
    assert abs(lam - spec[0]) < 1e-4
    assert spec.sum() == pytest.approx(-0.1, abs=1e-6)
    # the classic chaotic Duffing (q = 4) by the tangent method: lambda_1 = 0.102
    assert lyapunov_spectrum(DUFFING, 0.45, 0.1, 100, 1000)[0] == pytest.approx(0.102, abs=0.01)


def test_spectrum_sum_is_the_mean_divergence():
    # p = 1: divergence -alpha exactly
    spec, div = lyapunov_spectrum(DUFFING, 0.45, 0.1, 50, 500, return_divergence=True)
    assert div == pytest.approx(-0.3, abs=1e-12)
    assert spec.sum() == pytest.approx(-0.3, abs=1e-6)
    # p = 2: divergence -2*alpha*<|v|>, a non-trivial time average
    P2 = DUFFING.replace(p=2.0)
    spec2, div2 = lyapunov_spectrum(P2, 0.45, 0.1, 50, 500, return_divergence=True)
    assert spec2.sum() == pytest.approx(div2, abs=1e-6)
    # the same time average by the trapezoid rule on the (bitwise same) orbit's grid
    o = orbit(P2, 0.45, 0.1, 50, 500)
    avg = -2 * 0.3 * np.trapezoid(np.abs(o.v), o.t) / (o.t[-1] - o.t[0])
    assert div2 == pytest.approx(avg, rel=1e-4)


@pytest.mark.parametrize("kw,match", [({"p": 0.5}, "p=0.5"), ({"p": 0.0}, "p=0.0"),
                                      ({"p": 1.0, "q": 1.5}, "q=1.5")])
def test_spectrum_refuses_non_smooth_fields(kw, match):
    with pytest.raises(ValueError, match=match) as e:
        lyapunov_spectrum(PAPER.replace(**kw), 0.45, 0.1, 1, 2)
    assert "max_lyapunov" in str(e.value)


def test_lambda_invariant_to_d0():
    P = PAPER.replace(mu=0.24)
    vals = []
    for d0 in (1e-9, 1e-8, 1e-7, 1e-6):
        lam, info = max_lyapunov(P, 0.45, 0.1, 100, 800, d0=d0, return_info=True)
        vals.append(lam)
        err = info["stderr"]
    assert np.ptp(vals) < 3 * err, (vals, err)
    # regular point: tiny statistical error, tight agreement
    reg = [max_lyapunov(PAPER.replace(mu=0.05), 0.45, 0.1, 100, 300, d0=d0) for d0 in (1e-9, 1e-7)]
    assert abs(reg[0] - reg[1]) < 1e-4


def test_history_and_renorm_interval():
    lam, hist, info = max_lyapunov(LINEAR, 0.45, 0.1, 5, 100, return_history=True, return_info=True)
    assert hist.shape == (100,) and info["t_history"].shape == (100,)
    assert hist[-1] == lam
    assert info["t_history"][-1] == pytest.approx(100 * LINEAR.period)
    assert abs(hist[50] - lam) < 1e-3  # converged
    # a renormalisation interval that does not divide the period (the last one is partial)
    lam2, hist2 = max_lyapunov(LINEAR, 0.45, 0.1, 5, 100, renorm_every=37, return_history=True)
    assert hist2.size == math.ceil(100 * 200 / 37)
    assert abs(lam2 - lam) < 1e-4


def test_seeded_directions():
    P = PAPER.replace(mu=0.24)
    a = max_lyapunov(P, 0.45, 0.1, 50, 300, seed=1)
    b = max_lyapunov(P, 0.45, 0.1, 50, 300, seed=1)
    c = max_lyapunov(P, 0.45, 0.1, 50, 300, seed=2)
    assert a == b
    assert a != c and abs(a - c) < 0.03
    assert max_lyapunov(P, 0.45, 0.1, 50, 300) == max_lyapunov(P, 0.45, 0.1, 50, 300, seed=None)


def test_batch_lanes_equal_single_runs_and_parallel_is_bitwise():
    P = PAPER.replace(mu=0.24)
    x0 = np.linspace(-1.2, 1.2, 5)
    b = max_lyapunov_batch(P, x0, 0.1, 20, 60)
    for i in (0, 3):
        assert b.lam[i] == max_lyapunov(P, x0[i], 0.1, 20, 60)
    many = np.linspace(-1.5, 1.5, 130)
    ser = max_lyapunov_batch(P, many, 0.0, 5, 20, parallel=False)
    par = max_lyapunov_batch(P, many, 0.0, 5, 20, parallel=True)
    assert np.array_equal(ser.lam, par.lam)
    assert np.array_equal(ser.history, par.history)
    assert ser.lam.shape == (130,) and ser.history.shape == (20, 130)


@pytest.mark.parametrize("kw,match", [
    ({"periods": 0}, "periods"), ({"periods": -3}, "periods"),
    ({"transient_periods": -1}, "transient_periods"),
    ({"steps_per_period": 0}, "steps_per_period"), ({"d0": -1e-8}, "d0"), ({"d0": 0.5}, "d0"),
    ({"renorm_every": 0}, "renorm_every"), ({"periods": 2.5}, "periods"), ({"x0": math.nan}, "x0"),
])
def test_bad_inputs_name_the_parameter(kw, match):
    args = dict(x0=0.45, v0=0.1, transient_periods=1, periods=2)
    args.update(kw)
    with pytest.raises(ValueError, match=match):
        max_lyapunov(PAPER, **args)


def test_params_must_be_oscillator_params():
    with pytest.raises(TypeError, match="OscillatorParams"):
        max_lyapunov({"mu": 0.24}, 0.45, 0.1, 1, 2)
    with pytest.raises(TypeError, match="params=None: max_lyapunov needs an OscillatorParams"):
        max_lyapunov(None, 0.45, 0.1, 1, 2)


def test_step_too_long_for_the_well_is_refused():
    # omega = 0.015 at 200 RK4 steps per period: h = 2.09, h*Omega = 5 (the well's own time
    # scale Omega = sqrt(-delta*(1 + q(q-1)/2)) = 2.4): RK4 goes unstable; refused up front
    P = PAPER.replace(omega=0.015)
    with pytest.raises(ValueError, match=r"omega=0.015: the RK4 step h = T/steps_per_period"):
        max_lyapunov(P, 0.45, 0.1, 1, 2)
    with pytest.raises(ValueError, match="omega=0.015"):
        lyapunov_spectrum(P.replace(p=1.0), 0.45, 0.1, 1, 2)


def test_collapsed_pair_warns_why():
    # slow forcing (omega = 0.025, 2000 steps per period: h*Omega = 0.3) with the paper's p = 0.5:
    # the motion comes to rest and the pair collapses to zero distance in finite time, so
    # lambda_1 = -inf; it must come with a warning saying why (issue 13)
    P = PAPER.replace(omega=0.025)
    with pytest.warns(RuntimeWarning, match="collapsed to exactly the same state"):
        lam = max_lyapunov(P, 0.45, 0.1, 0, 5, steps_per_period=2000)
    assert lam == -np.inf


def test_reported_stderr_is_calibrated_against_independent_estimates():
    # The batch-means standard error (10 blocks of the averaging window) should match the
    # spread of independent estimates of the same exponent. At the paper's chaotic point,
    # 64 initial conditions on the chaotic attractor (points of one orbit 5 periods apart,
    # each perturbed by 1e-3, which chaos amplifies to O(1) within the 30 transient periods,
    # so the 64 trajectories are independent over the 400 averaged ones): the standard
    # deviation of the 64 lambda_1 against the RMS reported standard error. Calibrated within
    # the factor 2/3..3/2 (measured 0.90..1.07 over seeds 0-2 with 64 and 128 initial
    # conditions; the sampling error of the ratio at 64 is about 10%).
    from dwo_env import simulate

    P = OscillatorParams()
    n, gap, spp = 64, 5, 200
    _, x, v = simulate(P, 0.45, 0.1, P.period * (100 + n * gap), P.period / spp)
    idx = spp * (100 + gap * np.arange(n))
    rng = np.random.default_rng(0)
    x0 = x[idx] + rng.normal(0.0, 1e-3, n)
    v0 = v[idx] + rng.normal(0.0, 1e-3, n)
    b = max_lyapunov_batch(P, x0, v0, 30, 400, steps_per_period=spp, progress=False)
    assert np.all(b.lam > 0.05), "every initial condition must be on the chaotic attractor"
    assert np.all(np.isfinite(b.stderr)) and np.all(b.stderr > 0)
    spread = b.lam.std(ddof=1)
    reported = math.sqrt(np.mean(b.stderr ** 2))
    assert 2 / 3 < spread / reported < 3 / 2, (spread, reported)
    # the error is that of the mean over the window, not of one block (which is sqrt(10) larger)
    assert spread / (reported * math.sqrt(10)) < 1 / 2
