"""RK4 kernels against scipy DOP853, convergence orders, invariants and the batched kernel."""

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from dwo_env import OscillatorParams, simulate
from dwo_env import dynamics as d


def _ref(P, x0, v0, T):
    sol = solve_ivp(lambda t, y: d.double_well_rhs_numpy(t, y, P), (0.0, T), [x0, v0],
                    method="DOP853", rtol=1e-12, atol=1e-12)
    return sol.y[:, -1]


def test_simulate_shapes_and_ends():
    t, x, v = simulate(OscillatorParams(), 0.45, 0.1, t_end=5.0, dt=0.01)
    assert t.shape == x.shape == v.shape == (501,)
    assert t[0] == 0.0 and t[-1] == 5.0
    assert x[0] == 0.45 and v[0] == 0.1
    assert x.dtype == np.float64


def test_simulate_t0_shifts_forcing():
    # smooth field (p = 1): RK4 at dt = 0.01 is accurate to ~1e-9 over two time units
    P = OscillatorParams(mu=0.3, p=1.0, q=4.0)
    t, x, v = simulate(P, 0.2, 0.0, t_end=3.0, dt=0.01, t0=1.0)
    assert t[0] == 1.0 and t[-1] == 3.0
    # the forcing is mu*cos(omega*t) at the absolute time t: the same as the reference solution
    # of the ODE started at t = 1 ...
    A = d.physics_record(P)
    sol = solve_ivp(lambda tt, y: d.double_well_rhs_numpy(tt, y, P), (1.0, 3.0), [0.2, 0.0],
                    method="DOP853", rtol=1e-12, atol=1e-12)
    assert abs(x[-1] - sol.y[0, -1]) < 1e-8 and abs(v[-1] - sol.y[1, -1]) < 1e-8
    # ... and bitwise the RK4 steps taken from t = 1 + k*dt
    xs, vs = 0.2, 0.0
    for k in range(200):
        xs, vs = d.rk4_step(1.0 + k * 0.01, xs, vs, 0.0, 0.01, A)
    assert (xs, vs) == (x[-1], v[-1])
    # while starting at t = 0 (another forcing phase) gives another trajectory
    _, x2, _ = simulate(P, 0.2, 0.0, t_end=2.0, dt=0.01)
    assert abs(x[-1] - x2[-1]) > 1e-3


@pytest.mark.parametrize("kw,match", [({"dt": 0.0}, "dt"), ({"dt": -0.1}, "dt"), ({"t_end": -1.0}, "t_end"),
                                      ({"dt": 0.3}, "integer"), ({"x0": np.nan}, "x0")])
def test_simulate_bad_input(kw, match):
    args = dict(x0=0.1, v0=0.0, t_end=1.0, dt=0.01)
    args.update(kw)
    with pytest.raises(ValueError, match=match):
        simulate(OscillatorParams(), **args)


@pytest.mark.parametrize("p,q,mu", [(1.0, 4.0, 0.3), (2.0, 4.0, 0.2), (1.0, 3.0, 0.1)])
def test_rk4_matches_dop853_smooth(p, q, mu):
    P = OscillatorParams(p=p, q=q, mu=mu)
    T = 10.0
    _, x, v = simulate(P, 0.45, 0.1, T, 0.005)
    ref = _ref(P, 0.45, 0.1, T)
    # RK4 global error at dt = 0.005 over t = 10: ~C dt^4 with C = O(10)
    assert abs(x[-1] - ref[0]) < 1e-8 and abs(v[-1] - ref[1]) < 1e-8


def _observed_order(P, T=10.0):
    dts = T / np.array([500, 1000, 2000, 4000, 8000])
    _, xr, vr = simulate(P, 0.45, 0.1, T, T / 128000)
    errs = []
    for dt in dts:
        _, x, v = simulate(P, 0.45, 0.1, T, dt)
        errs.append(max(abs(x[-1] - xr[-1]), abs(v[-1] - vr[-1])))
    return np.polyfit(np.log(dts), np.log(errs), 1)[0]


def test_convergence_order_4_when_smooth():
    P = OscillatorParams(p=1.0, q=4.0, mu=0.05)
    # against DOP853 too, not only self-convergence
    T = 10.0
    ref = _ref(P, 0.45, 0.1, T)
    errs = [abs(simulate(P, 0.45, 0.1, T, dt)[1][-1] - ref[0]) for dt in (0.02, 0.01, 0.005)]  # asymptotic range
    orders = np.log2(np.array(errs[:-1]) / np.array(errs[1:]))
    assert np.all((orders > 3.6) & (orders < 4.4)), orders
    assert 3.8 < _observed_order(P) < 4.2


@pytest.mark.parametrize("p", [0.25, 0.5, 0.75])
def test_convergence_order_about_1_plus_p_when_damping_not_smooth(p):
    # sgn(v)|v|^p is only Hoelder-continuous at v = 0: RK4 drops to about order 1 + p.
    order = _observed_order(OscillatorParams(p=p, q=4.0, mu=0.05))
    assert abs(order - (1 + p)) < 0.5, order
    assert order < 2.5


def test_energy_conserved_undamped_unforced():
    P = OscillatorParams(alpha=0.0, mu=0.0)
    _, x, v = simulate(P, 0.45, 0.1, 100.0, 0.005)
    H = P.energy(x, v)
    assert np.max(np.abs(H - H[0])) < 1e-9


def test_energy_decays_with_damping_unforced():
    P = OscillatorParams(mu=0.0)
    _, x, v = simulate(P, 0.45, 0.1, 50.0, 0.01)
    H = P.energy(x, v)
    assert np.all(np.diff(H) <= 1e-12)
    assert H[-1] < H[0] - 0.01


@pytest.mark.parametrize("q,gamma,delta", [(2.5, 2.5, -2.0), (4.0, 1.0, -1.0), (3.0, 2.0, -0.5)])
def test_homoclinic_excursion_reaches_x_max(q, gamma, delta):
    P = OscillatorParams(alpha=0.0, mu=0.0, q=q, gamma=gamma, delta=delta)
    eps = 1e-7
    x0, v0 = eps, eps * np.sqrt(-delta)  # on the unstable manifold of the saddle
    _, x, _ = simulate(P, x0, v0, 40.0 / np.sqrt(-delta), 0.001 / np.sqrt(-delta))
    x_max = (-delta * q / (2 * gamma)) ** (1 / (q - 2))
    assert P.x_max == pytest.approx(x_max)
    assert x.max() == pytest.approx(x_max, rel=1e-6)


def test_dry_friction_p0_is_finite_and_stops():
    # Coulomb friction alpha*sgn(v) stops the motion in finite time, at a point where the
    # static friction alpha holds the restoring force. With sgn(0) = 0 fixed-step RK4 then
    # chatters about v = 0 at the scale alpha*dt instead of sticking exactly.
    P = OscillatorParams(p=0.0, alpha=0.5, mu=0.0)
    dt = 0.001
    t, x, v = simulate(P, 1.2, 0.0, 30.0, dt)
    assert np.isfinite(x).all() and np.isfinite(v).all()
    assert np.abs(v[t < 5]).max() > 0.2  # it moves first (peak |v| 0.27)
    rest = t > 5.0
    assert np.abs(v[rest]).max() < 2 * P.alpha * dt  # then it has stopped ...
    assert np.ptp(x[rest]) < 5e-3  # ... in one place
    x_rest = x[-1]
    restoring = P.delta * x_rest + P.gamma * np.copysign(abs(x_rest) ** (P.q - 1), x_rest)
    assert abs(restoring) < P.alpha  # inside the stick band
    assert abs(x_rest - P.well_bottom) > 1e-2  # not at the well bottom: friction holds it


def test_no_nan_for_fractional_damping_at_rest():
    P = OscillatorParams(p=0.3, mu=0.0)
    x, v = d.rk4_step(0.0, P.well_bottom, 0.0, 0.0, 0.01, d.physics_record(P))
    assert np.isfinite(x) and np.isfinite(v)


@pytest.mark.parametrize("p,q", [(0.5, 2.5), (1.0, 4.0), (2.0, 3.0), (0.37, 2.8), (0.0, 4.0), (1.0, 2.0)])
def test_power_modes_match_generic_pow(p, q):
    par = OscillatorParams(p=p, q=q)
    P = d.physics_record(par)
    generic = P.copy()
    generic["p_mode"] = generic["q_mode"] = 0  # the general pow for both powers
    rng = np.random.default_rng(0)
    for x, v in rng.normal(size=(50, 2)):
        fast = d.double_well_rhs(0.3, x, v, 0.01, P)
        slow = d.double_well_rhs(0.3, x, v, 0.01, generic) if p > 0 else fast
        ref = d.double_well_rhs_numpy(0.3, np.array([x, v]), par, u=0.01)
        np.testing.assert_allclose(fast, ref, rtol=1e-14, atol=1e-15)
        np.testing.assert_allclose(slow, ref, rtol=1e-14, atol=1e-15)


# every specialised (SIMD) power-mode pair: p in {0.5, 1, 2} x q in {2.5, 3, 4}, and (1, 2);
# then the generic pow kernel (p = 0.37, q = 2.8)
@pytest.mark.parametrize("p,q", [(p, q) for p in (0.5, 1.0, 2.0) for q in (2.5, 3.0, 4.0)]
                         + [(1.0, 2.0), (0.37, 2.8)])
def test_batched_kernel_matches_scalar_bitwise(p, q):
    par = OscillatorParams(p=p, q=q)
    P = d.physics_record(par)
    pm, qm = int(P["p_mode"][0]), int(P["q_mode"][0])
    w = par.omega
    rng = np.random.default_rng(1)
    N = 37
    x = rng.normal(size=N)
    v = rng.normal(size=N)
    t = rng.uniform(0, 10, size=N)
    u = rng.uniform(-0.1, 0.1, size=N)
    c, s = np.cos(w * t), np.sin(w * t)
    xb, vb, cb, sb = x.copy(), v.copy(), c.copy(), s.copy()
    h = 0.02
    d.rk4_batch(xb, vb, cb, sb, u, h, 7, P)
    ch, sh = np.cos(0.5 * w * h), np.sin(0.5 * w * h)
    ph = d.Physics(*(getattr(par, f) for f in d.Physics._fields))  # the record as a tuple
    for i in range(N):
        xi, vi = x[i], v[i]
        ci, si = c[i], s[i]
        for _ in range(7):
            xi, vi, ci, si = d.rk4(xi, vi, ci, si, u[i], h, ch, sh, ph, pm, qm)
        assert xi == xb[i] and vi == vb[i] and ci == cb[i] and si == sb[i]


def test_rk4_step_agrees_with_integrate():
    P = OscillatorParams()
    A = d.physics_record(P)
    _, x, v = simulate(P, 0.45, 0.1, 0.05, 0.01)
    xs, vs = 0.45, 0.1
    for k in range(5):
        xs, vs = d.rk4_step(k * 0.01, xs, vs, 0.0, 0.01, A)
    assert xs == pytest.approx(x[-1], abs=1e-15) and vs == pytest.approx(v[-1], abs=1e-15)


def test_shared_kernels_are_typed_once_not_per_mode_pair():
    """The helpers every kernel calls (``advance``, ``core.finish``) get the power modes as
    run-time ints, not numba ``Literal`` types: a literal signature compiles them again for every
    mode pair (6-8 s each), which once cost the test suite minutes. The kernels are built here
    without the disk cache, so their calls are typed in this process whatever the cache holds."""
    from numba import njit
    from numba.core import types

    from dwo_env import DoubleWellEnv, core

    env = DoubleWellEnv()
    env.reset(seed=0)
    sig = tuple(core._typeof(a) for a in env.unwrapped._kernel_args)
    x = np.full(3, 0.2)
    for pm, qm in ((2, 4), (3, 6)):
        njit(d._make_batch(pm, qm))(x, np.zeros(3), np.ones(3), np.zeros(3), np.zeros(3), 0.01, 2,
                                    d.physics_record(OscillatorParams()))
        njit(core._make_closed_loop(pm, qm, False)).compile(sig)
    for fn in (d.advance, core.finish):
        assert fn.signatures, fn.__name__
        literal = [s for s in fn.signatures if any(isinstance(a, types.Literal) for a in s)]
        assert not literal, (fn.__name__, literal)
