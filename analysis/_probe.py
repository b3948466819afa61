"""What the chaos diagnostics record inside a control step: the probed closed-loop kernel (private).

The closed-loop diagnostics (`analysis._drivers.run_closed`) run `probed_kernel`, built from the
env's public step parts ([`dwo_env.core.hold`][dwo_env.core.hold],
[`dwo_env.core.energies`][dwo_env.core.energies], [`dwo_env.core.finish`][dwo_env.core.finish])
around its own step 2, on ``2N`` rows (N reference trajectories, then their N companions for the
Lyapunov exponent) with ``task.terminate = 0``. It differs from the env's kernel
([`dwo_env.core.closed_loop_kernel`][dwo_env.core.closed_loop_kernel]) in step 2 only: the RK4
substeps of a control interval are [`dwo_env.dynamics.advance`][dwo_env.dynamics.advance] one
substep at a time (rows in lockstep), and between them it records, into the arrays of a `Probe`,

* the Poincare section sample (a sub-step ``dh`` after a grid point, not committed),
* the trajectory of the reference rows at every RK4 grid point,
* the running extremes of x,
* the two-trajectory (Benettin/Wolf) renormalisation of each companion row: after global
  RK4 step ``g`` when `renorm_slot` says so, with the companion's delay ring buffer pulled
  toward the reference's by the same factor (the perturbation of the delayed state stays
  consistent; with a policy that ignores it, this is exactly the open loop),

and it re-anchors the forcing phase at every period end, ``(cos, sin) = (anchor_c, anchor_s)``
(the open-loop lanes' convention, so a closed loop with u = 0 is bitwise the open loop; the env
rotates on and differs from it by rounding, ~1e-15 per period). The clipping, the zero-order
hold, the ring buffer, the observation, reward and energy are the env kernel's own code.

The schedule follows from the state's step counter: control step ``kc = state.k[0]`` (all rows
in lockstep) of ``m = state.buf_x.shape[0]`` per forcing period; global RK4 step ``g = kc *
substeps + st``.
"""

from __future__ import annotations

import functools
import math
from typing import NamedTuple

import numpy as np
from numba import njit

from dwo_env.core import energies, finish, hold, refused
from dwo_env.dynamics import RUN_TIME, advance, kernel_modes, rk4

__all__ = ["Probe", "new_probe", "renorm_slot", "renorm", "probed_kernel"]


class Probe(NamedTuple):
    """Arrays the probed step kernel fills, and the schedule it follows (see module docstring)."""

    n_ref: int            #: reference rows 0..n_ref-1; companions n_ref..2*n_ref-1 (if lyap)
    lyap: bool            #: renormalise the companions and record ln(d/d0)
    transient: int        #: forcing periods before the averaging window
    section_interval: int  #: control interval (within a period) holding the section ...
    section_step: int     #: ... after this many of its RK4 substeps ...
    dh: float             #: ... plus this sub-step (0 <= dh < h)
    dch: float            #: (cos, sin)(omega*dh/2)
    dsh: float
    reanchor: bool        #: re-anchor the forcing phase at every period end ...
    anchor_c: float       #: ... to this (cos, sin); False: rotate on, as the env does
    anchor_s: float
    renorm_every: int     #: RK4 steps between renormalisations (R of renorm_slot)
    transient_steps: int  #: RK4 steps of the transient (ktr)
    total_steps: int      #: all RK4 steps of the run (ktot)
    d0: float             #: companion distance
    dirc: float           #: restart direction of a collapsed companion
    dirs: float
    logs: np.ndarray      #: (n_logs, n_ref) recorded ln(d/d0)
    strobe_x: np.ndarray  #: (n_strobe, n_ref) section samples of periods transient + row
    strobe_v: np.ndarray
    x_min: np.ndarray     #: (n_ref,) extremes of x over the averaging window
    x_max: np.ndarray
    record: bool          #: record the reference rows at every RK4 grid point ...
    traj_x: np.ndarray    #: ... into (n_rec, n_ref), from the transient's end on
    traj_v: np.ndarray
    scale: np.ndarray     #: (n_ref,) work space: the renormalisation factors


def new_probe(n_ref: int, *, lyap: bool, transient: int, periods: int, steps_per_period: int,
              substeps: int, renorm_every: int, n_logs: int, d0: float, dirc: float, dirs: float,
              n_strobe: int, section_step: int, dh: float, omega: float, record: bool,
              anchor: float = 0.0, reanchor: bool = True) -> Probe:
    """A `Probe` with zeroed outputs; the section lies ``section_step`` RK4 steps plus
    ``dh`` after each period start (``section_step`` < ``steps_per_period``). ``reanchor``
    False: the forcing phase is rotated on at period ends (the env's convention) instead of
    re-anchored at ``anchor``."""
    sec_interval, sec_step = divmod(int(section_step), int(substeps))
    n_rec = periods * steps_per_period + 1 if record else 0
    traj = np.zeros((n_rec, n_ref))
    return Probe(
        n_ref=int(n_ref), lyap=bool(lyap), transient=int(transient),
        section_interval=sec_interval, section_step=sec_step, dh=float(dh),
        dch=math.cos(0.5 * omega * dh), dsh=math.sin(0.5 * omega * dh),
        reanchor=bool(reanchor), anchor_c=math.cos(anchor), anchor_s=math.sin(anchor),
        renorm_every=int(renorm_every), transient_steps=int(transient * steps_per_period),
        total_steps=int((transient + periods) * steps_per_period), d0=float(d0),
        dirc=float(dirc), dirs=float(dirs),
        logs=np.zeros((n_logs if lyap else 0, n_ref)),
        strobe_x=np.zeros((n_strobe, n_ref)), strobe_v=np.zeros((n_strobe, n_ref)),
        x_min=np.full(n_ref, math.inf), x_max=np.full(n_ref, -math.inf),
        record=bool(record), traj_x=traj, traj_v=traj.copy(), scale=np.empty(n_ref))


@njit(cache=True, inline="always")
def renorm_slot(g, R, ktr, ktot):
    """Renormalisation after global step ``g``: -2 none, -1 not recorded, j >= 0 into ``logs[j]``.

    ``R``: steps between renormalisations; ``ktr``: transient steps; ``ktot``: all steps. Every
    ``R`` steps during the transient (aligns the perturbation, not recorded), once at its end,
    then every ``R`` steps of the averaging window and at its end (recorded).
    """
    if g <= ktr:
        if g % R == 0 or g == ktr:
            return -1
        return -2
    a = g - ktr
    if a % R == 0 or g == ktot:
        return (a - 1) // R
    return -2


@njit(cache=True)
def renorm(x, v, xp, vp, logs, slot, d0, dirc, dirs, scale):
    """Renormalise every companion ``(xp, vp)`` to distance ``d0`` from its reference ``(x, v)``.

    Records ``ln(d/d0)`` into ``logs[slot]`` when ``slot >= 0``; ``scale[i]`` gets the factor
    used. A distance that collapsed to exactly 0 (finite-time convergence, possible for p < 1)
    records ``-inf`` and restarts the companion along ``(dirc, dirs)`` (factor 0); a non-finite
    one records NaN and restarts it likewise.
    """
    for i in range(x.shape[0]):
        dx = xp[i] - x[i]
        dv = vp[i] - v[i]
        d = math.sqrt(dx * dx + dv * dv)
        if slot >= 0:
            logs[slot, i] = math.log(d / d0)
        if d > 0.0 and d < math.inf:
            f = d0 / d
            xp[i] = x[i] + f * dx
            vp[i] = v[i] + f * dv
            scale[i] = f
        else:
            xp[i] = x[i] + d0 * dirc
            vp[i] = v[i] + d0 * dirs
            scale[i] = 0.0


@njit(cache=True)
def _scale_ring(buf_x, buf_v, n_ref, scale):
    """Companion columns ``n_ref + i`` of the ring buffers pulled toward the reference's
    (column ``i``) by the renormalisation factors."""
    for j in range(buf_x.shape[0]):
        for i in range(n_ref):
            f = scale[i]
            buf_x[j, n_ref + i] = buf_x[j, i] + f * (buf_x[j, n_ref + i] - buf_x[j, i])
            buf_v[j, n_ref + i] = buf_v[j, i] + f * (buf_v[j, n_ref + i] - buf_v[j, i])


@njit(cache=True)
def _section_sample(x, v, u, c, s, probe, row, ph, pm, qm):
    """The section samples of the reference rows into ``probe.strobe_x/v[row]``: the state a
    sub-step ``probe.dh`` on from the grid point (not committed; the grid point itself when
    ``dh = 0``); the same [`rk4`][dwo_env.dynamics.rk4] step, so a sample at ``dh = h`` is
    bitwise the next grid point. Once per period: the power modes ``pm, qm`` are run-time values
    here."""
    dh = probe.dh
    for i in range(probe.n_ref):
        if dh > 0.0:
            xs, vs, _, _ = rk4(x[i], v[i], c, s, u[i], dh, probe.dch, probe.dsh, ph, pm, qm)
        else:
            xs = x[i]
            vs = v[i]
        probe.strobe_x[row, i] = xs
        probe.strobe_v[row, i] = vs


@njit(cache=True, inline="always")
def probed_interval(state, probe, ph, h, substeps, pm, qm):
    """Step 2 of the probed kernel: the RK4 substeps of one control interval for rows in
    lockstep ([`dwo_env.dynamics.advance`][dwo_env.dynamics.advance], one substep at a time), with
    the probe's records (module docstring); ``state.work_u`` holds the forces. ``ph``: the
    physics row, ``pm, qm`` its power modes (constants in the compiled kernel)."""
    x, v, c, s, u = state.x, state.v, state.c, state.s, state.work_u
    buf_x, buf_v = state.buf_x, state.buf_v
    n_rows = x.shape[0]
    n_ref = probe.n_ref
    w = ph.omega
    ch = math.cos(0.5 * w * h)
    sh = math.sin(0.5 * w * h)
    kc = state.k[0]
    m = buf_x.shape[0]
    per = kc // m
    kin = kc - per * m
    row = per - probe.transient
    x_min, x_max = probe.x_min, probe.x_max
    if row == 0 and kin == 0:  # the averaging window starts: its extremes only
        for i in range(n_ref):
            x_min[i] = math.inf
            x_max[i] = -math.inf
    jsec = -1
    if kin == probe.section_interval and row >= 0 and row < probe.strobe_x.shape[0]:
        jsec = probe.section_step
    trow = -1
    if probe.record and row >= 0:
        trow = (row * m + kin) * substeps
    g = kc * substeps
    for st in range(substeps):
        if st == jsec:
            _section_sample(x, v, u, c[0], s[0], probe, row, ph, np.int64(pm), np.int64(qm))
        if trow >= 0:
            for i in range(n_ref):
                probe.traj_x[trow + st, i] = x[i]
                probe.traj_v[trow + st, i] = v[i]
        # references and companions in one call (one inlined RK4: each inlined copy costs
        # seconds of compilation; this loop is not the closed loop's bottleneck, the policy is)
        advance(x, v, c, s, u, h, np.int64(1), ch, sh, ph, np.int64(pm), np.int64(qm), np.int64(0),
                n_rows, np.bool_(True))
        for i in range(n_ref):
            x_min[i] = min(x_min[i], x[i])
            x_max[i] = max(x_max[i], x[i])
        g += 1
        if probe.lyap:
            slot = renorm_slot(g, probe.renorm_every, probe.transient_steps, probe.total_steps)
            if slot > -2:
                renorm(x[:n_ref], v[:n_ref], x[n_ref:], v[n_ref:], probe.logs, slot, probe.d0,
                       probe.dirc, probe.dirs, probe.scale)
                _scale_ring(buf_x, buf_v, n_ref, probe.scale)
    if probe.reanchor and kin == m - 1:  # a period ends: the phase re-anchored exactly
        for i in range(n_rows):
            c[i] = probe.anchor_c
            s[i] = probe.anchor_s


def _make_probed(p_mode, q_mode):
    # the env kernel's steps 1, 3 and 4 (dwo_env.core), step 2 with the probe's records; the
    # closure holds ints only (compiled as constants, part of numba's cache key)
    def closed_loop_probed_step(actions, physics, task, state, rows, obs, probe):
        tk = task[0]
        bad = hold(actions, tk.u_max, state, rows)
        if bad:
            return refused(bad)
        ph = physics[0]
        if p_mode == RUN_TIME:
            probed_interval(state, probe, ph, tk.h, tk.substeps, ph.p_mode, ph.q_mode)
        else:
            probed_interval(state, probe, ph, tk.h, tk.substeps, p_mode, q_mode)
        energies(physics, state, p_mode, q_mode, False)
        return finish(physics, task, state, rows, obs, np.int64(q_mode), np.bool_(False))
    return closed_loop_probed_step


@functools.lru_cache(maxsize=None)
def _compiled_probed(p_mode: int, q_mode: int):
    return njit(cache=True)(_make_probed(p_mode, q_mode))


def probed_kernel(p_mode: int, q_mode: int):
    """The compiled ``closed_loop_probed_step(actions, physics, task, state, rows, obs, probe)``:
    the env's step ([`dwo_env.core.closed_loop_kernel`][dwo_env.core.closed_loop_kernel]'s
    arguments and result) for rows in lockstep and one physics row, with the records of the
    `Probe` ``probe`` between the RK4 substeps and the phase re-anchored at period ends. Modes
    as [`dwo_env.dynamics.kernel_modes`][dwo_env.dynamics.kernel_modes] specialises them."""
    return _compiled_probed(*kernel_modes(p_mode, q_mode))
