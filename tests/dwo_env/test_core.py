"""The stepping core (dwo_env/core.py): the one closed-loop step kernel and its records."""

from __future__ import annotations

import pickle

import numpy as np
import pytest

from dwo_env import core, dynamics
from dwo_env.env import DoubleWellEnv
from dwo_env.params import OscillatorParams
from dwo_env.settings import make_settings
from dwo_env.vector_env import DoubleWellVectorEnv


def _setup(n, terminate=True, **kw):
    st = make_settings(**kw)
    phys = core.physics_record(st.params)
    task = core.task_record(st, terminate=terminate)
    state = core.new_state(n, st.control_steps_per_period)
    kern = core.closed_loop_kernel(phys["p_mode"][0], phys["q_mode"][0])
    return st, phys, task, state, kern


def test_records_are_named_and_integers_are_integers():
    st, phys, task, state, _ = _setup(3, task="jump", command_periods=2.0)
    assert task["substeps"].dtype == np.int64 and task["command_steps"].dtype == np.int64
    assert int(task["substeps"][0]) == st.substeps
    assert int(task["command_steps"][0]) == st.command_steps
    assert float(phys["q"][0]) == st.params.q
    assert phys["p_mode"][0] == dynamics.power_mode(st.params.p)
    assert set(core.BatchState._fields) >= {"x", "v", "c", "s", "k", "target", "buf_x", "buf_v"}


def test_termination_off_keeps_integrating_out_of_the_box():
    """terminate = 0 (the diagnostics' setting): a row leaving the box is neither stopped nor
    penalised and follows the same RK4 map as the uncontrolled integrator."""
    kw = dict(mu=0.24, x_bound=0.5, v_bound=0.5, init_x=0.4, init_v=0.4)
    st, phys, task, state, kern = _setup(1, terminate=False, **kw)
    core.reset_rows(state, 0, 1.2, 0.0, 0.0, 1.0, st.params.omega)  # starts outside |x| <= 0.5
    handle = core.state_handle(state)
    rows, obs = core.new_output(1, "suppress")
    n = 40
    # the same start with termination on and a box that never binds: the rewards of a row that
    # is not stopped, bitwise (termination off neither stops nor penalises)
    st2, phys2, task2, state2, _ = _setup(1, terminate=True, **{**kw, "x_bound": 1e3, "v_bound": 1e3})
    core.reset_rows(state2, 0, 1.2, 0.0, 0.0, 1.0, st2.params.omega)
    handle2 = core.state_handle(state2)
    rows2, obs2 = core.new_output(1, "suppress")
    for _ in range(n):
        assert kern(np.zeros(1), phys, task, handle, rows, obs)[:2] == (0, 0)
        assert kern(np.zeros(1), phys2, task2, handle2, rows2, obs2)[:2] == (0, 0)
        assert rows["status"][0] == 0 and rows["reward"][0] == rows2["reward"][0]
        assert np.isfinite(rows["reward"][0]) and rows["reward"][0] <= 0.0
    # the same trajectory from the plain integrator (u = 0): bitwise, since both run
    # dynamics.advance from the same phase and the phase rotation is shared
    x, v = 1.2, 0.0
    c, s = np.ones(1), np.zeros(1)
    xa, va = np.array([x]), np.array([v])
    dynamics.rk4_batch(xa, va, c, s, np.zeros(1), st.h, n * st.substeps,
                       dynamics.physics_record(st.params))
    assert state.x[0] == xa[0] and state.v[0] == va[0]
    # with termination on, the same start ends in the first step with the penalty
    st, phys, task, state, kern = _setup(1, terminate=True, **kw)
    core.reset_rows(state, 0, 1.2, 0.0, 0.0, 1.0, st.params.omega)
    rows, obs = core.new_output(1, "suppress")
    assert kern(np.zeros(1), phys, task, core.state_handle(state), rows, obs)[:2] == (0, 1)
    assert rows["status"][0] == 1 and rows["terminated"][0]
    assert rows["reward"][0] == -st.termination_penalty


def test_non_finite_action_changes_nothing():
    st, phys, task, state, kern = _setup(4)
    core.reset_rows(state, np.arange(4), np.linspace(-1, 1, 4), 0.1, 0.0, 1.0, st.params.omega)
    before = [a.copy() for a in state]
    rows, obs = core.new_output(4, "suppress")
    n_bad, *_ = kern(np.array([0.1, np.nan, np.inf, 0.0]), phys, task, core.state_handle(state),
                     rows, obs)
    assert n_bad == 2
    for a, b in zip(before, state):
        np.testing.assert_array_equal(a, b)


def test_per_row_kernel_equals_shared_kernel_for_equal_rows():
    """The domain-randomization kernel (physics and task per row, modes read at run time) and
    the SIMD kernel (modes compiled in) give bitwise the same steps for identical rows."""
    n = 7
    st, phys, task, state, kern = _setup(n)
    rng = np.random.default_rng(0)
    x0, v0 = rng.uniform(-1.5, 1.5, n), rng.uniform(-1, 1, n)
    core.reset_rows(state, np.arange(n), x0, v0, 0.0, 1.0, st.params.omega)
    state2 = core.BatchState(*[a.copy() for a in state])
    rows_kern = core.closed_loop_kernel(0, 0, per_row=True)
    phys_n, task_n = np.repeat(phys, n), np.repeat(task, n)
    out1, out2 = core.new_output(n, "suppress"), core.new_output(n, "suppress")
    h1, h2 = core.state_handle(state), core.state_handle(state2)
    for _ in range(30):
        a = rng.uniform(-1.5, 1.5, n)
        kern(a, phys, task, h1, *out1)
        rows_kern(a, phys_n, task_n, h2, *out2)
        np.testing.assert_array_equal(out1.rows, out2.rows)
        np.testing.assert_array_equal(out1.obs, out2.obs)


def test_step_rows_agree_with_their_derived_values():
    venv = DoubleWellVectorEnv(8, task="jump", max_periods=2.0, x_bound=2.0, command_periods=0.5)
    venv.reset(seed=1)
    rng = np.random.default_rng(1)
    saw_end = False
    reset_now = np.zeros(8, bool)  # next_step autoreset: these rows ignore this step's action
    for _ in range(60):
        a = rng.uniform(-2, 2, (8, 1)).astype(np.float32)
        obs, r, term, trunc, info = venv.step(a)
        np.testing.assert_array_equal(info["in_well"], info["energy"] < 0.0)
        np.testing.assert_array_equal(info["well"], np.sign(info["x"]).astype(np.int64))
        stepped = ~reset_now
        a64 = a[:, 0].astype(np.float64)
        np.testing.assert_array_equal(info["u"][stepped], venv.u_max * np.clip(a64, -1, 1)[stepped])
        np.testing.assert_array_equal(info["saturated"][stepped], (np.abs(a64) > 1)[stepped])
        np.testing.assert_array_equal(info["u"][reset_now], 0.0)
        np.testing.assert_array_equal(trunc[stepped], (venv._state.k >= venv.max_steps)[stepped])
        saw_end |= bool((term | trunc).any())
        reset_now = term | trunc
    assert saw_end  # the episode ends were exercised


def test_vector_env_pickle_roundtrip_continues_identically():
    venv = DoubleWellVectorEnv(3, task="jump")
    venv.reset(seed=2)
    acts = np.random.default_rng(2).uniform(-1, 1, (20, 3, 1)).astype(np.float32)
    for a in acts[:10]:
        venv.step(a)
    clone = pickle.loads(pickle.dumps(venv))
    for a in acts[10:]:
        o1, r1, *_ = venv.step(a)
        o2, r2, *_ = clone.step(a)
        np.testing.assert_array_equal(o1, o2)
        np.testing.assert_array_equal(r1, r2)


def test_single_env_is_the_kernel_with_one_row():
    """DoubleWellEnv.step is closed_loop_step on one row: the same start and actions through
    the kernel directly give the env's observations and rewards bitwise."""
    env = DoubleWellEnv(mu=0.3, shaping=True)
    obs0, _ = env.reset(options={"x0": 0.4, "v0": -0.2})
    st, phys, task, state, kern = _setup(1, mu=0.3, shaping=True)
    core.reset_rows(state, 0, 0.4, -0.2, 0.0, 1.0, st.params.omega)
    handle = core.state_handle(state)
    rows, obs = core.new_output(1, "suppress")
    for a in np.linspace(-1.2, 1.2, 25):
        o, r, *_ = env.step(np.array([a], np.float32))
        kern(np.array([np.float32(a)], dtype=np.float64), phys, task, handle, rows, obs)
        np.testing.assert_array_equal(o, obs[0])
        assert r == rows["reward"][0]


@pytest.mark.parametrize("modes", sorted(dynamics.SPECIALISED_MODES))
def test_batch_kernel_factory_specialisations_match_the_generic_kernel(modes):
    pm, qm = modes
    p = dynamics._MODE_EXPONENTS[pm]
    q = dynamics._MODE_EXPONENTS[qm] + 1.0
    P = dynamics.physics_record(OscillatorParams(p=p, q=q))
    assert (P["p_mode"][0], P["q_mode"][0]) == modes
    assert dynamics.kernel_modes(pm, qm) == modes
    rng = np.random.default_rng(3)
    x, v = rng.uniform(-1, 1, 9), rng.uniform(-1, 1, 9)
    a = [x.copy(), v.copy(), np.ones(9), np.zeros(9)]
    b = [x.copy(), v.copy(), np.ones(9), np.zeros(9)]
    u = rng.uniform(-0.1, 0.1, 9)
    dynamics.batch_kernel(pm, qm)(*a, u, 0.01, 50, P)
    dynamics.batch_kernel(0, 0)(*b, u, 0.01, 50, P)  # generic: modes read at run time
    for y, z in zip(a, b):
        np.testing.assert_array_equal(y, z)
    assert dynamics.batch_kernel(pm, qm) is not dynamics.batch_kernel(0, 0)


def test_lockstep_and_per_row_phase_paths_agree_bitwise():
    """Rows at different forcing phases take the per-row rotation path, a lone row (or rows in
    lockstep) the shared-rotation path: both give bitwise the single env's trajectory."""
    t0 = np.array([0.0, 0.7, 3.1])
    venv = DoubleWellVectorEnv(3, mu=0.3)
    venv.reset(seed=4, options={"t0": t0})
    assert len(set(venv._state.c)) == 3  # phases differ: the per-row path
    singles = []
    for i in range(3):
        e = DoubleWellEnv(mu=0.3)
        e.reset(seed=4 + i, options={"t0": float(t0[i])})
        singles.append(e)
    acts = np.random.default_rng(4).uniform(-1.3, 1.3, (60, 3, 1)).astype(np.float32)
    for a in acts:
        obs, r, *_ = venv.step(a)
        for i, e in enumerate(singles):
            o, ri, *_ = e.step(a[i])
            np.testing.assert_array_equal(obs[i], o)
            assert r[i] == ri
    lock = DoubleWellVectorEnv(3, mu=0.3)
    lock.reset(seed=4, options={"t0": 0.7})
    assert len(set(lock._state.c)) == 1  # lockstep: the shared path
    e = DoubleWellEnv(mu=0.3)
    e.reset(seed=5, options={"t0": 0.7})
    for a in acts:
        obs, *_ = lock.step(a)
        np.testing.assert_array_equal(obs[1], e.step(a[1])[0])
