"""Tests of dwo_env.melnikov: orbit, I1, I2, mu_c, closed forms, (controlled) Melnikov function.

The independent reference is mpmath quadrature over the explicit homoclinic orbit. Slow checks
are marked ``expensive`` and run only with DWO_EXTENSIVE_TESTS=1.
"""

from __future__ import annotations

import ast
import math
import pathlib
import types

import mpmath as mp
import numpy as np
import pytest

from dwo_env import melnikov as M
from dwo_env.params import OscillatorParams

def P(**kw) -> OscillatorParams:
    return OscillatorParams(**kw)


def duck(**kw):
    """A params-like object bypassing OscillatorParams' own validation."""
    base = dict(alpha=0.1, p=0.5, q=2.5, delta=-2.0, gamma=2.5, mu=0.24, omega=1.1)
    base.update(kw)
    return types.SimpleNamespace(**base)


# ------------------------------------------------------------------ mpmath reference
def mp_integrals(p, q, delta, gamma, omega):
    """(I1 of the right branch, I2) by mpmath quadrature of the explicit orbit (eqs. 9-10)."""
    k_est = omega * 2.0 / (q - 2.0) / math.sqrt(-delta)
    dps = 25 + math.ceil((math.pi * k_est / 2) / math.log(10))  # I1 ~ exp(-pi k/2): cancellation
    with mp.workdps(dps):
        q_, d_, g_, w_, p_ = map(mp.mpf, (q, delta, gamma, omega, p))
        nu = 2 / (q_ - 2)
        b = mp.sqrt(-d_)
        A = (-d_ * q_ / (2 * g_)) ** (1 / (q_ - 2))

        def v(t):
            s = (q_ - 2) / 2 * b * t
            return -A * b * mp.tanh(s) / mp.cosh(s) ** nu

        T = (nu * mp.log(2) + abs(mp.log(A * b)) + mp.pi * k_est / 2 + (dps + 5) * mp.log(10)) / b
        h = min(mp.pi / w_, nu / b)
        pts = [i * h for i in range(int(mp.ceil(T / h)) + 1)]
        i1 = 2 * mp.quad(lambda t: v(t) * mp.sin(w_ * t), pts)  # even integrand
        i2 = 2 * mp.quad(lambda t: abs(v(t)) ** (p_ + 1), [0, nu / b, 4 * nu / b, mp.inf])
        return float(i1), float(i2)


QUAD_CASES = [
    # p, q, delta, gamma, omega
    (0.5, 2.5, -2.0, 2.5, 1.1),  # the paper's case
    (0.1, 2.1, -2.0, 2.1, 0.05),
    (1.0, 2.1, -8.0, 1.0, 1.0),
    (0.7, 2.1, -50.0, 2.1, 15.0),  # I1 ~ 1e-29
    (2.0, 8.0, -2.0, 8.0, 15.0),
    (1.5, 8.0, -0.5, 3.0, 0.05),
    (0.0, 3.0, -1.0, 1.0, 2.0),
    (1.0, 4.0, -1.0, 1.0, 15.0),
    (0.3, 10.0, -3.0, 0.2, 5.0),
    (1.2, 2.05, -2.0, 2.05, 0.3),
    (0.25, 3.7, -1.3, 0.6, 0.7),
]


@pytest.mark.parametrize("p,q,delta,gamma,omega", QUAD_CASES)
def test_mu_c_against_mpmath_quadrature(p, q, delta, gamma, omega):
    i1, i2 = mp_integrals(p, q, delta, gamma, omega)
    prm = P(alpha=0.37, p=p, q=q, delta=delta, gamma=gamma, omega=omega)
    assert M.melnikov_i1(prm) == pytest.approx(i1, rel=1e-10)
    assert M.melnikov_i1(prm, branch=-1) == pytest.approx(-i1, rel=1e-10)
    assert M.melnikov_i2(prm) == pytest.approx(i2, rel=1e-10)
    assert M.critical_amplitude(prm) == pytest.approx(0.37 * i2 / abs(i1), rel=1e-9)


@pytest.mark.expensive
def test_mu_c_against_mpmath_extreme_cancellation():
    # q = 2.1, omega = 15, delta = -2: k = 212, I1 ~ 1e-145 (needs ~170 digits in the quadrature)
    i1, i2 = mp_integrals(0.7, 2.1, -2.0, 2.1, 15.0)
    prm = P(p=0.7, q=2.1, omega=15.0)
    assert M.critical_amplitude(prm) == pytest.approx(0.1 * i2 / abs(i1), rel=1e-9)


def test_mu_c_gamma_form_full_range_against_mpmath():
    """1e-10 relative for omega in [0.01, 20], q in [2.05, 10] (mpmath's complex Gamma)."""
    qs = [2.05, 2.2, 2.5, 3.0, 4.0, 5.5, 7.0, 10.0]
    ws = np.geomspace(0.01, 20.0, 13)
    for q in qs:
        prm = P(alpha=1.0, p=0.8, q=q, delta=-2.0, gamma=q)
        got = M.log_critical_amplitude(prm, ws)
        with mp.workdps(40):
            nu, b = 2 / (mp.mpf(q) - 2), mp.sqrt(2)
            A = (2 * mp.mpf(q) / (2 * q)) ** (1 / (mp.mpf(q) - 2))
            i2 = b**0.8 * A**1.8 * nu * mp.beta(mp.mpf(1.4), 0.9 * nu)
            for w, g in zip(ws, got):
                k = mp.mpf(w) * nu / b
                j = 2 ** (nu - 1) * abs(mp.gamma((nu + 1j * k) / 2)) ** 2 / mp.gamma(nu)
                assert abs(g - float(mp.log(i2 / (A * k * j)))) < 1e-10, (q, w)
    # no underflow: ln mu_c finite and mu_c still exact where I1 ~ exp(-890)
    prm = P(q=2.05, gamma=2.05, omega=20.0)
    assert np.isfinite(M.log_critical_amplitude(prm))
    assert abs(M.melnikov_i1(prm)) < 1e-300  # I1 itself underflows; its log does not
    assert M.critical_amplitude(prm) == math.inf


def test_i2_special_values():
    prm = P(p=0.0, q=3.3, delta=-1.7, gamma=0.4)
    assert M.melnikov_i2(prm) == pytest.approx(2 * M.homoclinic_excursion(prm), rel=1e-14)
    # p = 1, q = 4: int v*^2 dt = (2/3) sqrt(-delta)^3 * (2/gamma)  (Duffing)
    prm = P(p=1.0, q=4.0, delta=-1.5, gamma=0.8)
    assert M.melnikov_i2(prm) == pytest.approx(4.0 / 3.0 * 1.5**1.5 / 0.8, rel=1e-14)


def test_paper_eq18_lacks_jacobian():
    for p, q, d, g in [(0.5, 2.5, -2.0, 2.5), (1.3, 3.0, -0.7, 2.0), (2.0, 6.0, -3.0, 1.0)]:
        prm = P(p=p, q=q, delta=d, gamma=g)
        A = M.homoclinic_excursion(prm)
        printed = (-d) ** ((p + 1) / 2) * A ** (p + 1) * float(mp.beta((p + 2) / 2, (p + 1) / (q - 2)))
        assert printed / M.melnikov_i2(prm) == pytest.approx((q - 2) / 2 * math.sqrt(-d), rel=1e-13)


# ------------------------------------------------------------------ J_nu(k) and closed forms
@pytest.mark.parametrize("nu,k", [(0.25, 0.3), (0.25, 6.0), (1.0, 2.0), (2.5, 0.0), (4.0, 10.0), (40.0, 3.0), (7.3, 25.0)])
def test_sech_power_fourier_against_quadrature(nu, k):
    dps = 25 + math.ceil(math.pi * k / 2 / math.log(10))
    with mp.workdps(dps):
        T = (nu * mp.log(2) + (dps + 5) * mp.log(10)) / nu
        h = mp.pi / k if k > 0 else T
        h = min(h, mp.mpf(2))
        pts = [i * h for i in range(int(mp.ceil(T / h)) + 1)]
        ref = 2 * mp.quad(lambda s: mp.cos(k * s) / mp.cosh(s) ** nu, pts)
    assert M.sech_power_fourier(nu, k) == pytest.approx(float(ref), rel=1e-12)


def test_sech_power_fourier_integer_closed_forms():
    k = np.concatenate([[0.0, 1e-6], np.geomspace(1e-3, 400.0, 60)])
    for m in range(1, 9):
        got = M.sech_power_fourier_integer(m, k)
        ref = np.exp(M.log_sech_power_fourier(float(m), k))
        ok = ref > 1e-290
        np.testing.assert_allclose(got[ok], ref[ok], rtol=2e-12)
    # the printed C.9-C.11
    kk = np.linspace(0.01, 8, 9)
    h = np.pi * kk / 2
    np.testing.assert_allclose(M.sech_power_fourier_integer(1, kk), np.pi / np.cosh(h), rtol=1e-13)
    np.testing.assert_allclose(M.sech_power_fourier_integer(2, kk), np.pi * kk / np.sinh(h), rtol=1e-13)
    np.testing.assert_allclose(M.sech_power_fourier_integer(3, kk), np.pi * (kk**2 + 1) / (2 * np.cosh(h)), rtol=1e-13)
    np.testing.assert_allclose(M.sech_power_fourier_integer(4, kk), np.pi * kk * (kk**2 + 4) / (6 * np.sinh(h)), rtol=1e-13)
    assert M.sech_power_fourier_integer(2, 0.0) == pytest.approx(2.0, rel=1e-15)


def test_recurrence_c3_holds_for_real_nu():
    k = np.linspace(0.0, 30.0, 31)
    for nu in (0.3, 1.0, 2.7, 9.5):
        lhs = M.log_sech_power_fourier(nu + 2, k) - M.log_sech_power_fourier(nu, k)
        np.testing.assert_allclose(lhs, np.log((k**2 + nu**2) / (nu * (nu + 1))), atol=1e-12)


def _i1_corrected(m, w, d, g):
    """The corrected I1(1)..I1(4) (absolute values) of the module docstring."""
    b = math.sqrt(-d)
    if m == 1:
        return math.sqrt(-2 * d / g) * math.pi * w / (b * math.cosh(math.pi * w / (2 * b)))
    if m == 2:
        return (-3 * d / (2 * g)) * 4 * math.pi * w**2 / (-d * math.sinh(math.pi * w / b))
    if m == 3:
        return (-4 * d / (3 * g)) ** 1.5 * 3 * math.pi * w * (9 * w**2 - d) / (2 * (-d) ** 1.5 * math.cosh(3 * math.pi * w / (2 * b)))
    return (-5 * d / (4 * g)) ** 2 * 32 * math.pi * w**2 * (4 * w**2 - d) / (3 * d**2 * math.sinh(2 * math.pi * w / b))


def _i1_printed(m, w, d, g):
    """I1(1)..I1(4) as printed after eq. (C.11)."""
    b = math.sqrt(-d)
    if m == 1:
        return math.sqrt(-2 * d / g) * math.pi * w / math.cosh(math.pi * w / (2 * b))
    if m == 2:
        return (-3 * d / (2 * g)) * 2 * math.pi * w**2 / (b * math.sinh(math.pi * w / b))
    if m == 3:
        return (-4 * d / (3 * g)) ** 1.5 * math.pi * (9 * w**2 - d) / (2 * b * w * math.cosh(3 * math.pi * w / (2 * b)))
    return (-5 * d / (4 * g)) ** 2 * 8 * math.pi * (4 * w**2 - d) / (3 * (-d) * math.sinh(2 * math.pi * w / b))


def _mu_c_corrected(m, p, w, d, g, alpha=1.0):
    """Corrected B.5-B.8 (B.5 is as printed)."""
    b = math.sqrt(-d)
    B = lambda x, y: math.exp(math.lgamma(x) + math.lgamma(y) - math.lgamma(x + y))  # noqa: E731
    if m == 1:
        return alpha * 2 ** (p / 2) * (-d) ** (p + 0.5) / (math.pi * w * g ** (p / 2)) * B((p + 2) / 2, (p + 1) / 2) * math.cosh(math.pi * w / (2 * b))
    if m == 2:
        return alpha * 3**p * (-d) ** (1.5 * p + 1) / (2 ** (p + 1) * math.pi * w**2 * g**p) * B((p + 2) / 2, p + 1) * math.sinh(math.pi * w / b)
    if m == 3:
        return (
            alpha * 2 ** (3 * p + 1) * (-d) ** (2 * p + 1.5)
            / (3 ** (1.5 * p) * math.pi * w * (9 * w**2 - d) * g ** (1.5 * p))
            * B((p + 2) / 2, 1.5 * (p + 1)) * math.cosh(3 * math.pi * w / (2 * b))
        )
    return (
        alpha * 3 * 5 ** (2 * p) * (-d) ** (2.5 * p + 2)
        / (2 ** (4 * p + 3) * math.pi * w**2 * (4 * w**2 - d) * g ** (2 * p))
        * B((p + 2) / 2, 2 * (p + 1)) * math.sinh(2 * math.pi * w / b)
    )


def _mu_c_printed(m, p, w, d, g, alpha=1.0):
    """B.5-B.8 exactly as printed."""
    b = math.sqrt(-d)
    B = lambda x, y: math.exp(math.lgamma(x) + math.lgamma(y) - math.lgamma(x + y))  # noqa: E731
    if m == 1:
        return _mu_c_corrected(1, p, w, d, g, alpha)
    if m == 2:
        return alpha * 3**p * (-d) ** (1.5 * p + 2) / (2 ** (p + 1) * math.pi * w**2 * g**p) * B((p + 2) / 2, p + 1) * math.sinh(math.pi * w / b)
    if m == 3:
        return (
            alpha * 2 ** (1.2 * (p + 1)) * (-d) ** (1.1 * p - 0.4)
            / (3 ** (0.6 * (p + 1)) * math.pi * (9 * w**2 - d) * w * g ** (0.6 * p + 0.9))
            * B((p + 2) / 2, 1.5 * (p + 1)) * math.cosh(3 * math.pi * w / (2 * b))
        )
    return (
        alpha * 5 ** (2 * p) * (-d) ** (2.5 * p + 1.5)
        / (2 ** (4 * p + 3) * math.pi * (4 * w**2 - d) * w**2 * g ** (2 * p))
        * B((p + 2) / 2, 2 * (p + 1)) * math.sinh(2 * math.pi * w / b)
    )


Q_OF_M = {1: 4.0, 2: 3.0, 3: 8.0 / 3.0, 4: 2.5}


@pytest.mark.parametrize("m", [1, 2, 3, 4])
def test_appendix_closed_forms(m):
    q = Q_OF_M[m]
    for p, w, d, g in [(0.5, 1.1, -2.0, q), (1.7, 0.3, -0.6, 1.9), (0.0, 4.0, -3.0, 0.5)]:
        prm = P(alpha=0.2, p=p, q=q, delta=d, gamma=g, omega=w)
        ref_i1 = abs(M.melnikov_i1(prm))
        assert abs(M.melnikov_i1_closed_form(prm)) == pytest.approx(ref_i1, rel=1e-13)
        assert _i1_corrected(m, w, d, g) == pytest.approx(ref_i1, rel=1e-13)
        mu_c = M.critical_amplitude(prm)
        assert M.critical_amplitude_closed_form(prm) == pytest.approx(mu_c, rel=1e-13)
        assert _mu_c_corrected(m, p, w, d, g, 0.2) == pytest.approx(mu_c, rel=1e-12)
        # the printed forms and their errors (documented in the module docstring)
        ratio_i1 = _i1_printed(m, w, d, g) / ref_i1
        expected = {1: math.sqrt(-d), 2: math.sqrt(-d) / 2, 3: -d / (3 * w * w), 4: -d / (4 * w * w)}[m]
        assert ratio_i1 == pytest.approx(expected, rel=1e-12)
        ratio_mu = _mu_c_printed(m, p, w, d, g, 0.2) / mu_c
        if m == 1:
            assert ratio_mu == pytest.approx(1.0, rel=1e-12)
        elif m == 2:
            assert ratio_mu == pytest.approx(-d, rel=1e-12)
        elif m == 4:
            assert ratio_mu == pytest.approx(1 / (3 * math.sqrt(-d)), rel=1e-12)
    if m == 3:
        # B.7 as printed: at the paper's delta = -2, gamma = q it is 2^-4.4 * 3^0.3 = 0.0659 times
        # the right value for every p and omega; its delta- and gamma-dependence is wrong too
        for p, w in [(0.1, 0.4), (1.0, 1.0), (2.0, 2.5)]:
            r = _mu_c_printed(3, p, w, -2.0, q) / _mu_c_corrected(3, p, w, -2.0, q)
            assert r == pytest.approx(2**-4.4 * 3**0.3, rel=1e-12)
        r = [_mu_c_printed(3, 1.0, 1.0, d, g) / _mu_c_corrected(3, 1.0, 1.0, d, g) for d, g in [(-2.0, q), (-0.5, q), (-2.0, 0.5)]]
        assert max(r) / min(r) > 1.5


def test_closed_form_integer_m_general():
    for m in (5, 6, 9):
        q = 2.0 + 2.0 / m
        prm = P(p=0.9, q=q, delta=-1.2, gamma=0.7)
        w = np.linspace(0.05, 6.0, 25)
        np.testing.assert_allclose(M.critical_amplitude_closed_form(prm, w), M.critical_amplitude(prm, w), rtol=1e-12)
    with pytest.raises(ValueError, match="q="):
        M.melnikov_i1_closed_form(P(q=3.5))


# ------------------------------------------------------------------ orbit
ORBIT_CASES = [(2.5, -2.0, 2.5), (4.0, -1.0, 1.0), (2.1, -3.0, 0.5), (8.0, -0.7, 2.0), (3.3, -1.7, 0.4)]


@pytest.mark.parametrize("q,delta,gamma", ORBIT_CASES)
def test_orbit_satisfies_ode_and_energy(q, delta, gamma):
    prm = P(q=q, delta=delta, gamma=gamma)
    nu, beta = 2 / (q - 2), math.sqrt(-delta)
    t = np.linspace(-6 * nu / beta - 3, 6 * nu / beta + 3, 301)
    x, v = M.homoclinic_orbit(prm, t)
    assert x.shape == v.shape == (2, t.size)
    np.testing.assert_array_equal(x[1], -x[0])
    np.testing.assert_array_equal(v[1], -v[0])
    scale = M.homoclinic_excursion(prm) ** 2 * (-delta)
    for b in range(2):
        np.testing.assert_allclose(prm.energy(x[b], v[b]), 0.0, atol=1e-14 * scale)
    # x' = v and v' = -delta x - gamma sgn(x)|x|^(q-1): 6th-order central differences
    h = 1e-3
    c = np.array([-1, 9, -45, 0, 45, -9, 1]) / (60 * h)
    xs, vs = (np.stack(z) for z in zip(*[M.homoclinic_orbit(prm, t + j * h, branch=1) for j in range(-3, 4)]))
    dx, dv = c @ xs, c @ vs
    xr, vr = M.homoclinic_orbit(prm, t, branch=1)
    np.testing.assert_allclose(dx, vr, atol=1e-9 * math.sqrt(scale))
    acc = -delta * xr - gamma * np.sign(xr) * np.abs(xr) ** (q - 1)
    np.testing.assert_allclose(dv, acc, atol=1e-8 * scale)


def test_orbit_conventions():
    prm = P(q=3.3, delta=-1.7, gamma=0.4)
    x0, v0 = M.homoclinic_orbit(prm, 0.0, branch=1)
    assert x0 == pytest.approx(prm.x_max, rel=1e-15) and v0 == 0.0
    assert M.homoclinic_excursion(prm) == pytest.approx((1.7 * 3.3 / 0.8) ** (1 / 1.3), rel=1e-14)
    assert M.separatrix_energy(prm) == 0.0
    t = np.linspace(-5, 5, 11)
    x, v = M.homoclinic_orbit(prm, t, branch=1)
    assert np.all(x > 0) and np.all(v[t < 0] > 0) and np.all(v[t > 0] < 0)
    xl, vl = M.homoclinic_orbit(prm, t, branch=-1)
    np.testing.assert_array_equal(xl, -x)
    # far tails: no overflow, no warning, decays like exp(-sqrt(-delta)|t|)
    xt, vt = M.homoclinic_orbit(prm, np.array([-1e6, 1e6, 40.0]), branch=1)
    assert xt[0] == xt[1] == 0.0 and np.all(np.isfinite(vt))
    assert xt[2] == pytest.approx(prm.x_max * 2 ** (2 / 1.3) * math.exp(-math.sqrt(1.7) * 40), rel=1e-12)
    with pytest.raises(ValueError, match="branch"):
        M.homoclinic_orbit(prm, t, branch=0)


# ------------------------------------------------------------------ mu_c API
def test_critical_amplitude_shapes_and_values():
    prm = P()
    mu_c = M.critical_amplitude(prm)
    assert isinstance(mu_c, float)
    assert mu_c == pytest.approx(0.0995011981566275, rel=1e-12)  # the paper's case
    assert isinstance(M.critical_amplitude(prm, 1.1), float)
    assert M.critical_amplitude(prm, 1.1) == mu_c
    w = np.linspace(0.1, 3, 6).reshape(2, 3)
    out = M.critical_amplitude(prm, w)
    assert isinstance(out, np.ndarray) and out.shape == (2, 3)
    assert out[0, 0] == pytest.approx(M.critical_amplitude(prm, 0.1), rel=1e-15)
    assert M.critical_amplitude(prm.replace(alpha=0.0)) == 0.0
    assert M.critical_amplitude(prm.replace(alpha=0.0), w).shape == (2, 3)
    assert M.log_critical_amplitude(prm.replace(alpha=0.0)) == -math.inf
    # mu_c is linear in alpha and independent of mu
    assert M.critical_amplitude(prm.replace(alpha=0.3, mu=0.01)) == pytest.approx(3 * mu_c, rel=1e-14)


def test_fig4_grid_vectorised_in_omega_equals_pointwise():
    # Fig. 4's grid comes from one vectorised call per (p, q) over all omega (no Python loop
    # over omega): the array path must give the scalar path's values
    qs, ps, ws = (2.5, 3.0, 3.5, 4.0), (0.1, 0.5, 1.0, 2.0), np.linspace(0.01, 3.0, 500)
    grid = np.array([[M.critical_amplitude(P(alpha=1.0, p=p, q=q, gamma=q), ws) for p in ps] for q in qs])
    assert grid.shape == (4, 4, 500) and np.all(np.isfinite(grid)) and np.all(grid > 0)
    for i, q in enumerate(qs):
        for j, p in enumerate(ps):
            prm = P(alpha=1.0, p=p, q=q, gamma=q)
            pointwise = [M.critical_amplitude(prm, float(w)) for w in ws[::50]]
            np.testing.assert_allclose(grid[i, j, ::50], pointwise, rtol=1e-14)


BAD = [
    (dict(delta=0.0), "delta"),
    (dict(delta=1.0), "delta"),
    (dict(gamma=0.0), "gamma"),
    (dict(gamma=-1.0), "gamma"),
    (dict(q=2.0, gamma=2.0), "q"),
    (dict(q=1.5, gamma=1.5), "q"),
]


@pytest.mark.parametrize("kw,name", BAD)
def test_bad_params_raise(kw, name):
    prm = P(**kw)
    for fn in (M.critical_amplitude, M.melnikov_scales, M.melnikov_i2, M.homoclinic_excursion, M.melnikov_margin):
        with pytest.raises(ValueError, match=rf"^{name}="):
            fn(prm)
    with pytest.raises(ValueError, match=rf"^{name}="):
        M.homoclinic_orbit(prm, [0.0])
    with pytest.raises(ValueError, match=rf"^{name}="):
        M.melnikov_function(prm, 0.0)


@pytest.mark.parametrize("kw,name", [(dict(p=-0.5), "p"), (dict(alpha=-0.1), "alpha"), (dict(q=math.inf), "q"), (dict(delta=-math.inf), "delta")])
def test_bad_duck_params_raise(kw, name):
    with pytest.raises(ValueError, match=rf"^{name}="):
        M.critical_amplitude(duck(**kw))


def test_oscillator_params_rejects_negative_p():
    with pytest.raises(ValueError, match="^p="):
        OscillatorParams(p=-1.0)


@pytest.mark.parametrize("omega", [0.0, -1.0, math.nan, math.inf, np.array([1.0, 0.0]), np.array([0.5, math.nan]), np.array([[1.0], [-math.inf]])])
def test_bad_omega_raises(omega):
    with pytest.raises(ValueError, match="^omega"):
        M.critical_amplitude(P(), omega)
    with pytest.raises(ValueError, match="^omega"):
        M.log_abs_melnikov_i1(P(), omega)


def test_module_imports_no_gym_no_scipy_at_import():
    src = pathlib.Path(M.__file__).read_text()
    top = [n for n in ast.parse(src).body if isinstance(n, (ast.Import, ast.ImportFrom))]
    names = {a.name.split(".")[0] for n in top if isinstance(n, ast.Import) for a in n.names}
    names |= {(n.module or "").split(".")[0] for n in top if isinstance(n, ast.ImportFrom) and n.level == 0}
    assert names <= {"__future__", "dataclasses", "math", "typing", "numpy"}, names
    assert "gymnasium" not in src.replace("no Gymnasium", "")


# ------------------------------------------------------------------ M(t0), zeros
def test_melnikov_function_and_zeros():
    prm = P()  # mu = 0.24 > mu_c ~ 0.0995
    i1, i2 = M.melnikov_i1(prm), M.melnikov_i2(prm)
    t0 = np.linspace(0, prm.period, 37)
    np.testing.assert_allclose(M.melnikov_function(prm, t0), -prm.mu * i1 * np.sin(prm.omega * t0) - prm.alpha * i2, rtol=1e-14)
    both = M.melnikov_function(prm, t0, branch=None)
    assert both.shape == (2, t0.size)
    np.testing.assert_allclose(both[1], M.melnikov_function(prm, t0 + np.pi / prm.omega), atol=1e-14)
    assert isinstance(M.melnikov_function(prm, 0.3), float)
    for b in (1, -1):
        z = M.melnikov_zeros(prm, branch=b)
        assert z.shape == (2,) and np.all((0 <= z) & (z < prm.period)) and np.all(np.diff(z) > 0)
        np.testing.assert_allclose(M.melnikov_function(prm, z, branch=b), 0.0, atol=1e-15)
        # simple zeros: M' != 0
        assert np.all(np.abs(np.cos(prm.omega * z)) > 0.1)
    assert M.melnikov_zeros(prm.replace(mu=0.05)).size == 0
    mu_c = M.critical_amplitude(prm)
    tang = M.melnikov_zeros(prm.replace(mu=mu_c))
    assert tang == pytest.approx([0.5 * math.pi / prm.omega])
    assert M.melnikov_zeros(prm.replace(alpha=0.0)) == pytest.approx([0.0, math.pi / prm.omega])
    assert M.melnikov_zeros(prm.replace(mu=0.0)).size == 0
    with pytest.raises(ValueError, match="mu=0 and alpha=0"):
        M.melnikov_zeros(prm.replace(mu=0.0, alpha=0.0))


def test_melnikov_margin_uncontrolled():
    prm = P()
    i1 = abs(M.melnikov_i1(prm))
    assert M.melnikov_margin(prm) == pytest.approx(i1 * (prm.mu - M.critical_amplitude(prm)), rel=1e-13)
    assert M.melnikov_margin(prm.replace(mu=0.05)) < 0
    # the grid + parabolic refinement on a zero policy reproduces the exact maximum
    assert M.melnikov_margin(prm, lambda x, v, t: np.zeros_like(x), n_t0=64) == pytest.approx(M.melnikov_margin(prm), abs=1e-12)


# ------------------------------------------------------------------ controlled Melnikov
CTRL = [P(), P(p=1.0, q=4.0, delta=-1.0, gamma=1.0, omega=0.8), P(p=0.3, q=2.1, delta=-2.0, gamma=2.1, omega=1.5), P(p=2.0, q=8.0, omega=3.0)]


def test_orbit_quadrature_truncation_and_convergence():
    for prm in CTRL:
        t, w = M.orbit_quadrature(prm)
        assert np.all(np.diff(t) > 0) and np.all(w > 0)
        np.testing.assert_allclose(t, -t[::-1], atol=0)
        tmax = t[-1] + (t[-1] - t[-2])  # beyond the last node
        _, v = M.homoclinic_orbit(prm, np.linspace(0, tmax, 20001), branch=1)
        _, vt = M.homoclinic_orbit(prm, np.array([tmax, 2 * tmax, 10 * tmax]), branch=1)
        assert np.all(np.abs(vt) <= 1e-16 * np.abs(v).max())
        # I2 with a fractional power (non-smooth at t = 0) and I1: the rule vs the closed forms
        _, v1 = M.homoclinic_orbit(prm, t, branch=1)
        assert np.sum(w * np.abs(v1) ** (prm.p + 1)) == pytest.approx(M.melnikov_i2(prm), rel=1e-12)
        assert np.sum(w * v1 * np.sin(prm.omega * t)) == pytest.approx(M.melnikov_i1(prm), rel=1e-11)
        # refining the mesh and tightening the truncation change nothing
        t2, w2 = M.orbit_quadrature(prm, n_nodes=4 * t.size)
        t3, w3 = M.orbit_quadrature(prm, rtol=1e-30)
        assert t2.size > 2 * t.size
        for tt, ww in ((t2, w2), (t3, w3)):
            _, vv = M.homoclinic_orbit(prm, tt, branch=1)
            assert np.sum(ww * vv * np.sin(prm.omega * tt)) == pytest.approx(M.melnikov_i1(prm), rel=1e-11)


@pytest.mark.parametrize("prm", CTRL)
def test_controlled_velocity_feedback(prm):
    c = 0.21
    t0 = np.linspace(0, prm.period, 9)
    dm = M.controlled_melnikov(prm, lambda x, v, t: -c * v, t0, include_uncontrolled=False)
    assert dm.shape == (2, t0.size)
    np.testing.assert_allclose(dm, -c * M.melnikov_i2(prm.replace(p=1.0)), rtol=1e-12)
    # a fractional-damping control: -c sgn(v)|v|^p adds -c I2(p), i.e. alpha -> alpha + c
    dm = M.controlled_melnikov(prm, lambda x, v, t: -c * np.sign(v) * np.abs(v) ** prm.p, t0)
    np.testing.assert_allclose(dm, M.melnikov_function(prm.replace(alpha=prm.alpha + c), t0, branch=None), rtol=1e-11, atol=1e-13)


@pytest.mark.parametrize("prm", CTRL)
def test_controlled_forcing_cancellation(prm):
    eta = 0.7 * prm.mu
    t0 = np.linspace(-1.0, 2 * prm.period, 17)
    got = M.controlled_melnikov(prm, lambda x, v, t: -eta * np.cos(prm.omega * t), t0)
    ref = M.melnikov_function(prm.replace(mu=prm.mu - eta), t0, branch=None)
    np.testing.assert_allclose(got, ref, rtol=1e-11, atol=1e-13)
    # the Melnikov cancellation baseline u = -(mu - mu_c) cos(omega t) puts M at tangency
    mu_c = M.critical_amplitude(prm)
    pol = lambda x, v, t: -(prm.mu - mu_c) * np.cos(prm.omega * t)  # noqa: E731
    assert M.melnikov_margin(prm, pol) == pytest.approx(0.0, abs=1e-11 * prm.alpha * M.melnikov_i2(prm))


@pytest.mark.parametrize("prm", CTRL)
def test_controlled_other_harmonic(prm):
    eps, Om, phi = 0.13, 2.7 * prm.omega, 0.4
    t0 = np.linspace(0, 5.0, 11)
    got = M.controlled_melnikov(prm, lambda x, v, t: eps * np.cos(Om * t + phi), t0, include_uncontrolled=False, omega_max=Om)
    for bi, b in enumerate(M.BRANCHES):
        ref = -eps * M.melnikov_i1(prm, Om, branch=b) * np.sin(Om * t0 + phi)
        np.testing.assert_allclose(got[bi], ref, rtol=1e-9, atol=1e-13 * eps)


def test_controlled_branch_symmetry_and_single_batched_call():
    prm = P()
    calls = []

    def pol(x, v, t):  # odd in (x, v) and shifted by half a period: pi(-x,-v,t+T/2) = -pi(x,v,t)
        calls.append((x.shape, v.shape, t.shape))
        return -0.05 * x**3 + 0.1 * v * x**2 - 0.02 * np.cos(prm.omega * t)

    t0 = np.linspace(0, prm.period, 16, endpoint=False)
    got = M.controlled_melnikov(prm, pol, t0)
    assert len(calls) == 1 and calls[0][0] == calls[0][1] == calls[0][2] and calls[0][0][:2] == (2, 16)
    np.testing.assert_allclose(got[1], np.roll(got[0], -8), rtol=1e-12, atol=1e-14)
    one = M.controlled_melnikov(prm, pol, t0, branch=-1)
    np.testing.assert_allclose(one, got[1], rtol=1e-14)
    assert M.controlled_melnikov(prm, pol, 0.3).shape == (2,)
    assert M.controlled_melnikov(prm, None, t0) == pytest.approx(M.melnikov_function(prm, t0, branch=None))
    with pytest.raises(ValueError, match="shape"):
        M.controlled_melnikov(prm, lambda x, v, t: x[..., :3], t0)
    with pytest.raises(ValueError, match="non-finite"):
        M.controlled_melnikov(prm, lambda x, v, t: np.full_like(x, np.nan), t0)


def test_controlled_margin_negative_with_strong_damping():
    prm = P()  # chaotic regime to first order: margin > 0
    assert M.melnikov_margin(prm) > 0
    c = 0.5  # linear velocity feedback strong enough to separate the manifolds
    assert M.melnikov_margin(prm, lambda x, v, t: -c * v) == pytest.approx(M.melnikov_margin(prm) - c * M.melnikov_i2(prm.replace(p=1.0)), rel=1e-9)
    assert M.melnikov_margin(prm, lambda x, v, t: -c * v) < 0


# ------------------------------------------------------------------ scales
def test_melnikov_scales():
    prm = P()
    s = M.melnikov_scales(prm)
    assert s.mu_c == M.critical_amplitude(prm)
    assert s.mu_ratio == pytest.approx(prm.mu / s.mu_c)
    assert s.x_max == pytest.approx(prm.x_max, rel=1e-15)
    assert s.separatrix_energy == 0.0
    assert s.well_bottom == pytest.approx(prm.well_bottom, rel=1e-15)
    assert s.well_energy == pytest.approx(float(prm.potential(prm.well_bottom)), rel=1e-13)
    assert float(prm.potential(s.x_max)) == pytest.approx(0.0, abs=1e-15)
    assert s.margin == pytest.approx(M.melnikov_margin(prm), rel=1e-14)
    s0 = M.melnikov_scales(prm.replace(alpha=0.0))
    assert s0.mu_c == 0.0 and s0.mu_ratio == math.inf
    assert M.melnikov_scales(prm.replace(alpha=0.0, mu=0.0)).mu_ratio == 0.0
    assert M.melnikov_scales(prm.replace(mu=0.0)).mu_ratio == 0.0


# ------------------------------------------------------------------ issue 13: edges and bad input
@pytest.mark.parametrize("fn", [M.critical_amplitude, M.log_critical_amplitude, M.melnikov_scales,
                                M.melnikov_i2, M.log_melnikov_i2, M.melnikov_i1, M.log_abs_melnikov_i1,
                                M.homoclinic_excursion, M.separatrix_energy, M.melnikov_margin,
                                M.orbit_quadrature, M.critical_amplitude_closed_form])
def test_params_none_is_a_clear_type_error(fn):
    with pytest.raises(TypeError, match=r"params=None: .* needs an OscillatorParams"):
        fn(None)


def test_params_none_in_functions_with_more_arguments():
    with pytest.raises(TypeError, match="params=None"):
        M.melnikov_function(None, 0.0)
    with pytest.raises(TypeError, match="params=None"):
        M.homoclinic_orbit(None, [0.0])
    with pytest.raises(TypeError, match="params=None"):
        M.controlled_melnikov(None, None, [0.0])
    with pytest.raises(TypeError, match="params=None"):
        M.melnikov_zeros(None)


@pytest.mark.parametrize("t0", [math.nan, math.inf, [0.0, math.nan]])
def test_melnikov_function_refuses_non_finite_t0(t0):
    with pytest.raises(ValueError, match="t0=.*needs finite t0"):
        M.melnikov_function(OscillatorParams(), t0)


@pytest.mark.parametrize("q", [2.000001, 2.00001, 2.0001, 2.001, 2.01])
@pytest.mark.parametrize("delta", [-2.0, -3.0, -1.0])
def test_q_close_to_two_never_raises_overflow_nor_nan(q, delta):
    # issue 13: OverflowError in the derived lengths for q in (2, 2.01]
    P = OscillatorParams(q=q, delta=delta)
    sc = M.melnikov_scales(P)
    for name, val in vars(sc).items():
        assert not math.isnan(val), name
    # x_max = (-delta/2)^(1/(q-2)) with gamma = q: 1 for delta = -2; huge / tiny otherwise
    expected_log = math.log(-delta / 2.0) / (q - 2.0)
    assert math.isclose(P.log_x_max, expected_log, rel_tol=1e-9, abs_tol=1e-9)
    if abs(expected_log) < 700:
        assert math.isclose(sc.x_max, math.exp(expected_log), rel_tol=1e-6)
    else:
        assert sc.x_max == (math.inf if expected_log > 0 else 0.0)
    mu_c = M.critical_amplitude(P)
    assert mu_c > 0 and not math.isnan(mu_c)
    assert not math.isnan(M.melnikov_margin(P))
    assert not np.any(np.isnan(M.melnikov_function(P, np.linspace(0, 6, 5), branch=None)))


def test_mu_c_is_plus_inf_only_where_it_truly_overflows():
    # |I1| ~ exp(-pi*k/2), k = omega*nu/sqrt(-delta): at omega = 1e4 ln mu_c is ~ 1.1e4
    P = OscillatorParams(omega=1e4)
    ln_mu = M.log_critical_amplitude(P)
    assert 700 < ln_mu < math.inf
    assert M.critical_amplitude(P) == math.inf
    assert M.melnikov_scales(P).mu_ratio == 0.0


def test_alpha_zero_gives_mu_c_zero_for_every_omega():
    P = OscillatorParams(alpha=0.0)
    assert M.critical_amplitude(P) == 0.0
    np.testing.assert_array_equal(M.critical_amplitude(P, omega=np.array([0.5, 1e4])), [0.0, 0.0])


def test_huge_damping_exponent_gives_no_nan():
    # p = 1e200: lgamma's inf - inf in B((p+2)/2, (p+1)nu/2) fell back to NaN before
    P = OscillatorParams(p=1e200)
    assert not math.isnan(M.log_melnikov_i2(P))
    assert not math.isnan(M.critical_amplitude(P))
