"""Numba lane kernels of the chaos diagnostics (private): open-loop lanes, the closed-loop
control interval and their small helpers. The drivers of :mod:`analysis._drivers` size the
arguments and call them; the tangent-space kernels are in :mod:`analysis._tangent`.

Conventions shared by every kernel here
---------------------------------------
* One RK4 step is :func:`dwo_env.dynamics._rk4`, the env's step, so a trajectory computed here
  is the env's trajectory up to the forcing phase (see below).
* Time starts at ``t0`` (0 unless a basin grid starts at another phase) and is cut into forcing
  periods of ``spp`` RK4 steps (``h = T/spp``). At every period start the forcing phase is
  re-anchored exactly, ``(cos, sin)(omega*t0 + 2*pi*k) = (c0, s0)``; inside a period it is
  advanced by the rotation ``(ch, sh) = (cos, sin)(omega*h/2)`` at every RK4 stage, as in the
  env. The phase therefore never drifts (the env rotates by one control interval at a time
  instead; the two differ by rounding, ~1e-15).
* "Lanes" are independent trajectories advanced together, steps outer, lanes inner, separate
  scalar stores, so LLVM vectorises the lane loop (SIMD). The power modes of the damping and
  restoring terms (:func:`dwo_env.dynamics.power_mode`) and the Lyapunov switch must be
  compile-time constants for that (a run-time branch in the lane loop defeats SIMD): small
  factories (:func:`lanes_kernel`, :func:`control_kernel`) close over them, so numba compiles
  (and caches on disk) one specialisation per combination actually used.
* Lanes are processed in blocks (array views) of at most ``block`` lanes: a block's working set
  stays in L1/L2 and blocks are what ``prange`` distributes in the parallel variants. Blocks do
  not interact, so serial, parallel and any block size give bitwise the same numbers.
* Two-trajectory (Benettin/Wolf) maximal Lyapunov exponent: each reference lane ``(x, v)`` has a
  companion ``(xp, vp)`` at distance ``d0``. After global step ``g`` (steps counted from t0) the
  pair is renormalised when :func:`renorm_slot` says so: every ``R`` steps during the transient
  (aligns the perturbation, not recorded), once at the end of the transient, then every ``R``
  steps of the averaging window and at its end (recorded: ``logs[slot, lane] = ln(d/d0)``).
  ``lambda_1 = sum(logs) / (averaging time)``. A distance that collapses to exactly 0 (finite-
  time convergence, possible for p < 1) records ``-inf`` and restarts the companion along the
  default direction; a non-finite one records NaN.
* Calls between numba functions stay under 31 arguments (CPython compiles longer calls to
  ``CALL_FUNCTION_EX``, which numba cannot inline); the open-loop kernel's scalars travel in the
  three tuples documented in :func:`lanes_kernel`.

Short names used throughout
---------------------------
``alpha, p, delta, gamma, mu`` the :class:`dwo_env.OscillatorParams` fields, ``qe = q - 1`` the
restoring exponent (as in :func:`dwo_env.dynamics._rk4`); ``pm, qm`` the power modes of ``p`` and
``qe``; ``h`` the RK4 step; ``(c, s)`` the forcing phase (cos, sin)(omega*t), ``(ch, sh)`` its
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

import numpy as np
from numba import njit, prange

from dwo_env.core import _observation_row
from dwo_env.dynamics import _rk4
from dwo_env.dynamics import _rotate as _rot

__all__ = ["renorm_slot", "lanes_kernel", "control_kernel"]


# --------------------------------------------------------------------------- small helpers
@njit(cache=True, inline="always")
def renorm_slot(g, R, ktr, ktot):
    """Renormalisation after global step ``g``: -2 none, -1 not recorded, j >= 0 into ``logs[j]``.

    ``R``: steps between renormalisations; ``ktr``: transient steps; ``ktot``: all steps.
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
def _renorm(x, v, xp, vp, logs, slot, d0, dirc, dirs, scale):
    """Renormalise every lane's companion to distance d0; ``scale[i]`` gets the factor used."""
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
def _sample(x, v, u, c, s, dh, dch, dsh, alpha, p, qe, delta, gamma, mu, pm, qm, row, sx, sv):
    """Section sample: the state a sub-step ``dh`` after the grid point (not committed), written
    to ``sx[row], sv[row]``; ``u`` is the force held over the step.

    Per-lane arrays throughout (called once per period, so no SIMD needed); the same ``_rk4``
    operations as the lanes kernels, so a sample at ``dh = h`` is bitwise the next grid point.
    """
    for i in range(x.shape[0]):
        if dh[i] > 0.0:
            xs, vs, _, _ = _rk4(x[i], v[i], c[i], s[i], u[i], dh[i], dch[i], dsh[i],
                                alpha[i], p[i], qe[i], delta[i], gamma[i], mu[i], pm, qm)
        else:
            xs = x[i]
            vs = v[i]
        sx[row, i] = xs
        sv[row, i] = vs



# --------------------------------------------------------------------------- open-loop lanes
# Kernel factories: the closures hold ints and bools only (pm, qm, lyap, par), which numba
# compiles as constants and keys its on-disk cache on (a closure over another dispatcher would
# defeat the cache). Each body is written out in full (views of one block, then periods, steps,
# lanes) and calls only _rk4 inline: nested inline="always" layers were measured at ~15 s of
# numba IR inlining per specialisation, and numba.literally costs a failed compile attempt per
# call from Python.
def _make_lanes_shared(pm, qm, lyap, par):
    def kernel(x, v, xp, vp, alpha, p, qe, delta, gamma, mu, step_consts, float_args, int_args,
               logs, sx, sv, xmin, xmax, block):
        _par = par  # noqa: F841 (part of the cache key: serial and parallel compile apart)
        h, ch, sh, dh, dch, dsh = step_consts
        c0, s0, d0, dirc, dirs = float_args
        g0, nper, spp, R, ktrp, ktot, nsec = int_args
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
            bqe = qe[lo:hi]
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
                                np.full(L, dch), np.full(L, dsh), bal, bp, bqe, bde, bga, bmu,
                                pm, qm, row, bsx, bsv)
                    for i in range(L):
                        xi, vi, _, _ = _rk4(bx[i], bv[i], c, s, 0.0, h, ch, sh,
                                            bal[i], bp[i], bqe[i], bde[i], bga[i], bmu[i], pm, qm)
                        bx[i] = xi
                        bv[i] = vi
                        bmin[i] = min(bmin[i], xi)
                        bmax[i] = max(bmax[i], xi)
                        if lyap:
                            xq, vq, _, _ = _rk4(bxp[i], bvp[i], c, s, 0.0, h, ch, sh,
                                                bal[i], bp[i], bqe[i], bde[i], bga[i], bmu[i], pm, qm)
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
    def kernel(x, v, xp, vp, alpha, p, qe, delta, gamma, mu, step_consts, float_args, int_args,
               logs, sx, sv, xmin, xmax, block):
        _par = par  # noqa: F841
        h, ch, sh, dh, dch, dsh = step_consts
        c0, s0, d0, dirc, dirs = float_args
        g0, nper, spp, R, ktrp, ktot, nsec = int_args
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
            bqe = qe[lo:hi]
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
                        _sample(bx, bv, zeros, c, s, bdh, bdch, bdsh, bal, bp, bqe, bde, bga, bmu,
                                pm, qm, row, bsx, bsv)
                    for i in range(L):
                        ci = c[i]
                        si = s[i]
                        xi, vi, ce, se = _rk4(bx[i], bv[i], ci, si, 0.0, bh[i], bch[i], bsh[i],
                                              bal[i], bp[i], bqe[i], bde[i], bga[i], bmu[i], pm, qm)
                        if lyap:
                            xq, vq, _, _ = _rk4(bxp[i], bvp[i], ci, si, 0.0, bh[i], bch[i], bsh[i],
                                                bal[i], bp[i], bqe[i], bde[i], bga[i], bmu[i], pm, qm)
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

    Signature ``kernel(x, v, xp, vp, alpha, p, qe, delta, gamma, mu, step_consts, float_args,
    int_args, logs, sx, sv, xmin, xmax, block)``, advancing all lanes by ``nper`` periods in
    place:

    * ``x, v`` (L,) reference states, ``xp, vp`` (L,) their companions (unused unless ``lyap``);
      ``alpha, p, qe, delta, gamma, mu`` (L,) per-lane constants (``qe = q - 1``).
    * ``step_consts = (h, ch, sh, dh, dch, dsh)``: the RK4 step and the section sub-step with
      their half-step rotations; floats, or (L,) arrays if ``own_phase`` (every lane has its own
      omega).
    * ``float_args = (c0, s0, d0, dirc, dirs)``: the phase (cos, sin) at every period start, the
      companions' distance and restart direction.
    * ``int_args = (g0, nper, spp, R, ktrp, ktot, nsec)``: the global step of the first step (a
      period start), periods to advance, RK4 steps per period, steps between renormalisations,
      transient periods, all steps of the run, the step after which the section lies.
    * Outputs: ``logs`` (n_logs, L) the recorded ``ln(d/d0)``; ``sx, sv`` (n_strobe, L) the section
      samples of periods ``ktrp + row``; ``xmin, xmax`` (L,) the extremes of x over the averaging
      window. ``block``: lanes per block.

    ``parallel`` distributes the blocks with ``prange`` (bitwise the same results).
    """
    make = _make_lanes_own if own_phase else _make_lanes_shared
    par = bool(parallel)
    return njit(cache=True, parallel=par)(make(int(pm), int(qm), bool(lyap), par))


# --------------------------------------------------------------------------- closed loop
def _make_control(pm, qm, lyap):
    def kernel(states, forces, delay_buf, logs, strobe, x_range, traj, obs,
               alpha, p, qe, delta, gamma, mu, h, ch, sh, dh, dch, dsh, d0, dirc, dirs, c0, s0,
               x_bound, v_bound, c, s, target, g, kc, jsec, srow, trow, period_end,
               R, ktr, ktot, nsub, task):
        x = states[0]
        v = states[1]
        xp = states[2]
        vp = states[3]
        u = forces[0]
        up = forces[1]
        xmin = x_range[0]
        xmax = x_range[1]
        N = x.shape[0]
        scale = np.empty(N)
        for st in range(nsub):
            if st == jsec:
                _sample(x, v, u, np.full(N, c), np.full(N, s), np.full(N, dh),
                        np.full(N, dch), np.full(N, dsh), np.full(N, alpha),
                        np.full(N, p), np.full(N, qe), np.full(N, delta), np.full(N, gamma),
                        np.full(N, mu), pm, qm, srow, strobe[0], strobe[1])
            if trow >= 0:
                for i in range(N):
                    traj[0, trow + st, i] = x[i]
                    traj[1, trow + st, i] = v[i]
            for i in range(N):
                xi, vi, _, _ = _rk4(x[i], v[i], c, s, u[i], h, ch, sh,
                                    alpha, p, qe, delta, gamma, mu, pm, qm)
                x[i] = xi
                v[i] = vi
                xmin[i] = min(xmin[i], xi)
                xmax[i] = max(xmax[i], xi)
                if lyap:
                    xq, vq, _, _ = _rk4(xp[i], vp[i], c, s, up[i], h, ch, sh,
                                        alpha, p, qe, delta, gamma, mu, pm, qm)
                    xp[i] = xq
                    vp[i] = vq
            c, s = _rot(c, s, ch, sh)
            g += 1
            if lyap:
                slot = renorm_slot(g, R, ktr, ktot)
                if slot > -2:
                    _renorm(x, v, xp, vp, logs, slot, d0, dirc, dirs, scale)
                    _scale_buffers(delay_buf, scale)
        if period_end == 1:
            c = c0
            s = s0
        _buffers_obs(states, delay_buf, obs, kc, c, s, x_bound, v_bound, target, task, lyap)
        return c, s
    return kernel


@njit(cache=True)
def _scale_buffers(delay_buf, scale):
    """Companion ring buffers pulled toward the reference's by the renormalisation factors."""
    for j in range(delay_buf.shape[1]):
        for i in range(delay_buf.shape[2]):
            f = scale[i]
            delay_buf[2, j, i] = delay_buf[0, j, i] + f * (delay_buf[2, j, i] - delay_buf[0, j, i])
            delay_buf[3, j, i] = delay_buf[1, j, i] + f * (delay_buf[3, j, i] - delay_buf[1, j, i])


@njit(cache=True)
def _buffers_obs(states, delay_buf, obs, kc, c, s, xb, vb, tg, task, lyap):
    """Ring buffer and observations after control step ``kc``, written by the env's
    :func:`dwo_env.core._observation_row`.

    ``xb, vb``: the observation bounds of x and v; ``tg``: the commanded well (task jump);
    ``task``: the :data:`dwo_env.tasks.TASKS` code (0 suppress: delayed state, else the target).
    """
    N = states.shape[1]
    m = delay_buf.shape[1]
    j = (kc + 1) % m
    nb = 2 if lyap else 1
    for b in range(nb):
        for i in range(N):
            xi = states[2 * b, i]
            vi = states[2 * b + 1, i]
            xd = delay_buf[2 * b, j, i]
            vd = delay_buf[2 * b + 1, j, i]
            delay_buf[2 * b, j, i] = xi
            delay_buf[2 * b + 1, j, i] = vi
            # the env's own observation writer (one place for the observation layout)
            _observation_row(obs, b * N + i, task, xi, vi, c, s, xd, vd, tg, xb, vb)


@functools.lru_cache(maxsize=None)
def control_kernel(pm: int, qm: int, lyap: bool):
    """Compiled kernel of one control interval of the closed loop (zero-order hold).

    Signature ``kernel(states, forces, delay_buf, logs, strobe, x_range, traj, obs, alpha, p, qe,
    delta, gamma, mu, h, ch, sh, dh, dch, dsh, d0, dirc, dirs, c0, s0, x_bound, v_bound, c, s,
    target, g, kc, jsec, srow, trow, period_end, R, ktr, ktot, nsub, task) -> (c, s)``, arrays in
    place:

    * ``states`` (4, N): x, v of the reference lanes and xp, vp of their companions (if
      ``lyap``); ``forces`` (2, N): the forces held over the interval (reference, companion).
    * ``delay_buf`` (4, m, N): ring buffers of the states at the control instants (the env's
      delayed state), reference and companion; ``obs`` (N or 2N, obs_dim) float32 is filled with
      the observations after the interval, built as ``dwo_env.tasks`` builds them (clipped to
      the observation box ``x_bound, v_bound``, float32), rows N.. for the companions; ``target``
      the commanded well they show (task ``jump``), ``task`` the :data:`dwo_env.tasks.TASKS` code.
    * Physics and step: ``alpha, p, qe, delta, gamma, mu``, ``h, ch, sh``, the section sub-step
      ``dh, dch, dsh``, the companion's ``d0, dirc, dirs`` (module docstring); ``(c, s)`` the
      phase at the interval's start, returned advanced to its end, re-anchored to ``(c0, s0)``
      when ``period_end`` = 1 (the interval ends a forcing period).
    * Schedule: ``g`` the global step of the interval's first RK4 step, ``kc`` the control step,
      ``nsub`` RK4 steps per interval; ``R, ktr, ktot`` as :func:`renorm_slot`. ``jsec`` >= 0
      samples the section before sub-step ``jsec`` into ``strobe[:, srow]`` (-1: none);
      ``trow`` >= 0 records every sub-step start into ``traj[:, trow + st]`` (-1: none).
    * ``x_range`` (2, N): running min and max of x; ``logs`` as in :func:`lanes_kernel`.

    A companion's renormalisation scales its whole ring buffer by the same factor, so the
    perturbation of the delayed state stays consistent (the distance itself is measured in
    (x, v) only; with a policy that ignores the delayed state this is exactly the open loop).
    Called from Python only, so the scalars are plain arguments (no 31-argument limit there).
    """
    return njit(cache=True)(_make_control(int(pm), int(qm), bool(lyap)))
