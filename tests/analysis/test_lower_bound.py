"""The certified box-graph lower bound (analysis._lower_bound): closed-form minimum times, the
enclosure assumption by dense sampling, soundness against concrete controls on the real system,
the monotonicity that holds exactly, and argument checks; the same for the adaptive subdivision
(adaptive_lower_bound, lower_bound(refine_at=...)). Coarse grids: seconds each."""

from __future__ import annotations

import math

import numpy as np
import pytest

from dwo_env import dynamics
from dwo_env.params import OscillatorParams
from analysis._lower_bound import EDGE_EPS, adaptive_lower_bound, graph_lower_bound, slice_enclosures
from analysis.optimal_control import Well, energy_floor, lower_bound

DOUBLE_INTEGRATOR = dict(alpha=0.0, delta=0.0, gamma=0.0, mu=0.0)


def half_plane(X):
    """Boxes meeting ``x >= X`` (exact: a box meets it iff its right edge is >= X)."""
    def target(xlo, xhi, vlo, vhi, k):
        return np.broadcast_to(xhi >= X, np.broadcast_shapes(xhi.shape, vlo.shape))
    return target


def right_well(P):
    """Boxes meeting the right well ``{x > 0, H < 0}``: ``Well(+1).box_mask`` (exact minimum of
    H over the box's part x >= 0), in `graph_lower_bound`'s signature."""
    return lambda xlo, xhi, vlo, vhi, k: Well(+1).box_mask(P, xlo, xhi, vlo, vhi)


def env_map(P, x, v, k, u, M=20, substeps=10):
    """One control interval of the env's map from slice(s) k (arrays, new copies)."""
    A = dynamics.physics_record(P)
    dt = P.period / M
    x, v = np.array(x, dtype=float), np.array(v, dtype=float)
    t = np.asarray(k) * dt
    c = np.broadcast_to(np.cos(P.omega * t), x.shape).astype(float)
    s = np.broadcast_to(np.sin(P.omega * t), x.shape).astype(float)
    dynamics.rk4_batch(x, v, c, s, np.broadcast_to(u, x.shape).astype(float), dt / substeps,
                       substeps, A)
    return x, v


# ------------------------------------------------------------------ double integrator x'' = u
def test_double_integrator_params_accepted_and_map_exact():
    P = OscillatorParams(**DOUBLE_INTEGRATOR)
    assert (P.alpha, P.delta, P.gamma, P.mu) == (0.0, 0.0, 0.0, 0.0)
    rng = np.random.default_rng(1)
    x, v, u = rng.uniform(-2, 2, 50), rng.uniform(-2, 2, 50), rng.uniform(-1, 1, 50)
    dt = P.period / 20
    x1, v1 = env_map(P, x, v, 0, u)
    # RK4 is exact for x'' = const: the env's map is the flow
    np.testing.assert_allclose(x1, x + v * dt + 0.5 * u * dt * dt, rtol=0, atol=1e-13)
    np.testing.assert_allclose(v1, v + u * dt, rtol=0, atol=1e-13)


def exact_steps(x0, v0, X, u_max, dt):
    """Minimum control steps to x >= X for x'' = u, |u| <= u_max (full thrust; x - X is a
    quadratic in t with one positive root, so x >= X exactly from t* on)."""
    t = (-v0 + np.sqrt(v0 ** 2 + 2 * u_max * (X - x0))) / u_max
    return np.ceil(t / dt - 1e-12)


def derived_floor(B, i, j, X, u_max, H):
    """A lower bound on the graph distance from box (i, j), derived from the construction.

    Along any graph path the box's upper corner (Xu, Vu) cannot grow faster than the enclosure's
    top (exact map, measured L = 1, dt, dt^2/2 / 0, 1, dt) plus one box width (the box above
    the enclosure's top may be entered), and the lower corner no faster downwards. The path ends
    at a target box (right edge >= X) or at a box whose enclosure leaves the domain (+1 step).
    The u margin is the Lipschitz one; the chord margin is ~0 here (the map is affine in u), a
    smaller enclosure, so the floor holds for both.
    """
    dt, S, C, sf = B.dt, B.state_samples, B.control_samples, B.safety
    x_lo, x_hi, v_lo, v_hi = B.domain
    wx, wv = np.diff(B.x_edges)[0], np.diff(B.v_edges)[0]
    hx, hv, hu = wx / (2 * S), wv / (2 * S), u_max / (C - 1)
    tol = 1e-7
    gx = (sf - 1) * (hx + dt * hv) + sf * 0.5 * dt * dt * hu + tol
    gv = (sf - 1) * hv + sf * dt * hu + tol
    Xu, Vu = B.x_edges[i + 1], B.v_edges[j + 1]
    Xl, Vl = B.x_edges[i], B.v_edges[j]
    for n in range(H + 1):
        if Xu + EDGE_EPS * wx + tol >= X:
            return n
        top_x = Xu + Vu * dt + 0.5 * u_max * dt * dt + gx
        top_v = Vu + u_max * dt + gv
        bot_x = Xl + Vl * dt - 0.5 * u_max * dt * dt - gx
        bot_v = Vl - u_max * dt - gv
        if top_x > x_hi or top_v > v_hi or bot_x < x_lo or bot_v < v_lo:
            return n + 1
        Xu, Vu = top_x + wx * (1 + EDGE_EPS), top_v + wv * (1 + EDGE_EPS)
        Xl, Vl = bot_x - wx * (1 + EDGE_EPS), bot_v - wv * (1 + EDGE_EPS)
    return H + 1


@pytest.fixture(scope="module", params=["lipschitz", "chord"])
def integrator_tables(request):
    P = OscillatorParams(**DOUBLE_INTEGRATOR)
    return {n: graph_lower_bound(P, 1.0, half_plane(1.0), domain=(-6.0, 2.0, -4.0, 4.0),
                                 boxes=(n, n), horizon_steps=30, control_margin=request.param)
            for n in (25, 50, 100)}


def test_double_integrator_sandwich(integrator_tables):
    """derived floor (box slack) <= bound <= ceil(t*/dt) on sampled starts, every resolution."""
    rng = np.random.default_rng(2)
    x0, v0 = rng.uniform(-1.0, 0.8, 300), rng.uniform(-0.5, 0.5, 300)
    for n, B in integrator_tables.items():
        exact = exact_steps(x0, v0, 1.0, 1.0, B.dt)
        b = B.steps_at(x0, v0, 0)
        assert np.all(b <= exact), (n, np.max(b - exact))
        i, j = B._box(x0, v0)[1:]
        floor = np.array([derived_floor(B, a, c, 1.0, 1.0, B.horizon_steps) for a, c in zip(i, j)])
        assert np.all(b >= floor), (n, np.min(b - floor))
        # all slices agree for the autonomous system: the bound depends on the box only
        assert np.all(B.steps == B.steps[0])


def test_double_integrator_ratio_tends_to_one(integrator_tables):
    """The bound/exact ratio grows as the boxes halve, and the fine grid is not trivial."""
    rng = np.random.default_rng(3)
    x0, v0 = rng.uniform(-1.0, 0.5, 300), rng.uniform(-0.5, 0.5, 300)
    ratios = []
    for n, B in integrator_tables.items():
        exact = exact_steps(x0, v0, 1.0, 1.0, B.dt)
        ratios.append(np.mean(B.steps_at(x0, v0, 0) / exact))
    assert ratios[0] < ratios[1] < ratios[2] <= 1.0, ratios
    assert ratios[2] > 0.6, ratios
    if B.control_margin == "chord":   # x'' = u is affine in u: the chord margin is ~0
        assert B.lipschitz[0, 3] < 1e-9 and B.lipschitz[1, 3] < 1e-9


# ------------------------------------------------------------------ harmonic oscillator x'' + x = u
def test_harmonic_oscillator_bounded_force():
    """x'' + x = u, |u| <= u_max, target x >= X. For n*dt <= pi the response kernel sin(t - s) is
    >= 0, so u = +u_max on every interval maximises x_n: the minimum is the first n with
    (x0 - u_max) cos(n dt) + v0 sin(n dt) + u_max >= X (where that n has n dt <= pi)."""
    P = OscillatorParams(alpha=0.0, delta=1.0, gamma=0.0, mu=0.0)
    u_max, X = 0.5, 0.5
    B = graph_lower_bound(P, u_max, half_plane(X), domain=(-2.0, 2.0, -2.0, 2.0), boxes=(80, 80),
                          horizon_steps=12)
    rng = np.random.default_rng(4)
    x0, v0 = rng.uniform(-0.6, 0.3, 400), rng.uniform(-0.4, 0.4, 400)
    t = np.arange(0, 12) * B.dt
    xt = (x0[:, None] - u_max) * np.cos(t) + v0[:, None] * np.sin(t) + u_max
    hit = xt >= X
    n_star = np.where(hit.any(1), hit.argmax(1), 99)
    ok = (n_star < 99) & (n_star * B.dt <= math.pi)
    # RK4 differs from the flow by ~h^4: keep starts whose crossing is not within 1e-6 of X
    near = np.abs(xt - X).min(1) < 1e-6
    ok &= ~near
    assert ok.sum() > 200
    b = B.steps_at(x0[ok], v0[ok], 0)
    assert np.all(b <= n_star[ok])
    assert np.mean(b / n_star[ok]) > 0.5


# ------------------------------------------------------------------ the assumption, by dense sampling
@pytest.mark.parametrize("k, margin, S, C, u_max, n", [
    (0, "lipschitz", 3, 3, 0.1, 41), (7, "lipschitz", 2, 2, 0.1, 41), (0, "chord", 3, 3, 0.1, 41),
    (7, "chord", 3, 3, 0.1, 41), (13, "chord", 2, 5, 0.1, 41), (3, "chord", 3, 3, 0.05, 41),
    (5, "chord", 3, 3, 0.05, 1616), (11, "chord", 3, 3, 0.1, 3232), (2, "chord", 3, 3, 0.02, 3232)])
def test_enclosures_hold_dense_images(k, margin, S, C, u_max, n):
    """Random states in boxes and random u: every image lies in its box's enclosure. The boxes:
    random ones, the band around v = 0 (where p = 0.5 damping makes the map Hoelder only), and
    those with the largest measured constants of the margin (steepest, most curved in u). The
    fine sizes are the adaptive quarters' (a 101 base at depth 4 and 5: 1616 and 3232 boxes
    across the domain), tested on a window of 61 x 61 such boxes around the left well's
    natural orbit at v = 0, where the adaptive bound refines."""
    P = OscillatorParams(mu=0.05)
    if n == 41:
        nx = nv = n
        dom = (-1.8, 1.8, -1.5, 1.5)
    else:
        nx = nv = 61
        wx, wv = 3.6 / n, 3.0 / n
        dom = (-0.9 - 30.5 * wx, -0.9 + 30.5 * wx, -30.5 * wv, 30.5 * wv)
    rect, outside, lip, box = slice_enclosures(P, u_max, k, domain=dom, boxes=(nx, nv), state_samples=S,
                                               control_samples=C, control_margin=margin)
    rng = np.random.default_rng(5 + k)
    col = 3 if margin == "chord" else 2
    worst = [np.argsort(lip[..., r, c], axis=None)[-60:] for r in (0, 1) for c in (0, 1, col)]
    flat = np.concatenate([rng.integers(0, nx * nv, 400), np.ravel_multi_index(
        (rng.integers(0, nx, 200), np.full(200, nv // 2)), (nx, nv))] + worst)
    i, j = np.unravel_index(flat, (nx, nv))
    nb, per = flat.size, 60
    wx, wv = (dom[1] - dom[0]) / nx, (dom[3] - dom[2]) / nv
    fx, fv = rng.random((nb, per)), rng.random((nb, per))
    fx[:, :4] = [0, 0, 1, 1]   # the box's corners
    fv[:, :4] = [0, 1, 0, 1]
    x = dom[0] + (i[:, None] + fx) * wx
    v = dom[2] + (j[:, None] + fv) * wv
    u = rng.uniform(-u_max, u_max, (nb, per))
    u[:, :2] = [-u_max, u_max]
    x1, v1 = env_map(P, x.ravel(), v.ravel(), k, u.ravel())
    x1, v1 = x1.reshape(nb, per), v1.reshape(nb, per)
    e = box[i, j]
    assert np.all(x1 >= e[:, 0:1]) and np.all(x1 <= e[:, 1:2])
    assert np.all(v1 >= e[:, 2:3]) and np.all(v1 <= e[:, 3:4])
    # the margin is not idle: some images lie outside the samples' bounding rectangle
    sx, sv, su = wx / S, wv / S, 2 * u_max / (C - 1)
    L = lip[i, j]
    gx = 2.0 * 0.5 * (L[:, 0, 0] * sx + L[:, 0, 1] * sv + L[:, 0, col] * su)
    gv = 2.0 * 0.5 * (L[:, 1, 0] * sx + L[:, 1, 1] * sv + L[:, 1, col] * su)
    assert np.any(x1 < (e[:, 0] + gx)[:, None]) and np.any(x1 > (e[:, 1] - gx)[:, None])
    assert np.any(v1 < (e[:, 2] + gv)[:, None]) and np.any(v1 > (e[:, 3] - gv)[:, None])


def test_lipschitz_band_at_v_zero_is_mild():
    """p = 0.5: the map is not Lipschitz where an RK4 stage velocity passes v = 0 (the quotient
    dv'/dv = 1 - h*alpha/(2 sqrt|v|) + ... dives to -inf, seen only at spacings below ~1e-8), but
    at box-sample spacings the measured quotients around v = 0 are no larger than elsewhere (the
    cusp compresses: they dip a few per cent), and the Hoelder part ~h*alpha*sqrt(s) is far below
    the margin (docstring; the dense test checks the enclosures there)."""
    P = OscillatorParams(mu=0.05)
    n = 101
    _, outside, lip, _ = slice_enclosures(P, 0.1, 0, domain=(-1.8, 1.8, -1.5, 1.5), boxes=(n, n))
    c = n // 2
    band = lip[20:81, c - 1:c + 2, 1, 1]
    away = lip[20:81, c + 10:c + 20, 1, 1]
    assert band.max() <= away.max()
    assert band.min() < 0.99 * away.min()   # the dip
    for spacing, steep in ((1e-3, False), (1e-9, True)):
        v = np.linspace(-30 * spacing, 30 * spacing, 61)
        _, v1 = env_map(P, np.full(61, -P.well_bottom), v, 0, 0.0)
        q = np.abs(np.diff(v1)) / np.diff(v)
        assert (q.max() > 5.0) == steep, (spacing, q.max())


# ------------------------------------------------------------------ soundness on the real system
def _pump_and_random_runs(P, u_max, M, H, n, rng, spread, near_share, k0):
    """``n`` trajectories of the env map over ``H`` control steps: a share ``near_share`` starts
    within ``spread`` of the left well's bottom under bang-bang energy control (pump u =
    u_max*sgn(v) for x < 0, brake u = -u_max*sgn(v) for x > 0), the others anywhere under that
    control, random levels or uniform random controls. Returns ``xs, vs`` (H + 1, n), the
    policy codes, ``reached`` (the right well entered) and ``first`` (the step of entry)."""
    m = int(n * near_share)
    x = np.concatenate([-P.well_bottom + rng.uniform(-spread, spread, m), rng.uniform(-1.5, 1.5, n - m)])
    v = np.concatenate([rng.uniform(-spread, spread, m), rng.uniform(-1.0, 1.0, n - m)])
    k0 = k0(n)
    policy = rng.integers(0, 3, n)   # 0: pump/brake, 1: random levels, 2: uniform random
    policy[:m] = 0
    xs, vs = np.empty((H + 1, n)), np.empty((H + 1, n))
    xs[0], vs[0] = x, v
    for t in range(H):
        u = np.where(policy == 0, u_max * np.sign(v) * np.sign(-x),
                     np.where(policy == 1, u_max * rng.integers(-1, 2, n), rng.uniform(-u_max, u_max, n)))
        x, v = env_map(P, x, v, (k0 + t) % M, u)
        xs[t + 1], vs[t + 1] = x, v
    inside = (xs > 0) & (P.energy(xs, vs) < 0)
    return xs, vs, k0, policy, inside.any(0), inside.argmax(0)


@pytest.mark.parametrize("margin", ["lipschitz", "chord"])
def test_bound_below_achieved_on_jump_task(margin):
    """mu = 0.05, u_max = 0.1, target the right well: along trajectories of bang-bang energy
    control (pump u = u_max*sgn(v) for x < 0, brake u = -u_max*sgn(v) for x > 0) and of random
    controls, every visited state's bound is <= the steps it still took to reach the target."""
    P = OscillatorParams(mu=0.05)
    u_max, M, H = 0.1, 20, 100
    B = graph_lower_bound(P, u_max, right_well(P), domain=(-1.8, 1.8, -1.5, 1.5), boxes=(61, 61),
                          horizon_steps=H, control_margin=margin)
    rng = np.random.default_rng(6)
    xs, vs, k0, policy, reached, first = _pump_and_random_runs(
        P, u_max, M, H, 3000, rng, 0.3, 1 / 3, lambda n: rng.integers(0, M, n))
    assert reached.sum() > 500 and (reached & (policy == 0) & (first > 20)).sum() > 300
    checked = 0
    for t in range(H):
        m = reached & (first >= t)
        b = B.steps_at(xs[t, m], vs[t, m], (k0[m] + t) % M)
        assert np.all(b <= first[m] - t), np.max(b - (first[m] - t))
        checked += m.sum()
    assert checked > 5000
    # not trivial: the left well's bottom is several steps away
    assert B.steps_at(-P.well_bottom, 0.0, 0) >= 4


# ------------------------------------------------------------------ monotonicity that holds exactly
def test_monotone_in_safety_and_target():
    """A larger safety factor gives a superset of edges (same samples and L, larger margins) and a
    larger target set a superset of target boxes: both can only lower the bound, exactly."""
    P = OscillatorParams(mu=0.05)
    kw = dict(domain=(-1.8, 1.8, -1.5, 1.5), boxes=(41, 41), horizon_steps=40)
    b1 = graph_lower_bound(P, 0.1, right_well(P), safety=1.0, **kw).steps
    b2 = graph_lower_bound(P, 0.1, right_well(P), safety=3.0, **kw).steps
    assert np.all(b2 <= b1) and np.any(b2 < b1)
    bigger = lambda xlo, xhi, vlo, vhi, k: right_well(P)(xlo, xhi, vlo, vhi, k) | (xhi > 0.5)
    b3 = graph_lower_bound(P, 0.1, bigger, safety=3.0, **kw).steps
    assert np.all(b3 <= b2) and np.any(b3 < b2)


def _edges_nest(small, big, outside_small, outside_big, to_big=lambda r: r):
    """Every enclosure of ``small`` (index rectangles, mapped by ``to_big``) lies in the
    corresponding one of ``big``, and leaving the domain in ``small`` implies it in ``big``."""
    r = to_big(small)
    inside = (r[..., 0] >= big[..., 0]) & (r[..., 1] <= big[..., 1]) & \
             (r[..., 2] >= big[..., 2]) & (r[..., 3] <= big[..., 3])
    return bool(np.all((inside | outside_big) & (~outside_small | outside_big)))


@pytest.mark.parametrize("margin", ["lipschitz", "chord"])
def test_monotone_in_u_max_and_nested_refinement(margin):
    """For exact image enclosures both hold as theorems: a larger control range has a larger image
    (more edges: never a larger bound); a box of a nested refinement (nx -> 2 nx, each box halved)
    has an image inside its parent's, so every fine path projects onto a coarse path (the bound
    never decreases). The sampled enclosures carry that over only where they nest the same way
    (not guaranteed: the margins differ), so the test checks that premise on every node first,
    then the conclusion."""
    P = OscillatorParams(mu=0.05)
    dom, n, H, M = (-1.8, 1.8, -1.5, 1.5), 30, 60, 20
    kw = dict(domain=dom, control_margin=margin)
    for k in range(M):
        rs, os_, _, _ = slice_enclosures(P, 0.05, k, boxes=(n, n), **kw)
        rb, ob, _, _ = slice_enclosures(P, 0.1, k, boxes=(n, n), **kw)
        assert _edges_nest(rs, rb, os_, ob), k
        rf, of, _, _ = slice_enclosures(P, 0.1, k, boxes=(2 * n, 2 * n), **kw)
        ok = True
        for a in (0, 1):
            for b in (0, 1):   # the four children of each coarse box
                ok &= _edges_nest(rf[a::2, b::2], rb, of[a::2, b::2], ob, to_big=lambda r: r // 2)
        assert ok, k
    d_small = graph_lower_bound(P, 0.05, right_well(P), boxes=(n, n), horizon_steps=H, **kw).steps
    d_big = graph_lower_bound(P, 0.1, right_well(P), boxes=(n, n), horizon_steps=H, **kw).steps
    assert np.all(d_big <= d_small) and np.any(d_big < d_small)
    d_fine = graph_lower_bound(P, 0.1, right_well(P), boxes=(2 * n, 2 * n), horizon_steps=H, **kw).steps
    up = np.repeat(np.repeat(d_big, 2, axis=1), 2, axis=2)
    assert np.all(d_fine >= up) and np.any(d_fine > up)


# ------------------------------------------------------------------ the table's readers and checks
def test_readers():
    P = OscillatorParams(**DOUBLE_INTEGRATOR)
    B = graph_lower_bound(P, 1.0, half_plane(1.0), domain=(-2.0, 2.0, -2.0, 2.0), boxes=(20, 10),
                          horizon_steps=5, control_steps_per_period=8)
    assert B.steps.shape == (8, 20, 10) and B.steps.dtype == np.int32
    assert B.steps.max() <= 6 and B.steps.min() == 0
    assert B.steps_at(1.5, 0.0, 3) == 0                  # in the target
    assert B.steps_at(5.0, 0.0) == 0                     # outside the domain: no claim
    assert B.steps_at(-1.9, 0.0, 11) == B.steps[3, 0, 5]  # k modulo M
    np.testing.assert_array_equal(B.periods_at([-1.9, 0.0], 0.0, phase=2 * np.pi / 8 * 2.9),
                                  B.steps[3, [0, 10], 5] / 8)
    with pytest.raises(ValueError, match="x must be finite"):
        B.steps_at(np.nan, 0.0)
    with pytest.raises(ValueError, match="k must be an integer"):
        B.steps_at(0.0, 0.0, 1.5)


@pytest.mark.parametrize("kw, match", [
    (dict(u_max=-0.1), "u_max"),
    (dict(domain=(1.0, -1.0, -1.0, 1.0)), "domain"),
    (dict(domain=(0, 1, 2)), "domain"),
    (dict(boxes=(0, 10)), "boxes"),
    (dict(boxes=10), "boxes"),
    (dict(horizon_steps=0), "horizon_steps"),
    (dict(state_samples=1), "state_samples"),
    (dict(control_samples=1), "control_samples"),
    (dict(safety=0.5), "safety"),
    (dict(control_steps_per_period=0), "control_steps_per_period"),
    (dict(target_boxes=lambda *a: np.zeros(3, dtype=bool)), "shape"),
    (dict(target_boxes=lambda *a: np.zeros((10, 10))), "bool"),
    (dict(target_boxes=3), "callable"),
    (dict(control_margin="taylor"), "control_margin"),
    (dict(control_margin="chord", control_samples=2), "control_samples"),
])
def test_bad_arguments(kw, match):
    P = OscillatorParams(**DOUBLE_INTEGRATOR)
    args = dict(params=P, u_max=1.0, target_boxes=half_plane(1.0), domain=(-2.0, 2.0, -2.0, 2.0),
                boxes=(10, 10), horizon_steps=5)
    args.update(kw)
    with pytest.raises((ValueError, TypeError), match=match):
        graph_lower_bound(**args)


def test_refuses_params_and_long_step():
    with pytest.raises(TypeError, match="OscillatorParams"):
        graph_lower_bound({"mu": 0.05}, 0.1, half_plane(1.0), domain=(-1, 1, -1, 1), boxes=(5, 5),
                          horizon_steps=2)
    with pytest.raises(ValueError, match="too long"):
        graph_lower_bound(OscillatorParams(), 0.1, half_plane(1.0), domain=(-1, 1, -1, 1),
                          boxes=(5, 5), horizon_steps=2, control_steps_per_period=2, substeps=1)


# ------------------------------------------------------------------ adaptive subdivision
def _raster(dom, n=157):
    x = np.linspace(dom[0] + 1e-6, dom[1] - 1e-6, n)
    v = np.linspace(dom[2] + 1e-6, dom[3] - 1e-6, n + 2)
    return np.meshgrid(x, v, indexing="ij")


def test_adaptive_round_zero_is_the_uniform_bound():
    """Before any split the adaptive graph is the uniform one: same samples, margins and edges
    (the quadtree search finds exactly the boxes of the index rectangle), so the same bound."""
    P = OscillatorParams(mu=0.05)
    dom = (-1.8, 1.8, -1.5, 1.5)
    kw = dict(domain=dom, boxes=(31, 27), horizon_steps=60, control_margin="chord")
    B = graph_lower_bound(P, 0.1, right_well(P), **kw)
    A = adaptive_lower_bound(P, 0.1, right_well(P), queries=[(-0.64, 0.0, 0)], max_rounds=0, **kw)
    X, V = _raster(dom)
    for k in (0, 9, 19):
        np.testing.assert_array_equal(A.steps_at(X, V, k), B.steps_at(X, V, k))
    assert A.leaves == 20 * 31 * 27 and A.stop == "max_rounds"


@pytest.fixture(scope="module")
def jump_rounds():
    """The jump task (mu = 0.05, u_max = 0.1) refined at the left well's bottom and one other
    state, stopped after 0, 1, ... rounds (the construction is deterministic: each run is the
    previous one plus a round)."""
    P = OscillatorParams(mu=0.05)
    kw = dict(domain=(-1.8, 1.8, -1.5, 1.5), boxes=(31, 31), horizon_steps=100,
              control_margin="chord", queries=[(-P.well_bottom, 0.0, 0), (-0.3, 0.4, 7)],
              max_depth=3)
    return P, [adaptive_lower_bound(P, 0.1, right_well(P), max_rounds=r, **kw) for r in (0, 1, 2, 4, 40)]


def test_adaptive_bound_is_monotone_in_the_rounds(jump_rounds):
    """A quarter's enclosure lies in its parent's (intersected) and meets the target only if
    the parent does, so refined paths project onto coarser ones: at every state and slice the
    bound never falls from round to round, and it rises at the queries."""
    P, tabs = jump_rounds
    X, V = _raster(tabs[0].domain, 101)
    for a, b in zip(tabs, tabs[1:]):
        assert b.violations == 0
        assert b.leaves >= a.leaves
        for k in (0, 7, 13):
            assert np.all(b.steps_at(X, V, k) >= a.steps_at(X, V, k)), k
    final = tabs[-1]
    steps = np.array([r["steps"] for r in final.rounds])
    assert np.all(np.diff(steps, axis=0) >= 0)
    assert np.all(steps[-1] > steps[0]), steps           # the refinement pays at both queries
    assert final.stop in ("no rise for 2 rounds", "nothing left to split (max_depth)")
    assert int(final.level[final.child < 0].max()) == 3
    # the split boxes are few: far fewer than the uniform grid of the finest size
    assert final.leaves < 0.25 * 20 * (31 * 8) ** 2


def test_adaptive_bound_below_achieved_on_jump_task(jump_rounds):
    """As `test_bound_below_achieved_on_jump_task`, on the refined graph: along bang-bang energy
    control and random controls, every visited state's bound is <= the steps it still took."""
    P, tabs = jump_rounds
    B = tabs[-1]
    u_max, M, H = 0.1, 20, 100
    rng = np.random.default_rng(16)
    xs, vs, k0, policy, reached, first = _pump_and_random_runs(
        P, u_max, M, H, 3000, rng, 0.15, 1 / 2,
        lambda n: np.where(np.arange(n) < n // 4, 0, rng.integers(0, M, n)))
    assert reached.sum() > 500
    for t in range(H):
        m = reached & (first >= t)
        b = B.steps_at(xs[t, m], vs[t, m], (k0[m] + t) % M)
        assert np.all(b <= first[m] - t), np.max(b - (first[m] - t))
    # not idle: at the query the refined bound is above the base one
    assert B.steps_at(-P.well_bottom, 0.0, 0) > tabs[0].steps_at(-P.well_bottom, 0.0, 0)


@pytest.mark.parametrize("margin", ["lipschitz", "chord"])
def test_adaptive_double_integrator_between_base_and_closed_form(margin):
    """x'' = u to x >= 1: refined at a few starts, the bound is <= ceil(t*/dt) on sampled starts
    (closed form), >= the uniform base bound everywhere (monotone), higher at the queries, and
    at the queries at least the uniform bound of the base's finest size there (25 -> 100 boxes,
    depth 2: the refined boxes along the optimal paths are that size)."""
    P = OscillatorParams(**DOUBLE_INTEGRATOR)
    dom = (-6.0, 2.0, -4.0, 4.0)
    qx, qv = np.array([-0.9, -0.5, 0.1]), np.array([0.1, -0.3, 0.2])
    kw = dict(domain=dom, horizon_steps=30, control_margin=margin)
    A = adaptive_lower_bound(P, 1.0, half_plane(1.0), boxes=(25, 25), max_depth=2,
                             queries=np.column_stack([qx, qv, np.zeros(3)]), **kw)
    base = graph_lower_bound(P, 1.0, half_plane(1.0), boxes=(25, 25), **kw)
    fine = graph_lower_bound(P, 1.0, half_plane(1.0), boxes=(100, 100), **kw)
    rng = np.random.default_rng(2)
    x0, v0 = rng.uniform(-1.0, 0.8, 300), rng.uniform(-0.5, 0.5, 300)
    exact = exact_steps(x0, v0, 1.0, 1.0, A.dt)
    assert np.all(A.steps_at(x0, v0, 0) <= exact)
    X, V = _raster(dom)
    assert np.all(A.steps_at(X, V, 0) >= base.steps_at(X, V, 0))
    aq = A.steps_at(qx, qv, 0)
    assert np.all(aq > base.steps_at(qx, qv, 0)), (aq, base.steps_at(qx, qv, 0))
    assert np.all(aq >= fine.steps_at(qx, qv, 0)), (aq, fine.steps_at(qx, qv, 0))
    assert np.all(aq <= exact_steps(qx, qv, 1.0, 1.0, A.dt))
    assert A.violations == 0


def test_adaptive_harmonic_oscillator_bounded_force():
    """x'' + x = u, |u| <= 0.5, x >= 0.5 (closed form as `test_harmonic_oscillator_bounded_force`):
    refined at sampled starts, the bound stays <= the exact minimum on 400 starts and rises at
    the queries above the base bound."""
    P = OscillatorParams(alpha=0.0, delta=1.0, gamma=0.0, mu=0.0)
    u_max, X = 0.5, 0.5
    rng = np.random.default_rng(4)
    x0, v0 = rng.uniform(-0.6, 0.3, 400), rng.uniform(-0.4, 0.4, 400)
    q = np.column_stack([x0[:4], v0[:4], np.zeros(4)])
    kw = dict(domain=(-2.0, 2.0, -2.0, 2.0), boxes=(20, 20), horizon_steps=12)
    A = adaptive_lower_bound(P, u_max, half_plane(X), queries=q, max_depth=3, **kw)
    base = graph_lower_bound(P, u_max, half_plane(X), **kw)
    t = np.arange(0, 12) * A.dt
    xt = (x0[:, None] - u_max) * np.cos(t) + v0[:, None] * np.sin(t) + u_max
    hit = xt >= X
    n_star = np.where(hit.any(1), hit.argmax(1), 99)
    ok = (n_star < 99) & (n_star * A.dt <= math.pi) & ~(np.abs(xt - X).min(1) < 1e-6)
    assert ok.sum() > 200 and ok[:4].all()
    b = A.steps_at(x0[ok], v0[ok], 0)
    assert np.all(b <= n_star[ok])
    assert np.all(b >= base.steps_at(x0[ok], v0[ok], 0))
    assert np.sum(A.steps_at(x0[:4], v0[:4], 0)) > np.sum(base.steps_at(x0[:4], v0[:4], 0))


def test_adaptive_lower_bound_below_the_dp_policy_in_the_env():
    """`lower_bound(refine_at=...)`: >= the energy floor, <= the DP policy's achieved first
    entry into the right well (mu = 0.05, u_max = 0.1) from sampled starts, and above the
    uniform bound of its base at the refined starts."""
    from analysis.optimal_control import min_time
    from dwo_env.vector_env import DoubleWellVectorEnv

    P = OscillatorParams(mu=0.05)
    rng = np.random.default_rng(7)
    n = 24
    x0, v0 = rng.uniform(-1.2, -0.3, n), rng.uniform(-0.5, 0.5, n)
    vf = min_time(P, 0.1, Well(+1), grid=121, horizon_periods=8)
    env = DoubleWellVectorEnv(n, task="jump", mu=0.05, u_max=0.1, command_periods=1e6, max_periods=9)
    obs, _ = env.reset(seed=0, options={"x0": x0, "v0": v0, "t0": np.zeros(n), "target_well": np.ones(n)})
    first = np.full(n, np.inf)
    for step in range(1, 161):
        obs, _, _, _, info = env.step(vf.policy(obs))
        inside = (np.sign(info["x"]) == 1) & (info["energy"] < 0)
        first = np.where(np.isinf(first) & inside, step / 20, first)
    assert np.all(np.isfinite(first))
    lb = lower_bound(P, 0.1, Well(+1), boxes=31, horizon_periods=8, refine_at=np.column_stack([x0[:3], v0[:3]]),
                     max_depth=3)
    uni = lower_bound(P, 0.1, Well(+1), boxes=31, horizon_periods=8)
    b = lb.periods(x0, v0, 0.0)
    assert np.all(b <= first), np.max(b - first)
    assert np.all(b >= energy_floor(P, 0.1, Well(+1), x0, v0))
    assert np.all(b >= uni.periods(x0, v0, 0.0))
    assert np.sum(b[:3]) > np.sum(uni.periods(x0[:3], v0[:3], 0.0))
    assert lb.table.violations == 0
    lb.plot()   # the adaptive table draws on a raster


@pytest.mark.parametrize("kw, match", [
    (dict(queries=[(5.0, 0.0, 0)]), "queries"),
    (dict(queries=[(0.0, 0.0, 0.5)]), "queries"),
    (dict(queries=np.zeros((0, 3))), "queries"),
    (dict(queries="left"), "queries"),
    (dict(max_depth=13), "max_depth"),
    (dict(max_leaves=0), "max_leaves"),
    (dict(slack=-1), "slack"),
    (dict(patience=0), "patience"),
])
def test_adaptive_bad_arguments(kw, match):
    P = OscillatorParams(**DOUBLE_INTEGRATOR)
    args = dict(params=P, u_max=1.0, target_boxes=half_plane(1.0), domain=(-2.0, 2.0, -2.0, 2.0),
                boxes=(10, 10), horizon_steps=5, queries=[(0.0, 0.0, 0)])
    args.update(kw)
    with pytest.raises((ValueError, TypeError), match=match):
        adaptive_lower_bound(**args)


@pytest.mark.parametrize("refine_at", [[(0.0,)], [(0.0, np.nan)], "here", np.zeros((0, 2))])
def test_lower_bound_refine_at_checked(refine_at):
    with pytest.raises(ValueError, match="refine_at"):
        lower_bound(OscillatorParams(mu=0.05), 0.1, Well(+1), boxes=11, refine_at=refine_at)
