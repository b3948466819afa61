"""Periodic orbits of the stroboscopic map against independent references."""

import math

import numpy as np
import pytest
from scipy.integrate import simpson, solve_ivp
from scipy.linalg import expm

from agents.lqr import periodic_lqr
from analysis.periodic_orbits import (find_periodic_orbits, orbit_linearization, period_map,
                                      period_map_jacobian)
from dwo_env import OscillatorParams
from dwo_env.dynamics import double_well_rhs_numpy

LINEAR = OscillatorParams(alpha=0.2, p=1.0, q=3.0, delta=1.0, gamma=0.0, mu=0.3, omega=1.3)


@pytest.fixture(scope="module")
def paper_orbits():
    return find_periodic_orbits(OscillatorParams(), 2, grid=6)


def test_linear_oscillator_periodic_response_in_closed_form():
    """x'' + alpha x' + delta x = mu cos(omega t): x = A cos + B sin, one stable period-1 orbit."""
    P = LINEAR
    orbits = find_periodic_orbits(P, 2, steps_per_period=800, grid=4, n_starts=2)
    assert len(orbits) == 1
    o = orbits[0]
    w, a, d, mu = P.omega, P.alpha, P.delta, P.mu
    den = (d - w * w) ** 2 + (a * w) ** 2
    A, B = mu * (d - w * w) / den, mu * a * w / den
    np.testing.assert_allclose(o.points[0], [A, B * w], atol=1e-9)
    # multipliers: eigenvalues of exp(M T), M = [[0, 1], [-delta, -alpha]]
    ref = np.linalg.eigvals(expm(np.array([[0.0, 1.0], [-d, -a]]) * P.period))
    np.testing.assert_allclose(np.sort_complex(o.multipliers), np.sort_complex(ref), atol=1e-9)
    assert o.stable and o.period == 1 and o.partner == 0  # symmetric: H(orbit) = orbit


@pytest.mark.parametrize("params", [
    OscillatorParams(alpha=0.1, p=1.0, q=4.0, delta=-1.0, gamma=1.0, mu=0.3, omega=1.2),
    OscillatorParams(alpha=0.15, p=2.0, q=3.0, delta=-2.0, gamma=3.0, mu=0.4, omega=1.1),
])
def test_determinant_identity_and_variational_vs_fd(params):
    """det dS^k/dz = exp(-int div) (for p = 1: exp(-alpha k T)); the variational Jacobian equals
    central differences; the FD and variational Newton find the same orbits."""
    orbits = find_periodic_orbits(params, 2, grid=5, n_starts=4)
    assert orbits
    for o in orbits:
        img, J = period_map_jacobian(params, o.points[:1], o.period, method="variational")
        _, Jfd = period_map_jacobian(params, o.points[:1], o.period, method="fd")
        np.testing.assert_allclose(J[0], Jfd[0], rtol=1e-5, atol=1e-6 * np.abs(J[0]).max())
        np.testing.assert_allclose(img[0], o.points[0], atol=1e-9)
        if params.p == 1.0:
            det = np.linalg.det(J[0])
            assert det == pytest.approx(math.exp(-params.alpha * o.period * params.period), rel=1e-6)
        else:
            # p = 2: div = -2 alpha |v|, integrated along the continuous orbit; |v| has a kink
            # at v = 0, which limits both RK4's tangent map and the quadrature to 2nd order
            # (h = T/200 ~ 0.03, h^2 ~ 1e-3)
            t, x, v = o.trajectory()
            div = -2.0 * params.alpha * np.abs(v)
            expected = math.exp(simpson(div, x=t))
            assert np.linalg.det(J[0]) == pytest.approx(expected, rel=1e-3)
    # the FD-Newton started near each orbit converges back to it
    from analysis.periodic_orbits import _newton

    for o in orbits:
        z, res, _ = _newton(params, o.points[:1] + 1e-4, o.period, 0.0, 200, "fd", 1e-6, 1e-10,
                            40, np.array([2.5, 2.5]))
        assert res[0] < 1e-10
        np.testing.assert_allclose(z[0], o.points[0], atol=1e-8)


def test_paper_case_catalogue(paper_orbits):
    """At mu = 0.24 (the paper's chaotic case): period-1 flip saddles with multipliers about
    (-3.04, -0.16) (measured outside the project), a stable cross-well period-1 orbit, saddles
    of period 2; each orbit a true fixed point of S^k in orbit order, no orbit listed twice."""
    P = OscillatorParams()
    ones = [o for o in paper_orbits if o.period == 1]
    flips = [o for o in ones if o.kind == "flip saddle"]
    assert len(flips) == 2
    for o in flips:
        np.testing.assert_allclose(o.multipliers.real, [-3.04, -0.16], atol=0.01)
    assert {o.wells for o in flips} == {"left", "right"}
    assert flips[0].partner == paper_orbits.index(flips[1])  # mirror images of each other
    stable = [o for o in ones if o.stable]
    assert len(stable) == 1 and stable[0].wells == "cross"
    assert any(o.period == 2 and not o.stable for o in paper_orbits)
    all_pts = []
    for o in paper_orbits:
        nxt = period_map(P, o.points, 1)
        np.testing.assert_allclose(nxt, np.roll(o.points, -1, axis=0), atol=1e-8)
        assert (np.abs(o.multipliers) > 1).any() != o.stable
        all_pts.append(o.points)
    pts = np.concatenate(all_pts)
    d = np.linalg.norm(pts[:, None] - pts[None], axis=-1) + np.eye(len(pts))
    assert d.min() > 1e-6  # cyclic shifts merged, no duplicates


def test_orbit_reintegrated_with_tighter_step_and_dop853(paper_orbits):
    """The flip saddle at 200 steps/period moves by the RK4 error only at 800 steps/period, and
    solve_ivp (DOP853, rtol 1e-12) started on the 800-step orbit returns to it after T."""
    P = OscillatorParams()
    o = next(o for o in paper_orbits if o.kind == "flip saddle")
    fine = find_periodic_orbits(P, 1, steps_per_period=800, grid=6)
    f = min(fine, key=lambda q: np.linalg.norm(q.points[0] - o.points[0]))
    assert np.linalg.norm(f.points[0] - o.points[0]) < 1e-3
    sol = solve_ivp(lambda t, y: double_well_rhs_numpy(t, y, P), (0.0, P.period),
                    f.points[0], method="DOP853", rtol=1e-12, atol=1e-13)
    # the orbit's error e moves the return by (J - I) e, |J - I| ~ 4
    assert np.linalg.norm(sol.y[:, -1] - f.points[0]) < 1e-4
    np.testing.assert_allclose(f.multipliers.real, o.multipliers.real, rtol=2e-2)


def test_stable_orbit_attracts_and_unstable_repels(paper_orbits):
    P = OscillatorParams()
    st = next(o for o in paper_orbits if o.stable)
    z = period_map(P, st.points[0] + [1e-3, -1e-3], 60)
    assert np.linalg.norm(z - st.points[0]) < 1e-6
    fl = next(o for o in paper_orbits if o.kind == "flip saddle")
    z = period_map(P, fl.points[0] + [1e-8, 0.0], 8)
    assert np.linalg.norm(z - fl.points[0]) > 1e-6


def test_orbit_linearization_and_lqr(paper_orbits):
    """The interval maps compose to the period map's Jacobian; the periodic LQR stabilises."""
    o = next(o for o in paper_orbits if o.kind == "flip saddle")
    ref, A, B = orbit_linearization(o, 20)
    assert ref.shape == (20, 2) and A.shape == (20, 2, 2) and B.shape == (20, 2)
    np.testing.assert_allclose(ref[0], o.points[0])
    M = np.eye(2)
    for a in A:
        M = a @ M
    np.testing.assert_allclose(M, o.jacobian, rtol=1e-4, atol=1e-5)
    for R in (1.0, 1e3):
        K = periodic_lqr(A, B, 1.0, R)
        Mc = np.eye(2)
        for a, b, k in zip(A, B, K):
            Mc = (a - np.outer(b, k)) @ Mc
        assert np.abs(np.linalg.eigvals(Mc)).max() < 1.0


def test_input_checks():
    with pytest.raises(ValueError, match="max_period"):
        find_periodic_orbits(OscillatorParams(), 0)
    with pytest.raises(TypeError, match="params"):
        find_periodic_orbits(None, 1)
    with pytest.raises(ValueError, match="variational"):
        period_map_jacobian(OscillatorParams(), [[0.1, 0.1]], method="variational")
    with pytest.raises(ValueError, match="R="):
        periodic_lqr(np.eye(2)[None], np.ones((1, 2)), 1.0, 0.0)
