"""OGY control of the paper case's unstable periodic orbits, and the capture metrics."""

import numpy as np
import pytest

from agents.controllers import OGY, OGYLock, ZeroControl
from agents.evaluate import capture_times, evaluate
from agents.rollout import rollout
from analysis.periodic_orbits import find_periodic_orbits
from dwo_env import OscillatorParams

P = OscillatorParams()


@pytest.fixture(scope="module")
def flip_saddle():
    orbits = find_periodic_orbits(P, 1, grid=6)
    return next(o for o in orbits if o.kind == "flip saddle" and o.wells == "right")


def _obs(z, phase=0.0):
    n = len(z)
    return np.column_stack([z[:, 0], z[:, 1], np.full(n, np.cos(phase)), np.full(n, np.sin(phase)),
                            np.zeros(n), np.zeros(n)])


def test_ogy_closed_loop_is_stable_and_force_vanishes_on_the_orbit(flip_saddle):
    ogy = OGY(P, 0.1, flip_saddle, radius=0.1, R=100.0)
    assert np.abs(ogy.closed_loop_multipliers()).max() < 1.0
    assert np.abs(flip_saddle.multipliers).max() > 3.0  # the open loop is unstable
    # on the orbit at every control interval: u = 0 (up to float32 rounding of the obs)
    obs = np.column_stack([ogy.ref, np.cos(2 * np.pi * np.arange(20) / 20),
                           np.sin(2 * np.pi * np.arange(20) / 20), np.zeros((20, 2))]).astype(np.float32)
    assert np.abs(ogy.force(obs.astype(np.float64))).max() < 1e-6
    # off the neighbourhood: u = 0; near it: u = -K_0 dz, which opposes the deviation: one
    # control interval under that force ends nearer the orbit than without it (the env's map)
    far = _obs(flip_saddle.points + [0.5, 0.0])
    assert ogy.force(far)[0] == 0.0
    dz = np.array([0.02, 0.0])
    near = _obs(flip_saddle.points + dz)
    u = ogy.force(near)[0]
    assert u == pytest.approx(-float(ogy.K[0] @ dz), rel=1e-9) and u != 0.0
    from dwo_env import dynamics

    A = dynamics.physics_record(P)
    ends = []
    for force in (u, 0.0):
        x, v = np.array([near[0, 0]]), np.array([near[0, 1]])
        dynamics.rk4_batch(x, v, np.ones(1), np.zeros(1), np.array([force]), P.period / 200, 10, A)
        ends.append(np.hypot(x[0] - ogy.ref[1, 0], v[0] - ogy.ref[1, 1]))
    assert ends[0] < ends[1]


def test_ogy_captures_from_near_the_orbit_in_the_env(flip_saddle):
    """Started 0.03 off the orbit, OGY returns the env's trajectory to it and its force decays
    below 1e-4 (the capture criterion); without control the state leaves."""
    ogy = OGY(P, 0.1, flip_saddle, radius=0.1, R=100.0)
    x0, v0 = flip_saddle.points[0] + [0.03, -0.02]
    kw = {"mu": 0.24, "u_max": 0.1}
    rec = rollout(ogy, kw, n_envs=2, periods=60, x0=np.full(2, x0), v0=np.full(2, v0))
    end = np.array([rec["x"][-1, 0], rec["v"][-1, 0]])
    assert np.linalg.norm(end - flip_saddle.points[0]) < 1e-5
    assert np.abs(rec["u"][-20 * 10:]).max() < 1e-4
    t = capture_times(rec["x"], rec["v"], rec["u"][1:], 20)
    assert np.all(t < 30)
    free = rollout(ZeroControl(0.1), kw, n_envs=1, periods=60, x0=np.array([x0]), v0=np.array([v0]))
    assert np.linalg.norm([free["x"][-1, 0] - flip_saddle.points[0, 0],
                           free["v"][-1, 0] - flip_saddle.points[0, 1]]) > 1e-2


def test_ogy_evaluation_captures_and_is_non_invasive(flip_saddle):
    """From the env's reset distribution: all of 8 starts captured within 300 periods, the
    steady force ~ 0 (the chaotic transient finds the neighbourhood)."""
    ogy = OGY(P, 0.1, flip_saddle, radius=0.2, R=100.0)
    res = evaluate(ogy, "suppress", env_kwargs={"mu": 0.24, "u_max": 0.1}, n=8, periods=300,
                   lyapunov=False)
    m = res.metrics
    assert m["captured"] == 1.0
    assert m["u_rms_steady_median"] < 1e-4
    assert m["effort_median"] < 0.05
    zero = evaluate(ZeroControl(0.1), "suppress", env_kwargs={"mu": 0.24, "u_max": 0.1}, n=8,
                    periods=300, lyapunov=False)
    assert zero.metrics["captured"] < 0.5  # chaos (a few starts may reach the stable orbit)


def test_ogy_lock_uses_the_policy_away_from_the_orbit(flip_saddle):
    ogy = OGY(P, 0.1, flip_saddle, radius=0.1)
    lock = OGYLock(lambda obs: np.full((len(obs), 1), 0.5), [ogy])
    far = _obs(flip_saddle.points + [0.5, 0.0])
    near = _obs(flip_saddle.points + [0.02, 0.0])
    assert lock.force(far)[0] == pytest.approx(0.05)
    assert lock.force(near)[0] == pytest.approx(ogy.force(near)[0])
    with pytest.raises(ValueError, match="locks"):
        OGYLock(None, [])


def test_ogy_near_is_the_laws_neighbourhood(flip_saddle):
    """``near`` is the law's test ``|dz|^2 < radius^2`` at the observed phase's interval: just
    inside the radius (in any direction) near, just outside not, and the law acts exactly there."""
    ogy = OGY(P, 0.1, flip_saddle, radius=0.1)
    ang = np.linspace(0.0, 2 * np.pi, 8, endpoint=False)
    unit = np.column_stack([np.cos(ang), np.sin(ang)])
    ref0 = ogy.ref[0]  # the orbit's point at interval 0 (phase 0)
    inside, outside = _obs(ref0 + 0.099 * unit), _obs(ref0 + 0.101 * unit)
    assert ogy.near(inside).all() and not ogy.near(outside).any()
    assert ogy.near(inside.astype(np.float32)).all()  # float32 observations, as the env's
    assert np.all(ogy.force(outside) == 0.0) and np.all(ogy.force(inside) != 0.0)
    both = np.vstack([inside, outside])
    assert np.array_equal(ogy.near(both), ogy.law(both)[1])


def test_ogy_input_checks(flip_saddle):
    with pytest.raises(ValueError, match="radius"):
        OGY(P, 0.1, flip_saddle, radius=0.0)
    with pytest.raises(ValueError, match="saturate"):
        OGY(P, 0.1, flip_saddle, saturate="maybe")
    with pytest.raises(ValueError, match="params"):
        OGY(OscillatorParams(mu=0.3), 0.1, flip_saddle)
    with pytest.raises(ValueError, match="control_steps_per_period"):
        OGY(P, 0.1, flip_saddle, control_steps_per_period=7)


def test_capture_times_on_constructed_series():
    """Period-2 motion with u = 0 from period 7 on is captured at 7 (period-2 repeats are
    checked from period 9 = 7 + 2); a persistent force or chaotic wandering is never captured."""
    m, n_per = 4, 60
    rng = np.random.default_rng(0)
    steps = n_per * m
    x = rng.normal(size=(steps + 1, 3))
    v = rng.normal(size=(steps + 1, 3))
    u = np.full((steps, 3), 0.01)
    # trajectory 0 and 1: period-2 orbit from period 7 (section rows p*m)
    for p in range(7, n_per + 1):
        for col in (0, 1):
            x[p * m, col] = 0.3 if p % 2 else -0.2
            v[p * m, col] = 0.1
    u[7 * m:, 0] = 0.0           # 0: force off from period 8 on (period p covers steps (p-1)m..pm-1)
    u[7 * m:, 1] = 2e-4          # 1: a persistent small force
    t = capture_times(x, v, u, m)
    assert t[0] == 7.0
    assert np.isinf(t[1]) and np.isinf(t[2])
