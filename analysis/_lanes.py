"""Numba lane kernels of the open-loop chaos diagnostics (private). The drivers of
`analysis._drivers` size the arguments and call them; the tangent-space kernels are in
`analysis._tangent`; the closed loop runs the probed kernel of `analysis._probe` (the env's step
parts of [`dwo_env.core`][dwo_env.core] around its own substep loop).

Conventions shared by every kernel here
---------------------------------------
* One RK4 step is [`dwo_env.dynamics.rk4`][dwo_env.dynamics.rk4], the env's step, so a trajectory
  computed here is the env's trajectory up to the forcing phase (see below). The lane loops are
  written here, not through [`dwo_env.dynamics.advance`][dwo_env.dynamics.advance]: each lane has
  its own physics (per-lane arrays, read as a [`dwo_env.dynamics.Physics`][dwo_env.dynamics.Physics]
  tuple per lane), a companion advanced in the same iteration and blocks for ``prange``.
* Time starts at ``t0`` (0 unless a basin grid starts at another phase) and is cut into forcing
  periods of ``spp`` RK4 steps (``h = T/spp``). At every period start the forcing phase is
  re-anchored exactly, ``(cos, sin)(omega*t0 + 2*pi*k) = (c0, s0)``; inside a period it is
  advanced by the rotation ``(ch, sh) = (cos, sin)(omega*h/2)`` at every RK4 stage, as in the
  env. The phase therefore never drifts (the env rotates on at every RK4 step, across periods,
  without re-anchoring; the two differ by rounding, ~1e-15 per period).
* "Lanes" are independent trajectories advanced together, steps outer, lanes inner, separate
  scalar stores, so LLVM vectorises the lane loop (SIMD). The power modes of the damping and
  restoring terms ([`dwo_env.dynamics.power_mode`][dwo_env.dynamics.power_mode]) and the Lyapunov switch must be
  compile-time constants for that (a run-time branch in the lane loop defeats SIMD): small
  factories (`lanes_kernel`) close over them (mode codes as in
  [`dwo_env.dynamics`][dwo_env.dynamics], 0 the general ``pow`` compiled in; the lanes compile
  every pair they meet and never use ``RUN_TIME``: an open-loop run is long enough to pay for
  a compilation), so numba compiles
  (and caches on disk) one specialisation per combination actually used.
* Lanes are processed in blocks (array views) of at most ``block`` lanes: a block's working set
  stays in L1/L2 and blocks are what ``prange`` distributes in the parallel variants. Blocks do
  not interact, so serial, parallel and any block size give bitwise the same numbers.
* Two-trajectory (Benettin/Wolf) maximal Lyapunov exponent: each reference lane ``(x, v)`` has a
  companion ``(xp, vp)`` at distance ``d0``. After global step ``g`` (steps counted from t0) the
  pair is renormalised when `analysis._probe.renorm_slot` says so: every ``R`` steps during the transient
  (aligns the perturbation, not recorded), once at the end of the transient, then every ``R``
  steps of the averaging window and at its end (recorded: ``logs[slot, lane] = ln(d/d0)``).
  ``lambda_1 = sum(logs) / (averaging time)``. A distance that collapses to exactly 0 (finite-
  time convergence, possible for p < 1) records ``-inf`` and restarts the companion along the
  default direction; a non-finite one records NaN.
* Calls between numba functions stay under 31 arguments (CPython compiles longer calls to
  ``CALL_FUNCTION_EX``, which numba cannot inline); the open-loop kernel's scalars travel in the
  three named tuples `LaneStep`, `LanePhase` and `LaneSchedule`.

Short names used throughout
---------------------------
``alpha, p, q, delta, gamma, mu`` the [`dwo_env.OscillatorParams`][dwo_env.params.OscillatorParams] fields;
``pm, qm`` the power modes of ``p`` and ``q - 1``; ``h`` the RK4 step; ``(c, s)`` the forcing phase (cos, sin)(omega*t), ``(ch, sh)`` its
half-step rotation; ``dh`` the sub-step from a grid point to the Poincare section and ``(dch,
dsh)`` its half-step rotation; ``d0`` the companion's distance and ``(dirc, dirs)`` its restart
direction; ``spp`` RK4 steps per forcing period; ``R`` steps between renormalisations; ``ktrp``
transient periods, ``ktr = ktrp*spp`` transient steps, ``ktot`` all steps of the run; ``nsec``
the grid step of a period after which the section lies (``dh`` further on); ``x, v`` reference
lanes, ``xp, vp`` their companions; ``sx, sv`` section samples; ``logs`` the recorded
``ln(d/d0)``.
"""

from __future__ import annotations

import functools
import math
from typing import Any, NamedTuple

import numpy as np
from numba import njit, prange

from dwo_env.dynamics import Physics, rk4
from dwo_env.dynamics import rotate as _rot

from ._probe import renorm as _renorm
from ._probe import renorm_slot

__all__ = ["lanes_kernel", "LaneStep", "LanePhase", "LaneSchedule"]


class LaneStep(NamedTuple):
    """The RK4 step and the section sub-step with their half-step rotations: floats, or (L,)
    arrays when every lane has its own omega (``own_phase``)."""

    h: Any     #: RK4 step
    ch: Any    #: (cos, sin)(omega*h/2)
    sh: Any
    dh: Any    #: sub-step from the grid point to the section (0 <= dh < h)
    dch: Any   #: (cos, sin)(omega*dh/2)
    dsh: Any


class LanePhase(NamedTuple):
    """The forcing phase at every period start and the companions' distance and restart
    direction."""

    c0: float
    s0: float
    d0: float
    dirc: float
    dirs: float


class LaneSchedule(NamedTuple):
    """Which steps one call advances and when it samples and renormalises."""

    g0: int            #: global step of the call's first step (a period start)
    periods: int       #: periods this call advances
    spp: int           #: RK4 steps per period
    renorm_every: int  #: steps between renormalisations (R)
    transient: int     #: transient periods (ktrp)
    total_steps: int   #: all steps of the run (ktot)
    section_step: int  #: grid step of a period after which the section lies (nsec)


# --------------------------------------------------------------------------- small helpers
@njit(cache=True)
def _sample(x, v, u, c, s, dh, dch, dsh, alpha, p, q, delta, gamma, mu, pm, qm, row, sx, sv):
    """Section sample: the state a sub-step ``dh`` after the grid point (not committed), written
    to ``sx[row], sv[row]``; ``u`` is the force held over the step.

    Per-lane arrays throughout (called once per period, so no SIMD needed); the same [`dwo_env.dynamics.rk4`][dwo_env.dynamics.rk4]
    operations as the lanes kernels, so a sample at ``dh = h`` is bitwise the next grid point.
    """
    for i in range(x.shape[0]):
        if dh[i] > 0.0:
            ph = Physics(alpha[i], p[i], q[i], delta[i], gamma[i], mu[i], 0.0)
            xs, vs, _, _ = rk4(x[i], v[i], c[i], s[i], u[i], dh[i], dch[i], dsh[i], ph, pm, qm)
        else:
            xs = x[i]
            vs = v[i]
        sx[row, i] = xs
        sv[row, i] = vs



# --------------------------------------------------------------------------- open-loop lanes
# Kernel factories: the closures hold ints and bools only (pm, qm, lyap, par), which numba
# compiles as constants and keys its on-disk cache on (a closure over another dispatcher would
# defeat the cache). Each body is written out in full (views of one block, then periods, steps,
# lanes) and calls only rk4 inline: nested inline="always" layers were measured at ~15 s of
# numba IR inlining per specialisation, and numba.literally costs a failed compile attempt per
# call from Python.
def _make_lanes_shared(pm, qm, lyap, par):
    def kernel(x, v, xp, vp, alpha, p, q, delta, gamma, mu, step, phase, schedule,
               logs, sx, sv, xmin, xmax, block):
        _par = par  # noqa: F841 (part of the cache key: serial and parallel compile apart)
        h, ch, sh, dh, dch, dsh = step.h, step.ch, step.sh, step.dh, step.dch, step.dsh
        c0, s0, d0, dirc, dirs = phase.c0, phase.s0, phase.d0, phase.dirc, phase.dirs
        g0, nper, spp, R = schedule.g0, schedule.periods, schedule.spp, schedule.renorm_every
        ktrp, ktot, nsec = schedule.transient, schedule.total_steps, schedule.section_step
        Lt = x.shape[0]
        nb = (Lt + block - 1) // block
        ktr = ktrp * spp
        nstro = sx.shape[0]
        k0 = g0 // spp
        for b in prange(nb):
            lo = b * block
            hi = min(Lt, lo + block)
            bx = x[lo:hi]
            bv = v[lo:hi]
            bxp = xp[lo:hi] if lyap else xp
            bvp = vp[lo:hi] if lyap else vp
            bal = alpha[lo:hi]
            bp = p[lo:hi]
            bq = q[lo:hi]
            bde = delta[lo:hi]
            bga = gamma[lo:hi]
            bmu = mu[lo:hi]
            blogs = logs[:, lo:hi]
            bsx = sx[:, lo:hi]
            bsv = sv[:, lo:hi]
            bmin = xmin[lo:hi]
            bmax = xmax[lo:hi]
            L = hi - lo
            scale = np.empty(L)
            zeros = np.zeros(L)
            g = g0
            for per in range(nper):
                k = k0 + per
                c = c0
                s = s0
                if k == ktrp:
                    for i in range(L):
                        bmin[i] = math.inf
                        bmax[i] = -math.inf
                row = k - ktrp
                for st in range(spp):
                    if st == nsec and row >= 0 and row < nstro:
                        _sample(bx, bv, zeros, np.full(L, c), np.full(L, s), np.full(L, dh),
                                np.full(L, dch), np.full(L, dsh), bal, bp, bq, bde, bga, bmu,
                                np.int64(pm), np.int64(qm), row, bsx, bsv)
                    for i in range(L):
                        ph = Physics(bal[i], bp[i], bq[i], bde[i], bga[i], bmu[i], 0.0)
                        xi, vi, _, _ = rk4(bx[i], bv[i], c, s, 0.0, h, ch, sh, ph, pm, qm)
                        bx[i] = xi
                        bv[i] = vi
                        bmin[i] = min(bmin[i], xi)
                        bmax[i] = max(bmax[i], xi)
                        if lyap:
                            xq, vq, _, _ = rk4(bxp[i], bvp[i], c, s, 0.0, h, ch, sh, ph, pm, qm)
                            bxp[i] = xq
                            bvp[i] = vq
                    c, s = _rot(c, s, ch, sh)
                    g += 1
                    if lyap:
                        slot = renorm_slot(g, R, ktr, ktot)
                        if slot > -2:
                            _renorm(bx, bv, bxp, bvp, blogs, slot, d0, dirc, dirs, scale)
    return kernel


def _make_lanes_own(pm, qm, lyap, par):
    def kernel(x, v, xp, vp, alpha, p, q, delta, gamma, mu, step, phase, schedule,
               logs, sx, sv, xmin, xmax, block):
        _par = par  # noqa: F841
        h, ch, sh, dh, dch, dsh = step.h, step.ch, step.sh, step.dh, step.dch, step.dsh
        c0, s0, d0, dirc, dirs = phase.c0, phase.s0, phase.d0, phase.dirc, phase.dirs
        g0, nper, spp, R = schedule.g0, schedule.periods, schedule.spp, schedule.renorm_every
        ktrp, ktot, nsec = schedule.transient, schedule.total_steps, schedule.section_step
        Lt = x.shape[0]
        nb = (Lt + block - 1) // block
        ktr = ktrp * spp
        nstro = sx.shape[0]
        k0 = g0 // spp
        for b in prange(nb):
            lo = b * block
            hi = min(Lt, lo + block)
            bx = x[lo:hi]
            bv = v[lo:hi]
            bxp = xp[lo:hi] if lyap else xp
            bvp = vp[lo:hi] if lyap else vp
            bal = alpha[lo:hi]
            bp = p[lo:hi]
            bq = q[lo:hi]
            bde = delta[lo:hi]
            bga = gamma[lo:hi]
            bmu = mu[lo:hi]
            bh = h[lo:hi]
            bch = ch[lo:hi]
            bsh = sh[lo:hi]
            bdh = dh[lo:hi]
            bdch = dch[lo:hi]
            bdsh = dsh[lo:hi]
            blogs = logs[:, lo:hi]
            bsx = sx[:, lo:hi]
            bsv = sv[:, lo:hi]
            bmin = xmin[lo:hi]
            bmax = xmax[lo:hi]
            L = hi - lo
            scale = np.empty(L)
            zeros = np.zeros(L)
            c = np.empty(L)
            s = np.empty(L)
            g = g0
            for per in range(nper):
                k = k0 + per
                for i in range(L):
                    c[i] = c0
                    s[i] = s0
                if k == ktrp:
                    for i in range(L):
                        bmin[i] = math.inf
                        bmax[i] = -math.inf
                row = k - ktrp
                for st in range(spp):
                    if st == nsec and row >= 0 and row < nstro:
                        _sample(bx, bv, zeros, c, s, bdh, bdch, bdsh, bal, bp, bq, bde, bga, bmu,
                                np.int64(pm), np.int64(qm), row, bsx, bsv)
                    for i in range(L):
                        ci = c[i]
                        si = s[i]
                        ph = Physics(bal[i], bp[i], bq[i], bde[i], bga[i], bmu[i], 0.0)
                        xi, vi, ce, se = rk4(bx[i], bv[i], ci, si, 0.0, bh[i], bch[i], bsh[i],
                                             ph, pm, qm)
                        if lyap:
                            xq, vq, _, _ = rk4(bxp[i], bvp[i], ci, si, 0.0, bh[i], bch[i], bsh[i],
                                               ph, pm, qm)
                            bxp[i] = xq
                            bvp[i] = vq
                        bx[i] = xi
                        bv[i] = vi
                        c[i] = ce
                        s[i] = se
                        bmin[i] = min(bmin[i], xi)
                        bmax[i] = max(bmax[i], xi)
                    g += 1
                    if lyap:
                        slot = renorm_slot(g, R, ktr, ktot)
                        if slot > -2:
                            _renorm(bx, bv, bxp, bvp, blogs, slot, d0, dirc, dirs, scale)
    return kernel


@functools.lru_cache(maxsize=None)
def lanes_kernel(pm: int, qm: int, lyap: bool, own_phase: bool, parallel: bool):
    """Compiled open-loop lanes kernel for power modes ``(pm, qm)`` (compile-time constants).

    Signature ``kernel(x, v, xp, vp, alpha, p, q, delta, gamma, mu, step, phase, schedule,
    logs, sx, sv, xmin, xmax, block)``, advancing all lanes by ``schedule.periods`` periods in
    place:

    * ``x, v`` (L,) reference states, ``xp, vp`` (L,) their companions (unused unless ``lyap``);
      ``alpha, p, q, delta, gamma, mu`` (L,) per-lane constants (the RK4 step reads them as a
      [`dwo_env.dynamics.Physics`][dwo_env.dynamics.Physics] tuple per lane; its ``omega`` is
      unused here, the phase rotations are ``step``'s).
    * ``step`` a `LaneStep` (floats, or (L,) arrays if ``own_phase``: every lane has its
      own omega), ``phase`` a `LanePhase`, ``schedule`` a `LaneSchedule`.
    * Outputs: ``logs`` (n_logs, L) the recorded ``ln(d/d0)``; ``sx, sv`` (n_strobe, L) the section
      samples of periods ``ktrp + row``; ``xmin, xmax`` (L,) the extremes of x over the averaging
      window. ``block``: lanes per block.

    ``parallel`` distributes the blocks with ``prange`` (bitwise the same results).
    """
    make = _make_lanes_own if own_phase else _make_lanes_shared
    par = bool(parallel)
    return njit(cache=True, parallel=par)(make(int(pm), int(qm), bool(lyap), par))
