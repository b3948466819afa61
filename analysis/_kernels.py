"""Numba kernels of the chaos diagnostics and their Python drivers (private; the public API is
in the sibling modules: they validate their arguments with the ``check_*`` helpers here and run
:func:`run_open` or :func:`run_closed`).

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
  ``CALL_FUNCTION_EX``, which numba cannot inline), so scalars travel in tuples::

      fp  = (c0, s0, d0, dirc, dirs)              anchor phase, separation, reset direction
      ip  = (g0, nper, spp, R, ktrp, ktot, nsec)  schedule (g0 = first step, a period start)
      stp = (h, ch, sh, dh, dch, dsh)             RK4 step and section sub-step with their
                                                  half-step rotations: floats, or (L,) arrays
                                                  when every lane has its own omega
"""

from __future__ import annotations

import dataclasses
import functools
import math
import warnings

import numpy as np
from numba import njit, prange

from dwo_env import validation
from dwo_env.dynamics import _accel, _rk4, power_mode
from dwo_env.params import FIELDS, OscillatorParams

__all__ = [
    "renorm_slot",
    "lanes_kernel",
    "control_kernel",
    "tangent_run",
    "msd_kernel",
    "DEFAULT_BLOCK",
]

#: Lanes per block (24 KiB of lane data at 96 B per lane: fits L1).
DEFAULT_BLOCK = 256


# --------------------------------------------------------------------------- small helpers
@njit(cache=True, inline="always")
def _rot(c, s, ch, sh):
    """Phase after one RK4 step: two half-step rotations, the same operations as in ``_rk4``."""
    cm = c * ch - s * sh
    sm = s * ch + c * sh
    return cm * ch - sm * sh, sm * ch + cm * sh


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
def _sample(x, v, u, c, s, dh, dch, dsh, al, p, qe, de, ga, mu, pm, qm, row, sx, sv):
    """Section sample: the state a sub-step ``dh`` after the grid point (not committed).

    Per-lane arrays throughout (called once per period, so no SIMD needed); the same ``_rk4``
    operations as the lanes kernels, so a sample at ``dh = h`` is bitwise the next grid point.
    """
    for i in range(x.shape[0]):
        if dh[i] > 0.0:
            xs, vs, _, _ = _rk4(x[i], v[i], c[i], s[i], u[i], dh[i], dch[i], dsh[i],
                                al[i], p[i], qe[i], de[i], ga[i], mu[i], pm, qm)
        else:
            xs = x[i]
            vs = v[i]
        sx[row, i] = xs
        sv[row, i] = vs


@njit(cache=True, inline="always")
def _clip(y, hi):
    return min(max(y, -hi), hi)


# --------------------------------------------------------------------------- open-loop lanes
# Kernel factories: the closures hold ints and bools only (pm, qm, lyap, par), which numba
# compiles as constants and keys its on-disk cache on (a closure over another dispatcher would
# defeat the cache). Each body is written out in full (views of one block, then periods, steps,
# lanes) and calls only _rk4 inline: nested inline="always" layers were measured at ~15 s of
# numba IR inlining per specialisation, and numba.literally costs a failed compile attempt per
# call from Python.
def _make_lanes_shared(pm, qm, lyap, par):
    def kernel(x, v, xp, vp, al, p, qe, de, ga, mu, stp, fp, ip, logs, sx, sv, xmin, xmax, block):
        _par = par  # noqa: F841 (part of the cache key: serial and parallel compile apart)
        h, ch, sh, dh, dch, dsh = stp
        c0, s0, d0, dirc, dirs = fp
        g0, nper, spp, R, ktrp, ktot, nsec = ip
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
            bal = al[lo:hi]
            bp = p[lo:hi]
            bqe = qe[lo:hi]
            bde = de[lo:hi]
            bga = ga[lo:hi]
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
    def kernel(x, v, xp, vp, al, p, qe, de, ga, mu, stp, fp, ip, logs, sx, sv, xmin, xmax, block):
        _par = par  # noqa: F841
        h, ch, sh, dh, dch, dsh = stp
        c0, s0, d0, dirc, dirs = fp
        g0, nper, spp, R, ktrp, ktot, nsec = ip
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
            bal = al[lo:hi]
            bp = p[lo:hi]
            bqe = qe[lo:hi]
            bde = de[lo:hi]
            bga = ga[lo:hi]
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

    Signature ``kernel(x, v, xp, vp, al, p, qe, de, ga, mu, stp, fp, ip, logs, sx, sv, xmin,
    xmax, block)``: ``(L,)`` states and per-lane constants (``xp, vp`` unused unless ``lyap``),
    the tuples of the module docstring (``stp`` of (L,) arrays if ``own_phase``), outputs
    ``logs`` (n_logs, L) for the recorded ``ln(d/d0)``, ``sx, sv`` (n_strobe, L) for the section
    samples of periods ``ktrp + row``, ``xmin, xmax`` for the extremes of x over the averaging
    window; advances all lanes by ``nper`` periods in place. ``parallel`` distributes the blocks
    with ``prange`` (bitwise the same results).
    """
    make = _make_lanes_own if own_phase else _make_lanes_shared
    par = bool(parallel)
    return njit(cache=True, parallel=par)(make(int(pm), int(qm), bool(lyap), par))


# --------------------------------------------------------------------------- closed loop
# fpar layout (float64): the kernel reads them and writes back the phase (c, s).
F_ALPHA, F_P, F_QE, F_DELTA, F_GAMMA, F_MU, F_H, F_CH, F_SH, F_C, F_S, F_D0, F_DH, F_DCH, \
    F_DSH, F_XB, F_VB, F_TARGET, F_DIRC, F_DIRS, F_C0, F_S0 = range(22)
N_FPAR = 22
# ipar layout (int64)
I_G0, I_R, I_KTR, I_KTOT, I_NSUB, I_KC, I_TASK, I_JSEC, I_SROW, I_TROW, I_END = range(11)
N_IPAR = 11


def _make_control(pm, qm, lyap):
    def kernel(Z, U, BUF, fpar, ipar, logs, strobe, mm, traj, obs):
        al = fpar[F_ALPHA]
        p = fpar[F_P]
        qe = fpar[F_QE]
        de = fpar[F_DELTA]
        ga = fpar[F_GAMMA]
        mu = fpar[F_MU]
        h = fpar[F_H]
        ch = fpar[F_CH]
        sh = fpar[F_SH]
        c = fpar[F_C]
        s = fpar[F_S]
        d0 = fpar[F_D0]
        xb = fpar[F_XB]
        vb = fpar[F_VB]
        tg = fpar[F_TARGET]
        g = ipar[I_G0]
        R = ipar[I_R]
        ktr = ipar[I_KTR]
        ktot = ipar[I_KTOT]
        nsub = ipar[I_NSUB]
        kc = ipar[I_KC]
        task = ipar[I_TASK]
        jsec = ipar[I_JSEC]
        trow = ipar[I_TROW]
        x = Z[0]
        v = Z[1]
        xp = Z[2]
        vp = Z[3]
        u = U[0]
        up = U[1]
        xmin = mm[0]
        xmax = mm[1]
        N = x.shape[0]
        m = BUF.shape[1]
        scale = np.empty(N)
        for st in range(nsub):
            if st == jsec:
                _sample(x, v, u, np.full(N, c), np.full(N, s), np.full(N, fpar[F_DH]),
                        np.full(N, fpar[F_DCH]), np.full(N, fpar[F_DSH]), np.full(N, al),
                        np.full(N, p), np.full(N, qe), np.full(N, de), np.full(N, ga),
                        np.full(N, mu), pm, qm, ipar[I_SROW], strobe[0], strobe[1])
            if trow >= 0:
                for i in range(N):
                    traj[0, trow + st, i] = x[i]
                    traj[1, trow + st, i] = v[i]
            for i in range(N):
                xi, vi, _, _ = _rk4(x[i], v[i], c, s, u[i], h, ch, sh, al, p, qe, de, ga, mu, pm, qm)
                x[i] = xi
                v[i] = vi
                xmin[i] = min(xmin[i], xi)
                xmax[i] = max(xmax[i], xi)
                if lyap:
                    xq, vq, _, _ = _rk4(xp[i], vp[i], c, s, up[i], h, ch, sh,
                                        al, p, qe, de, ga, mu, pm, qm)
                    xp[i] = xq
                    vp[i] = vq
            c, s = _rot(c, s, ch, sh)
            g += 1
            if lyap:
                slot = renorm_slot(g, R, ktr, ktot)
                if slot > -2:
                    _renorm(x, v, xp, vp, logs, slot, d0, fpar[F_DIRC], fpar[F_DIRS], scale)
                    _scale_buffers(BUF, scale)
        if ipar[I_END] == 1:
            c = fpar[F_C0]
            s = fpar[F_S0]
        fpar[F_C] = c
        fpar[F_S] = s
        _buffers_obs(Z, BUF, obs, kc, c, s, xb, vb, tg, task, lyap)
    return kernel


@njit(cache=True)
def _scale_buffers(BUF, scale):
    """Companion ring buffers pulled toward the reference's by the renormalisation factors."""
    for j in range(BUF.shape[1]):
        for i in range(BUF.shape[2]):
            f = scale[i]
            BUF[2, j, i] = BUF[0, j, i] + f * (BUF[2, j, i] - BUF[0, j, i])
            BUF[3, j, i] = BUF[1, j, i] + f * (BUF[3, j, i] - BUF[1, j, i])


@njit(cache=True)
def _buffers_obs(Z, BUF, obs, kc, c, s, xb, vb, tg, task, lyap):
    """Ring buffer and observations after control step ``kc``, exactly as ``dwo_env.tasks``."""
    N = Z.shape[1]
    m = BUF.shape[1]
    j = (kc + 1) % m
    cc = _clip(c, 1.0)
    ss = _clip(s, 1.0)
    nb = 2 if lyap else 1
    for b in range(nb):
        for i in range(N):
            xi = Z[2 * b, i]
            vi = Z[2 * b + 1, i]
            xd = BUF[2 * b, j, i]
            vd = BUF[2 * b + 1, j, i]
            BUF[2 * b, j, i] = xi
            BUF[2 * b + 1, j, i] = vi
            r = b * N + i
            obs[r, 0] = _clip(xi, xb)
            obs[r, 1] = _clip(vi, vb)
            obs[r, 2] = cc
            obs[r, 3] = ss
            if task == 0:
                obs[r, 4] = _clip(xd, xb)
                obs[r, 5] = _clip(vd, vb)
            else:
                obs[r, 4] = tg


@functools.lru_cache(maxsize=None)
def control_kernel(pm: int, qm: int, lyap: bool):
    """Compiled kernel of one control interval of the closed loop (zero-order hold).

    Signature ``kernel(Z, U, BUF, fpar, ipar, logs, strobe, mm, traj, obs)``, all in place:

    * ``Z`` (4, N): x, v of the reference lanes and xp, vp of their companions (if ``lyap``);
      ``U`` (2, N): the forces held over the interval (reference, companion).
    * ``BUF`` (4, m, N): ring buffers of the states at the control instants (the env's delayed
      state), reference and companion; ``obs`` (N or 2N, obs_dim) float32 is filled with the
      observations after the interval, built as ``dwo_env.tasks`` builds them (clipped to the
      observation box, float32), rows N.. for the companions.
    * ``fpar``/``ipar``: scalars, see the ``F_*``/``I_*`` indices; the phase (F_C, F_S) is
      advanced in place. ``I_JSEC`` >= 0 samples the section before sub-step ``I_JSEC`` into
      ``strobe[:, I_SROW]``; ``I_TROW`` >= 0 records every sub-step start into ``traj``.
      ``I_END`` = 1 re-anchors the phase to (F_C0, F_S0) at the end (a period ends).
    * ``mm`` (2, N): running min and max of x; ``logs`` as in :func:`lanes_kernel`.

    A companion's renormalisation scales its whole ring buffer by the same factor, so the
    perturbation of the delayed state stays consistent (the distance itself is measured in
    (x, v) only; with a policy that ignores the delayed state this is exactly the open loop).
    """
    return njit(cache=True)(_make_control(int(pm), int(qm), bool(lyap)))


# --------------------------------------------------------------------------- tangent space
@njit(cache=True, inline="always")
def _jac(x, v, alpha, p, q, delta, gamma):
    """Non-trivial row of the Jacobian: (dv'/dx, dv'/dv), smooth case p >= 1, q >= 2."""
    if q == 2.0:
        ax = 1.0
    else:
        ax = abs(x) ** (q - 2.0)
    if p == 1.0:
        av = 1.0
    else:
        av = abs(v) ** (p - 1.0)
    return -delta - gamma * (q - 1.0) * ax, -alpha * p * av


@njit(cache=True, inline="always")
def rk4_stage_jacobians(x, v, c, cm, ce, h, alpha, p, q, delta, gamma, mu, pm, qm):
    """One RK4 step of the state exactly as :func:`dwo_env.dynamics._rk4` (u = 0; phase cosines
    ``c, cm, ce`` at t, t + h/2, t + h) and the Jacobian rows ``(dv'/dx, dv'/dv)`` at its four
    stage states, for the tangent stages :func:`_tan_step`. Returns
    ``x, v, j1x, j1v, j2x, j2v, j3x, j3v, j4x, j4v``."""
    qe = q - 1.0
    hh = 0.5 * h
    h6 = h / 6.0
    k1x = v
    k1v = _accel(x, v, c, 0.0, alpha, p, qe, delta, gamma, mu, pm, qm)
    j1x, j1v = _jac(x, v, alpha, p, q, delta, gamma)
    x2 = x + hh * k1x
    k2x = v + hh * k1v
    k2v = _accel(x2, k2x, cm, 0.0, alpha, p, qe, delta, gamma, mu, pm, qm)
    j2x, j2v = _jac(x2, k2x, alpha, p, q, delta, gamma)
    x3 = x + hh * k2x
    k3x = v + hh * k2v
    k3v = _accel(x3, k3x, cm, 0.0, alpha, p, qe, delta, gamma, mu, pm, qm)
    j3x, j3v = _jac(x3, k3x, alpha, p, q, delta, gamma)
    x4 = x + h * k3x
    k4x = v + h * k3v
    k4v = _accel(x4, k4x, ce, 0.0, alpha, p, qe, delta, gamma, mu, pm, qm)
    j4x, j4v = _jac(x4, k4x, alpha, p, q, delta, gamma)
    return (x + h6 * (k1x + 2.0 * (k2x + k3x) + k4x), v + h6 * (k1v + 2.0 * (k2v + k3v) + k4v),
            j1x, j1v, j2x, j2v, j3x, j3v, j4x, j4v)


@njit(cache=True)
def tangent_run(z, Q, P, pm, qm, h, c0, s0, g0, nper, spp, R, ktrp, ktot, logs, div):
    """State ``z = [x, v]`` and tangent vectors ``Q`` (columns) over ``nper`` periods, in place.

    The tangent vectors follow the RK4 stages of the state (so they are the exact derivative of
    the RK4 step map); after each renormalisation step (see :func:`renorm_slot`) they are
    re-orthonormalised by Gram-Schmidt and, when recorded, ``logs[slot] = ln|R_ii|``. ``div[0]``
    accumulates the integral of the divergence ``-alpha*p*|v|^(p-1)`` over the averaging window
    with the RK4 weights (h/6, h/3, h/3, h/6).
    """
    alpha, p, q, delta, gamma, mu, w = P[0], P[1], P[2], P[3], P[4], P[5], P[6]
    hh = 0.5 * h
    h6 = h / 6.0
    ch = math.cos(0.5 * w * h)
    sh = math.sin(0.5 * w * h)
    ktr = ktrp * spp
    x = z[0]
    v = z[1]
    a1, b1, a2, b2 = Q[0, 0], Q[1, 0], Q[0, 1], Q[1, 1]
    g = g0
    for per in range(nper):
        c = c0
        s = s0
        for st in range(spp):
            cm = c * ch - s * sh
            sm = s * ch + c * sh
            ce = cm * ch - sm * sh
            se = sm * ch + cm * sh
            x, v, j1x, j1v, j2x, j2v, j3x, j3v, j4x, j4v = rk4_stage_jacobians(
                x, v, c, cm, ce, h, alpha, p, q, delta, gamma, mu, pm, qm)
            # tangent stages (d/dt a = b, d/dt b = jx a + jv b)
            a1, b1 = _tan_step(a1, b1, hh, h, h6, j1x, j1v, j2x, j2v, j3x, j3v, j4x, j4v)
            a2, b2 = _tan_step(a2, b2, hh, h, h6, j1x, j1v, j2x, j2v, j3x, j3v, j4x, j4v)
            if g >= ktr:
                div[0] += h6 * (j1v + 2.0 * (j2v + j3v) + j4v)
            c = ce
            s = se
            g += 1
            slot = renorm_slot(g, R, ktr, ktot)
            if slot > -2:
                n1 = math.sqrt(a1 * a1 + b1 * b1)
                a1 /= n1
                b1 /= n1
                pr = a1 * a2 + b1 * b2
                a2 -= pr * a1
                b2 -= pr * b1
                n2 = math.sqrt(a2 * a2 + b2 * b2)
                a2 /= n2
                b2 /= n2
                if slot >= 0:
                    logs[slot, 0] = math.log(n1)
                    logs[slot, 1] = math.log(n2)
    z[0] = x
    z[1] = v
    Q[0, 0] = a1
    Q[1, 0] = b1
    Q[0, 1] = a2
    Q[1, 1] = b2


@njit(cache=True, inline="always")
def _tan_step(a, b, hh, h, h6, j1x, j1v, j2x, j2v, j3x, j3v, j4x, j4v):
    k1a = b
    k1b = j1x * a + j1v * b
    a2 = a + hh * k1a
    b2 = b + hh * k1b
    k2a = b2
    k2b = j2x * a2 + j2v * b2
    a3 = a + hh * k2a
    b3 = b + hh * k2b
    k3a = b3
    k3b = j3x * a3 + j3v * b3
    a4 = a + h * k3a
    b4 = b + h * k3b
    k4a = b4
    k4b = j4x * a4 + j4v * b4
    return (a + h6 * (k1a + 2.0 * (k2a + k3a) + k4a),
            b + h6 * (k1b + 2.0 * (k2b + k3b) + k4b))


# --------------------------------------------------------------------------- 0-1 test
@njit(cache=True)
def msd_kernel(pr, qr, ncut, out):
    """Mean square displacement ``out[k, n-1] = mean_j |z_k(j+n) - z_k(j)|^2``, n = 1..ncut.

    ``pr, qr`` (n_c, N): the translation variables p_c, q_c for each c; the mean runs over the
    ``N - n`` available pairs.
    """
    nc, N = pr.shape
    for k in range(nc):
        for n in range(1, ncut + 1):
            acc = 0.0
            for j in range(N - n):
                dp = pr[k, j + n] - pr[k, j]
                dq = qr[k, j + n] - qr[k, j]
                acc += dp * dp + dq * dq
            out[k, n - 1] = acc / (N - n)


# =========================================================================== Python drivers
# The public functions (lyapunov.py, poincare.py, bifurcation.py, basins.py, zero_one.py) validate
# their arguments with the helpers below and run one of two drivers: run_open (lanes, no policy,
# all in numba) or run_closed (a Python loop over control steps: one batched policy call, then
# one numba call that integrates the interval for all lanes).

#: Serial RK4 cost per lane-step used to size progress-bar chunks (seconds, measured ~7 ns).
_STEP_COST = 8e-9
#: Show a progress bar (progress=None) when a run is estimated to take longer than this.
PROGRESS_AFTER_S = 3.0
#: Auto-parallel (parallel=None) from this many lanes on (smaller batches stay serial).
PARALLEL_MIN_LANES = 128


def check_params(params) -> OscillatorParams:
    if not isinstance(params, OscillatorParams):
        raise ValueError(f"params must be an OscillatorParams, got {type(params).__name__}")
    return params


def check_int(name: str, value, minimum: int) -> int:
    """An integer ``>= minimum`` (an integral float too); ``ValueError`` otherwise (lenient
    :func:`dwo_env.validation.check_int`)."""
    return validation.check_int(name, value, low=minimum, lenient=True)


def check_float(name: str, value, *, positive: bool = False) -> float:
    """A finite real (``> 0`` with ``positive``); ``ValueError`` otherwise (lenient
    :func:`dwo_env.validation.check_float`)."""
    return validation.check_float(name, value, low=0.0 if positive else -math.inf,
                                  low_open=positive, lenient=True)


def check_states(x0, v0) -> tuple[np.ndarray, np.ndarray, bool]:
    """``(x0s, v0s, scalar)``: 1-D float64 copies, broadcast together, finite."""
    scalar = np.ndim(x0) == 0 and np.ndim(v0) == 0
    try:
        xa = np.atleast_1d(np.asarray(x0, dtype=np.float64))
        va = np.atleast_1d(np.asarray(v0, dtype=np.float64))
    except (TypeError, ValueError):
        raise ValueError(f"x0, v0 must be real numbers or 1-D arrays, got {x0!r}, {v0!r}") from None
    if xa.ndim != 1 or va.ndim != 1:
        raise ValueError(f"x0 and v0 must be scalars or 1-D arrays, got shapes {xa.shape}, {va.shape}")
    try:
        xa, va = np.broadcast_arrays(xa, va)
    except ValueError:
        raise ValueError(f"x0 (shape {xa.shape}) and v0 (shape {va.shape}) do not broadcast") from None
    if xa.size == 0:
        raise ValueError("x0 and v0 are empty: give at least one initial condition")
    for name, a in (("x0", xa), ("v0", va)):
        if not np.all(np.isfinite(a)):
            raise ValueError(f"{name} must be finite, got {a[~np.isfinite(a)][:3]}")
    return np.ascontiguousarray(xa, dtype=np.float64).copy(), \
        np.ascontiguousarray(va, dtype=np.float64).copy(), scalar


def check_schedule(transient_periods, periods, steps_per_period, renorm_every=None):
    """Validated ``(transient, periods, spp, R)``; ``R`` defaults to one forcing period."""
    tr = check_int("transient_periods", transient_periods, 0)
    n = check_int("periods", periods, 1)
    spp = check_int("steps_per_period", steps_per_period, 4)
    R = spp if renorm_every is None else check_int("renorm_every", renorm_every, 1)
    return tr, n, spp, R


def check_d0(d0, default: float) -> float:
    if d0 is None:
        return default
    d0 = check_float("d0", d0, positive=True)
    if d0 >= 1e-2:
        raise ValueError(f"d0={d0!r} is out of range: allowed 0 < d0 < 1e-2 (the perturbation must "
                         "stay small against the attractor)")
    return d0


def section_offset(phase, spp: int) -> tuple[int, float]:
    """``(nsec, frac)``: the section ``t = phase/omega + kT`` lies ``nsec + frac`` steps into a period."""
    phase = check_float("phase", phase)
    if not 0.0 <= phase < 2.0 * math.pi:
        raise ValueError(f"phase={phase!r} is out of range: allowed 0 <= phase < 2*pi (radians of "
                         "the forcing, omega*t mod 2*pi)")
    pos = phase / (2.0 * math.pi) * spp
    nsec = int(math.floor(pos))
    frac = pos - nsec
    if frac < 1e-9:
        frac = 0.0
    elif frac > 1.0 - 1e-9:
        nsec, frac = nsec + 1, 0.0
    if nsec >= spp:
        nsec = spp - 1
        frac = 1.0
    return nsec, frac


def directions(n: int, seed) -> tuple[np.ndarray, np.ndarray]:
    """Unit initial perturbation directions: (1, 1)/sqrt(2) for seed None, else random angles."""
    if seed is None:
        return np.full(n, DEFAULT_DIR), np.full(n, DEFAULT_DIR)
    th = np.random.default_rng(seed).uniform(0.0, 2.0 * math.pi, n)
    return np.cos(th), np.sin(th)


DEFAULT_DIR = math.sqrt(0.5)


@dataclasses.dataclass
class LaneParams:
    """Per-lane physical constants (arrays of length L) and the kernels' power modes."""

    alpha: np.ndarray
    p: np.ndarray
    q: np.ndarray
    delta: np.ndarray
    gamma: np.ndarray
    mu: np.ndarray
    omega: np.ndarray
    pm: int
    qm: int

    @property
    def n(self) -> int:
        return self.alpha.shape[0]

    @property
    def own_phase(self) -> bool:
        return not bool(np.all(self.omega == self.omega[0]))


def lane_params(params: OscillatorParams, n: int = 1, name: str | None = None, values=None) -> LaneParams:
    """``n`` lanes of ``params``, or one lane per ``values`` of the field ``name`` (validated)."""
    if name is None:
        cols = {f: np.full(n, getattr(params, f), dtype=np.float64) for f in FIELDS}
    else:
        if not isinstance(name, str) or name not in FIELDS:
            raise ValueError(f"name={name!r} is not an OscillatorParams field: allowed {FIELDS}")
        try:
            vals = np.asarray(values, dtype=np.float64)
        except (TypeError, ValueError):
            raise ValueError(f"values must be a 1-D array of numbers, got {values!r}") from None
        if vals.ndim != 1 or vals.size == 0:
            raise ValueError(f"values must be a non-empty 1-D array, got shape {vals.shape}")
        for val in vals:  # validates each value (ValueError names the field and its range)
            params.replace(**{name: float(val)})
        cols = {f: np.full(vals.size, getattr(params, f), dtype=np.float64) for f in FIELDS}
        cols[name] = vals.copy()
    p, q = cols["p"], cols["q"]
    pm = power_mode(float(p[0])) if np.all(p == p[0]) else 0
    qm = power_mode(float(q[0]) - 1.0) if np.all(q == q[0]) else 0
    return LaneParams(cols["alpha"], p, q, cols["delta"], cols["gamma"], cols["mu"], cols["omega"], pm, qm)


@dataclasses.dataclass
class Run:
    """What a driver returns (arrays over lanes; ``logs`` rows are renormalisations)."""

    logs: np.ndarray          # (n_logs, L) ln(d/d0) of the averaging window
    sx: np.ndarray            # (n_strobe, L) section samples
    sv: np.ndarray
    x_min: np.ndarray         # (L,) over the averaging window
    x_max: np.ndarray
    h: np.ndarray             # (L,) RK4 step
    n_avg_steps: int          # RK4 steps in the averaging window
    renorm_every: int
    x: np.ndarray             # (L,) final reference states
    v: np.ndarray
    u_rms: np.ndarray | None = None        # closed loop: RMS force over the averaging window
    at_limit: np.ndarray | None = None     # fraction of control steps with |a| >= 1 (clipped a)
    clipped: np.ndarray | None = None      # fraction with |a| > 1 before clipping
    u_abs_max: np.ndarray | None = None
    traj: np.ndarray | None = None         # (2, n_rec, L) states at every RK4 step (closed driver)
    u_traj: np.ndarray | None = None       # (n_rec, L) force held over each recorded step

    @property
    def lam(self) -> np.ndarray:
        """lambda_1 per lane: sum of ln(d/d0) over the averaging time.

        Each lane is summed on its own (pairwise, over a contiguous row), so a lane's value does
        not depend on how many lanes ran with it.
        """
        return np.ascontiguousarray(self.logs.T).sum(axis=1) / (self.n_avg_steps * self.h)

    def stderr(self, nblocks: int = 10) -> np.ndarray:
        """Batch-means standard error of lambda_1 per lane (``nblocks`` blocks of renormalisations).

        NaN when there are fewer than ``2*nblocks`` renormalisations. Blocks of one forcing period
        or more are close to independent for a chaotic attractor; for regular motion the
        increments are nearly constant and the error is tiny.
        """
        n = self.logs.shape[0]
        L = self.logs.shape[1]
        if n < 2 * nblocks:
            return np.full(L, np.nan)
        per = n // nblocks
        used = self.logs[: per * nblocks].reshape(nblocks, per, L)
        t_block = per * self.renorm_every * self.h
        lam_b = used.sum(axis=1) / t_block[None, :]
        return lam_b.std(axis=0, ddof=1) / math.sqrt(nblocks)

    def history(self) -> tuple[np.ndarray, np.ndarray]:
        """``(t, running)``: averaging time after each renormalisation and the running estimate."""
        n = self.logs.shape[0]
        steps = np.minimum((np.arange(n) + 1) * self.renorm_every, self.n_avg_steps)
        t = steps[:, None] * self.h[None, :]
        return t, np.cumsum(self.logs, axis=0) / t


def n_logs(n_avg_steps: int, R: int) -> int:
    return -(-n_avg_steps // R)


def _progress_bar(progress, est_s: float, total: int, desc: str):
    show = est_s > PROGRESS_AFTER_S if progress is None else bool(progress)
    if not show:
        return None
    from tqdm.auto import tqdm

    return tqdm(total=total, desc=desc, unit="period", leave=False)


def warn_non_finite(x: np.ndarray, what: str) -> None:
    bad = ~np.isfinite(x)
    if np.any(bad):
        warnings.warn(f"{int(bad.sum())} of {bad.size} {what} became non-finite (the trajectory "
                      "escaped); their results are NaN", RuntimeWarning, stacklevel=3)


def run_open(lp: LaneParams, x0: np.ndarray, v0: np.ndarray, *, transient: int, periods: int,
             spp: int, lyap: bool, d0: float = 1e-8, R: int | None = None, dirc=None, dirs=None,
             n_strobe: int = 0, nsec: int = 0, frac: float = 0.0, anchor: float = 0.0,
             progress=None, parallel=None, desc: str = "integrating",
             block: int | None = None) -> Run:
    """Open-loop lanes (u = 0): integrate, record sections, two-trajectory logs; all in numba."""
    L = lp.n
    R = spp if R is None else R
    x = x0.copy()
    v = v0.copy()
    if lyap:
        dc = np.full(L, DEFAULT_DIR) if dirc is None else dirc
        ds = np.full(L, DEFAULT_DIR) if dirs is None else dirs
        xp = x + d0 * dc
        vp = v + d0 * ds
    else:
        xp = np.empty(0)
        vp = np.empty(0)
    own = lp.own_phase
    T = 2.0 * math.pi / lp.omega
    h = T / spp
    chv = np.cos(0.5 * lp.omega * h)
    shv = np.sin(0.5 * lp.omega * h)
    dhv = frac * h
    dchv = np.cos(0.5 * lp.omega * dhv)
    dshv = np.sin(0.5 * lp.omega * dhv)
    if own:
        stp = (h, chv, shv, dhv, dchv, dshv)
    else:
        stp = (float(h[0]), float(chv[0]), float(shv[0]), float(dhv[0]), float(dchv[0]),
               float(dshv[0]))
    navg = periods * spp
    ktot = (transient + periods) * spp
    logs = np.zeros((n_logs(navg, R) if lyap else 0, L))
    sx = np.zeros((n_strobe, L))
    sv = np.zeros((n_strobe, L))
    xmin = np.full(L, math.inf)
    xmax = np.full(L, -math.inf)
    if parallel is None:
        from numba import get_num_threads

        parallel = L >= PARALLEL_MIN_LANES and get_num_threads() > 1
    if block is None:
        if parallel:
            from numba import get_num_threads

            block = max(32, min(DEFAULT_BLOCK, -(-L // get_num_threads())))
        else:
            block = DEFAULT_BLOCK
    kern = lanes_kernel(lp.pm, lp.qm, bool(lyap), own, bool(parallel))
    total = transient + periods
    per_period = L * spp * (2 if lyap else 1) * _STEP_COST
    est = per_period * total
    chunk = max(1, min(total, int(0.25 / max(per_period, 1e-12)))) if est > PROGRESS_AFTER_S else total
    bar = _progress_bar(progress, est, total, desc)
    if bar is not None:
        chunk = max(1, min(chunk, total // 20 or 1))
    fp = (math.cos(anchor), math.sin(anchor), float(d0), DEFAULT_DIR, DEFAULT_DIR)
    qe = lp.q - 1.0
    try:
        k = 0
        while k < total:
            nper = min(chunk, total - k)
            ip = (k * spp, nper, spp, R, transient, ktot, nsec)
            kern(x, v, xp, vp, lp.alpha, lp.p, qe, lp.delta, lp.gamma, lp.mu, stp, fp, ip,
                 logs, sx, sv, xmin, xmax, block)
            k += nper
            if bar is not None:
                bar.update(nper)
    finally:
        if bar is not None:
            bar.close()
    return Run(logs=logs, sx=sx, sv=sv, x_min=xmin, x_max=xmax, h=np.asarray(h, dtype=np.float64),
               n_avg_steps=navg, renorm_every=R, x=x, v=v)


def _actions(policy, obs: np.ndarray) -> np.ndarray:
    """The policy's normalized actions for the rows of ``obs``, as float64 (rows,)."""
    n = obs.shape[0]
    a = np.asarray(policy(obs.copy()), dtype=np.float64)  # a copy: the buffer is reused
    if a.shape == (n, 1):
        a = a[:, 0]
    elif a.shape != (n,):
        raise ValueError(f"policy returned an array of shape {a.shape} for {n} observations; "
                         f"expected ({n}, 1) (one normalized action per row)")
    if not np.all(np.isfinite(a)):
        raise ValueError("policy returned a non-finite action; allowed: finite numbers (clipped to "
                         "[-1, 1] as in the env)")
    return a


def run_closed(params: OscillatorParams, x0: np.ndarray, v0: np.ndarray, *, transient: int,
               periods: int, spp: int, policy, control, lyap: bool, d0: float = 1e-4,
               R: int | None = None, dirc=None, dirs=None, n_strobe: int = 0, nsec: int = 0,
               frac: float = 0.0, record: bool = False, progress=None,
               desc: str = "closed loop") -> Run:
    """Closed loop with zero-order hold, as the env: a Python loop over control steps.

    ``policy`` (normalized actions, or None for u = 0) is called once per control step on the
    float32 observations of all reference lanes and (if ``lyap``) their companions; the force
    ``u = u_max*clip(a, -1, 1)`` is held over the ``spp/control_steps_per_period`` RK4 steps of
    the interval. ``control`` is a :class:`analysis.policies.ControlSettings`.
    """
    from dwo_env import tasks
    from dwo_env.dynamics import modes

    m = control.control_steps_per_period
    if spp % m:
        raise ValueError(f"steps_per_period={spp} must be a multiple of control_steps_per_period={m} "
                         "(each control interval is integrated by a whole number of RK4 steps)")
    nsub = spp // m
    R = spp if R is None else R
    N = x0.shape[0]
    P = params.as_array()
    pm, qm = modes(P)
    T = params.period
    h = T / spp
    w = params.omega
    Z = np.zeros((4, N))
    Z[0] = x0
    Z[1] = v0
    if lyap:
        dc = np.full(N, DEFAULT_DIR) if dirc is None else dirc
        ds = np.full(N, DEFAULT_DIR) if dirs is None else dirs
        Z[2] = x0 + d0 * dc
        Z[3] = v0 + d0 * ds
    U = np.zeros((2, N))
    BUF = np.empty((4, m, N))
    for r in range(4):
        BUF[r] = Z[r]
    task_code = tasks.TASKS[control.task]
    rows = 2 * N if lyap else N
    obs = np.empty((rows, tasks.OBS_DIM[control.task]), dtype=np.float32)
    target0 = float(control.target_well)
    cs = control.command_steps

    def target_at(k):
        return target0 if (k // cs) % 2 == 0 else -target0

    xs0 = np.concatenate([Z[0], Z[2]]) if lyap else Z[0].copy()
    vs0 = np.concatenate([Z[1], Z[3]]) if lyap else Z[1].copy()
    tasks.write_obs(task_code, xs0, vs0, np.ones(rows), np.zeros(rows), xs0, vs0,
                    np.full(rows, target_at(0)), control.x_bound, control.v_bound, obs)
    fpar = np.zeros(N_FPAR)
    fpar[F_ALPHA:F_MU + 1] = [P[0], P[1], P[2] - 1.0, P[3], P[4], P[5]]
    fpar[F_H] = h
    fpar[F_CH] = math.cos(0.5 * w * h)
    fpar[F_SH] = math.sin(0.5 * w * h)
    fpar[F_C0], fpar[F_S0] = 1.0, 0.0
    fpar[F_D0] = d0
    dh = frac * h
    fpar[F_DH] = dh
    fpar[F_DCH] = math.cos(0.5 * w * dh)
    fpar[F_DSH] = math.sin(0.5 * w * dh)
    fpar[F_XB] = control.x_bound
    fpar[F_VB] = control.v_bound
    fpar[F_DIRC] = fpar[F_DIRS] = DEFAULT_DIR
    ipar = np.zeros(N_IPAR, dtype=np.int64)
    ipar[I_R] = R
    ipar[I_KTR] = transient * spp
    ipar[I_KTOT] = (transient + periods) * spp
    ipar[I_NSUB] = nsub
    ipar[I_TASK] = task_code
    navg = periods * spp
    logs = np.zeros((n_logs(navg, R) if lyap else 0, N))
    strobe = np.zeros((2, n_strobe, N))
    mm = np.empty((2, N))
    mm[0] = math.inf
    mm[1] = -math.inf
    n_rec = navg + 1 if record else 0
    traj = np.zeros((2, n_rec, N))
    u_traj = np.zeros((n_rec, N)) if record else None
    kern = control_kernel(pm, qm, bool(lyap))
    u_max = float(control.u_max)
    sum_u2 = np.zeros(N)
    n_lim = np.zeros(N)
    n_clip = np.zeros(N)
    u_abs_max = np.zeros(N)
    n_ctrl = 0
    sec_interval, jsec = divmod(nsec, nsub)
    total = transient + periods
    est = total * m * (2e-5 + (2 * N if lyap else N) * nsub * _STEP_COST)
    bar = _progress_bar(progress, est, total, desc)
    try:
        for kc in range(total * m):
            k, kin = divmod(kc, m)
            if kin == 0:
                fpar[F_C], fpar[F_S] = 1.0, 0.0
            if kc == transient * m:
                mm[0] = math.inf
                mm[1] = -math.inf
            avg = k >= transient
            if policy is not None:
                a = _actions(policy, obs)
                ac = np.clip(a, -1.0, 1.0)
                U[0] = u_max * ac[:N]
                if lyap:
                    U[1] = u_max * ac[N:]
                if avg:
                    n_ctrl += 1
                    sum_u2 += U[0] * U[0]
                    n_lim += np.abs(ac[:N]) >= 1.0
                    n_clip += np.abs(a[:N]) > 1.0
                    np.maximum(u_abs_max, np.abs(U[0]), out=u_abs_max)
            row = k - transient
            ipar[I_G0] = kc * nsub
            ipar[I_KC] = kc
            if kin == sec_interval and 0 <= row < n_strobe:
                ipar[I_JSEC] = jsec
                ipar[I_SROW] = row
            else:
                ipar[I_JSEC] = -1
                ipar[I_SROW] = 0
            if record and avg:
                ipar[I_TROW] = row * spp + kin * nsub
                u_traj[row * spp + kin * nsub: row * spp + (kin + 1) * nsub] = U[0]
            else:
                ipar[I_TROW] = -1
            ipar[I_END] = 1 if kin == m - 1 else 0
            fpar[F_TARGET] = target_at(kc + 1)
            kern(Z, U, BUF, fpar, ipar, logs, strobe, mm, traj, obs)
            if bar is not None and kin == m - 1:
                bar.update(1)
    finally:
        if bar is not None:
            bar.close()
    if record:
        traj[0, -1] = Z[0]
        traj[1, -1] = Z[1]
        u_traj[-1] = U[0]
    run = Run(logs=logs, sx=strobe[0], sv=strobe[1], x_min=mm[0], x_max=mm[1],
              h=np.full(N, h), n_avg_steps=navg, renorm_every=R, x=Z[0].copy(), v=Z[1].copy(),
              traj=traj if record else None, u_traj=u_traj)
    if policy is not None and n_ctrl:
        run.u_rms = np.sqrt(sum_u2 / n_ctrl)
        run.at_limit = n_lim / n_ctrl
        run.clipped = n_clip / n_ctrl
        run.u_abs_max = u_abs_max
    else:
        z = np.zeros(N)
        run.u_rms, run.at_limit, run.clipped, run.u_abs_max = z, z.copy(), z.copy(), z.copy()
    return run
