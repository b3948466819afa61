"""The probed step kernel (analysis/_probe.py): the env's step with the diagnostics' records."""

from __future__ import annotations

import math

import numpy as np
import pytest

from dwo_env import core
from dwo_env.settings import make_settings

from analysis._probe import new_probe, probed_kernel, renorm, renorm_slot


def test_renorm_slot_schedule():
    R, ktr, ktot = 4, 10, 30
    slots = {g: renorm_slot(g, R, ktr, ktot) for g in range(1, ktot + 1)}
    # transient: every R steps and at its end, not recorded
    assert [g for g in range(1, ktr + 1) if slots[g] == -1] == [4, 8, 10]
    # averaging window: every R steps after the transient and at the end, recorded in order
    rec = [(g, s) for g, s in slots.items() if s >= 0]
    assert rec == [(14, 0), (18, 1), (22, 2), (26, 3), (30, 4)]
    assert all(s == -2 for g, s in slots.items() if g not in (4, 8, 10) and s < 0)


def test_renorm_records_log_and_restarts_collapsed_or_broken_pairs():
    d0 = 1e-3
    x = np.array([0.0, 1.0, 2.0])
    v = np.zeros(3)
    xp = np.array([2e-3, 1.0, np.nan])   # distance 2*d0, collapsed, non-finite
    vp = np.zeros(3)
    logs = np.zeros((1, 3))
    scale = np.empty(3)
    renorm(x, v, xp, vp, logs, 0, d0, 0.6, 0.8, scale)
    assert logs[0, 0] == pytest.approx(math.log(2.0))
    assert logs[0, 1] == -math.inf and np.isnan(logs[0, 2])
    assert xp[0] == pytest.approx(d0) and scale[0] == pytest.approx(0.5)
    # the collapsed and the broken pair restart along (dirc, dirs) at distance d0, factor 0
    assert xp[1] == 1.0 + d0 * 0.6 and vp[1] == d0 * 0.8 and scale[1] == 0.0
    assert xp[2] == 2.0 + d0 * 0.6 and scale[2] == 0.0


def _one_period():
    st = make_settings(mu=0.24, substeps=8)
    m, nsub, h = st.control_steps_per_period, st.substeps, st.h
    spp = m * nsub
    phys = core.physics_record(st.params)
    task = core.task_record(st, terminate=False)
    kern = probed_kernel(int(phys["p_mode"][0]), int(phys["q_mode"][0]))
    plain = core.closed_loop_kernel(int(phys["p_mode"][0]), int(phys["q_mode"][0]))
    d0 = 1e-6
    state = core.new_state(2, m)  # a reference and its companion
    core.reset_rows(state, np.arange(2), [0.45, 0.45 + d0], [0.1, 0.1], 0.0, 1.0, st.params.omega)
    probe = new_probe(1, lyap=True, transient=0, periods=1, steps_per_period=spp, substeps=nsub,
                      renorm_every=spp, n_logs=1, d0=d0, dirc=1.0, dirs=0.0, n_strobe=1,
                      section_step=3 * nsub + 2, dh=h, omega=st.params.omega, record=True)
    ref = core.new_state(1, m)  # the env's kernel on the reference alone
    core.reset_rows(ref, 0, 0.45, 0.1, 0.0, 1.0, st.params.omega)
    out, out1 = core.new_output(2, "suppress"), core.new_output(1, "suppress")
    handle, handle1 = core.state_handle(state), core.state_handle(ref)
    actions = np.linspace(-0.8, 0.9, m)
    for k in range(m):
        a = np.full(2, actions[k])
        assert kern(a, phys, task, handle, out.rows, out.obs, probe)[0] == 0
        plain(a[:1], phys, task, handle1, out1.rows, out1.obs)
        if k < m - 1:  # the phase is re-anchored at the period end only
            assert np.array_equal(out.obs[0], out1.obs[0])
            assert out.rows["reward"][0] == out1.rows["reward"][0]
    return st, state, ref, probe, d0, spp


def test_probed_kernel_is_the_env_step_with_records():
    st, state, ref, probe, d0, spp = _one_period()
    # the reference row follows the env kernel's trajectory bit for bit
    assert state.x[0] == ref.x[0] and state.v[0] == ref.v[0]
    assert np.array_equal(state.buf_x[:, 0], ref.buf_x[:, 0])
    # ... and the phase is re-anchored exactly at the period end (the env's rotated one is close)
    assert (state.c[0], state.s[0]) == (1.0, 0.0)
    assert abs(ref.c[0] - 1.0) < 1e-13 and abs(ref.s[0]) < 1e-13
    # trajectory at every RK4 grid point; a section dh = h after grid point 3*nsub + 2 is point
    # 3*nsub + 3, bitwise (the sample is the same rk4 step, not committed)
    traj = probe.traj_x[:spp, 0]
    assert traj[0] == 0.45
    assert probe.strobe_x[0, 0] == traj[3 * st.substeps + 3]
    # extremes over every RK4 step of the window
    full = np.append(traj[1:], state.x[0])
    assert probe.x_min[0] == full.min() and probe.x_max[0] == full.max()
    # the companion was renormalised back to d0 at the period end, its log recorded
    d = math.hypot(state.x[1] - state.x[0], state.v[1] - state.v[0])
    assert d == pytest.approx(d0, rel=1e-6)
    assert np.isfinite(probe.logs[0, 0]) and probe.logs[0, 0] != 0.0
    # the companion's ring buffer was pulled toward the reference's by the same factor
    assert np.all(np.abs(state.buf_x[:, 1] - state.buf_x[:, 0]) < 10 * d0)
