"""Tangent-space kernels (private): one RK4 step with its stage Jacobians and the RK4 step of a
tangent vector, shared by the Lyapunov spectrum (`tangent_run`, used by
[`analysis.lyapunov.lyapunov_spectrum`][analysis.lyapunov.lyapunov_spectrum]) and the periodic-orbit tangent map
([`analysis.periodic_orbits`][analysis.periodic_orbits]). Smooth vector field only: p >= 1 (the callers refuse p < 1, dry friction p = 0 included, whose
``sgn(v)`` jump the Jacobian misses), q >= 2.

Short names: ``alpha, p, q, delta, gamma, mu`` are the [`dwo_env.OscillatorParams`][dwo_env.params.OscillatorParams] fields;
``pm, qm`` the power modes of p and q - 1 ([`dwo_env.dynamics.power_mode`][dwo_env.dynamics.power_mode]); ``h`` the RK4
step, ``hh = h/2``, ``h6 = h/6``; ``c, cm, ce`` the forcing phase cosines at t, t + h/2, t + h;
``jkx, jkv`` (k = 1..4) the Jacobian row ``(dv'/dx, dv'/dv)`` at RK4 stage k.
"""

from __future__ import annotations

import math

from numba import njit

from dwo_env.dynamics import accel, stage_phases

from ._probe import renorm_slot


@njit(cache=True, inline="always")
def _jac(x, v, ph):
    """Non-trivial row of the Jacobian: (dv'/dx, dv'/dv), smooth case p >= 1, q >= 2."""
    alpha, p, q, delta, gamma = ph.alpha, ph.p, ph.q, ph.delta, ph.gamma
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
def rk4_stage_jacobians(x, v, c, cm, ce, h, ph, pm, qm):
    """One RK4 step of the state exactly as [`dwo_env.dynamics.rk4`][dwo_env.dynamics.rk4] (u = 0; phase cosines
    ``c, cm, ce`` at t, t + h/2, t + h) and the Jacobian rows ``(dv'/dx, dv'/dv)`` at its four
    stage states, for the tangent stages `tangent_step` (physics record ``ph``; the stages are
    written out here because the Jacobians need the stage states, which the one RK4 step does
    not return: [`dwo_env.dynamics.accel`][dwo_env.dynamics.accel] in the same order, so the state
    is bitwise the same). Returns
    ``x, v, j1x, j1v, j2x, j2v, j3x, j3v, j4x, j4v``."""
    hh = 0.5 * h
    h6 = h / 6.0
    k1x = v
    k1v = accel(x, v, c, 0.0, ph, pm, qm)
    j1x, j1v = _jac(x, v, ph)
    x2 = x + hh * k1x
    k2x = v + hh * k1v
    k2v = accel(x2, k2x, cm, 0.0, ph, pm, qm)
    j2x, j2v = _jac(x2, k2x, ph)
    x3 = x + hh * k2x
    k3x = v + hh * k2v
    k3v = accel(x3, k3x, cm, 0.0, ph, pm, qm)
    j3x, j3v = _jac(x3, k3x, ph)
    x4 = x + h * k3x
    k4x = v + h * k3v
    k4v = accel(x4, k4x, ce, 0.0, ph, pm, qm)
    j4x, j4v = _jac(x4, k4x, ph)
    return (x + h6 * (k1x + 2.0 * (k2x + k3x) + k4x), v + h6 * (k1v + 2.0 * (k2v + k3v) + k4v),
            j1x, j1v, j2x, j2v, j3x, j3v, j4x, j4v)


@njit(cache=True)
def tangent_run(z, Q, physics, h, c0, s0, g0, nper, spp, R, ktrp, ktot, logs, div):
    """State ``z = [x, v]`` and tangent vectors ``Q`` (columns) over ``nper`` periods, in place.

    The tangent vectors follow the RK4 stages of the state (so they are the exact derivative of
    the RK4 step map); after each renormalisation step (see `analysis._probe.renorm_slot`) they are
    re-orthonormalised by Gram-Schmidt and, when recorded, ``logs[slot] = ln|R_ii|``. ``div[0]``
    accumulates the integral of the divergence ``-alpha*p*|v|^(p-1)`` over the averaging window
    with the RK4 weights (h/6, h/3, h/3, h/6).

    Arguments: ``z`` (2,) state; ``Q`` (2, 2) tangent vectors; ``physics`` a
    [`dwo_env.dynamics.PHYSICS_DTYPE`][dwo_env.dynamics] array (row 0 and its
    power modes); ``h`` RK4 step; ``c0, s0`` forcing phase (cos, sin) at every period start;
    ``g0`` global step of the first step (a period start); ``nper`` periods to advance; ``spp``
    RK4 steps per period; ``R`` steps between renormalisations; ``ktrp`` transient periods;
    ``ktot`` all steps of the run; ``logs`` (n_logs, 2) and ``div`` (1,) outputs.
    """
    ph = physics[0]
    pm, qm = ph.p_mode, ph.q_mode
    w = ph.omega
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
            cm, _, ce, se = stage_phases(c, s, ch, sh)
            x, v, j1x, j1v, j2x, j2v, j3x, j3v, j4x, j4v = rk4_stage_jacobians(
                x, v, c, cm, ce, h, ph, pm, qm)
            # tangent stages (d/dt a = b, d/dt b = jx a + jv b)
            a1, b1 = tangent_step(a1, b1, hh, h, h6, j1x, j1v, j2x, j2v, j3x, j3v, j4x, j4v)
            a2, b2 = tangent_step(a2, b2, hh, h, h6, j1x, j1v, j2x, j2v, j3x, j3v, j4x, j4v)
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
def tangent_step(a, b, hh, h, h6, j1x, j1v, j2x, j2v, j3x, j3v, j4x, j4v):
    """One RK4 step of the tangent vector ``(a, b)`` (``a' = b, b' = jx*a + jv*b``) with the stage
    Jacobian rows of `rk4_stage_jacobians`; ``hh, h, h6`` = h/2, h, h/6."""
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

