"""Numba kernels of the forced double-well oscillator (no Gymnasium here): the one RK4 step and
the one substep loop that every integrating kernel of the project calls.

    x' = v
    v' = -alpha*sgn(v)|v|^p - delta*x - gamma*sgn(x)|x|^(q-1) + mu*cos(omega*t) + u

Conventions
-----------
* **The physics is one named record** ``ph`` with the fields ``alpha, p, q, delta, gamma, mu,
  omega``: a row of a [`PHYSICS_DTYPE`][dwo_env.dynamics] array
  ([`physics_record`][dwo_env.dynamics.physics_record], which also carries the power modes
  ``p_mode, q_mode``), or a [`Physics`][dwo_env.dynamics.Physics] tuple of the same fields (the
  open-loop lanes, which hold the constants per lane as arrays). Reading a field of the record
  inside the RK4 loop costs nothing against passing the constants as scalars (measured: same
  ns per step, bitwise the same states).
* **Power modes** ``pm`` (damping exponent p) and ``qm`` (restoring exponent q - 1) are the codes
  of [`power_mode`][dwo_env.dynamics.power_mode]: 1..6 select sqrt or integer powers for the
  common exponents (p in {0, 0.5, 1, 1.5, 2, 3}, q in {1, 1.5, 2, 2.5, 3, 4}), 0 the general
  ``pow``. One convention for every kernel factory: a mode code passed to a factory is compiled
  in as a constant (LLVM drops the power branches and vectorises the row loop);
  [`RUN_TIME`][dwo_env.dynamics] (-1) makes the kernel read the modes from the physics
  record at run time (the generic, branchy kernel). [`kernel_modes`][dwo_env.dynamics.kernel_modes]
  is the envs' and the batched kernels' rule: the pairs of ``SPECIALISED_MODES`` compiled in,
  any other pair at run time.
* The damping is written ``copysign(|v|^p, v)``: for p < 1 the textbook form
  ``v*|v|^(p-1)`` is 0*inf = NaN at v = 0. For p = 0 (dry friction) the damping is
  ``alpha*sign(v)`` with sign(0) = 0.
* Fixed-step classical RK4 ([`rk4`][dwo_env.dynamics.rk4]); the control ``u`` is held constant
  over a step (zero-order hold), the forcing is evaluated at the stage times t, t + h/2, t + h.
  The forcing phase ``(c, s) = (cos(omega*t), sin(omega*t))`` is advanced by rotation
  ([`stage_phases`][dwo_env.dynamics.stage_phases]) so no transcendental function is called per
  RK4 stage.
* The substep loop ([`advance`][dwo_env.dynamics.advance]) uses a structure-of-arrays layout (one
  array per state variable) with the loop over rows innermost, so LLVM vectorises it (SIMD) for
  the specialised powers.

Who calls what
--------------
[`advance`][dwo_env.dynamics.advance] (and through it [`rk4`][dwo_env.dynamics.rk4]) is the
substep loop of the batched kernels here ([`batch_kernel`][dwo_env.dynamics.batch_kernel],
[`rk4_batch`][dwo_env.dynamics.rk4_batch]), of the envs' step kernel
([`dwo_env.core.closed_loop_kernel`][dwo_env.core.closed_loop_kernel]: lockstep, own-phase and
per-row paths) and of the closed-loop diagnostics' probed interval (`analysis._probe`, one
substep at a time with its records in between). The variants that remain, each calling
[`rk4`][dwo_env.dynamics.rk4] (or its stages) and written apart for a reason:

* [`integrate`][dwo_env.dynamics.integrate]: one trajectory stored at every step, its phase
  recomputed from ``t_k = t0 + k*h`` at each step (no drift over very long runs);
* the open-loop lanes (`analysis._lanes`): per-lane physics (arrays, so
  [`Physics`][dwo_env.dynamics.Physics] tuples per lane), a companion trajectory advanced in the
  same loop iteration, blocks distributed by ``prange``, the phase re-anchored every period;
* the tangent kernels (`analysis._tangent`, the period-map Jacobian of
  `analysis.periodic_orbits`): they integrate the variational equations too, so they need the
  four stage states, which [`rk4`][dwo_env.dynamics.rk4] does not return; they repeat its stages
  with [`accel`][dwo_env.dynamics.accel] and [`stage_phases`][dwo_env.dynamics.stage_phases]
  (the same operations in the same order, so the state is bitwise the same).

Convergence: RK4 is 4th order for smooth fields (p = 1 or an integer p, q >= 3, ...). For
0 < p < 1 the damping is only Hoelder-continuous at v = 0 and the observed global order drops to
about ``1 + p`` (pinned in ``tests/dwo_env/test_dynamics.py``).
"""

from __future__ import annotations

import functools
import math
from typing import NamedTuple

import numpy as np
from numba import njit

__all__ = [
    "PHYSICS_DTYPE",
    "Physics",
    "physics_record",
    "set_physics_row",
    "RUN_TIME",
    "SPECIALISED_MODES",
    "power_mode",
    "kernel_modes",
    "sgnpow",
    "accel",
    "stage_phases",
    "rotate",
    "rk4",
    "advance",
    "double_well_rhs",
    "double_well_rhs_numpy",
    "rk4_step",
    "integrate",
    "rk4_batch",
    "batch_kernel",
    "simulate",
]

#: One row of oscillator constants (the fields of [`Physics`][dwo_env.dynamics.Physics]) and the
#: power modes ``p_mode``/``q_mode`` of ``sgn(v)|v|^p`` and ``sgn(x)|x|^(q-1)``
#: ([`power_mode`][dwo_env.dynamics.power_mode]).
PHYSICS_DTYPE = np.dtype([
    ("alpha", "f8"), ("p", "f8"), ("q", "f8"), ("delta", "f8"), ("gamma", "f8"), ("mu", "f8"),
    ("omega", "f8"), ("p_mode", "i8"), ("q_mode", "i8"),
])


class Physics(NamedTuple):
    """The oscillator constants as the RK4 step reads them (the fields of a
    [`PHYSICS_DTYPE`][dwo_env.dynamics] row without the modes): a kernel builds one
    from per-lane arrays; numba passes it by value (free after inlining)."""

    alpha: float
    p: float
    q: float
    delta: float
    gamma: float
    mu: float
    omega: float


#: Factory mode argument: read the power modes from the physics record at run time.
RUN_TIME = -1

#: Power-mode pairs compiled as constants by [`kernel_modes`][dwo_env.dynamics.kernel_modes]:
#: LLVM drops the power branches and vectorises the row loop (SIMD). Other pairs use the generic
#: kernel (modes read at run time).
SPECIALISED_MODES = frozenset({(2, 4), (2, 5), (2, 6), (3, 4), (3, 5), (3, 6), (5, 4), (5, 5),
                               (5, 6), (3, 3)})

# Power modes: code -> exponent (see sgnpow).
_MODE_EXPONENTS = {1: 0.0, 2: 0.5, 3: 1.0, 4: 1.5, 5: 2.0, 6: 3.0}


def power_mode(exponent: float) -> int:
    """Integer code of the fast path for ``sgn(y)*|y|^exponent`` (0 = general ``pow``)."""
    for code, e in _MODE_EXPONENTS.items():
        if exponent == e:
            return code
    return 0


def kernel_modes(pm: int, qm: int) -> tuple[int, int]:
    """The modes a kernel factory compiles in for power modes ``(pm, qm)``: the pair itself if it
    is in ``SPECIALISED_MODES``, else ``(RUN_TIME, RUN_TIME)`` (the generic kernel)."""
    key = (int(pm), int(qm))
    return key if key in SPECIALISED_MODES else (RUN_TIME, RUN_TIME)


def physics_record(params, rows: int = 1) -> np.ndarray:
    """A [`PHYSICS_DTYPE`][dwo_env.dynamics] array of ``rows`` copies of ``params``
    (an [`OscillatorParams`][dwo_env.params.OscillatorParams]), power modes included."""
    rec = np.zeros(rows, dtype=PHYSICS_DTYPE)
    set_physics_row(rec, slice(None), params)
    return rec


def set_physics_row(rec: np.ndarray, i, params) -> None:
    """Write ``params`` into row(s) ``i`` of a physics record (modes included)."""
    for name in Physics._fields:
        rec[name][i] = float(getattr(params, name))
    rec["p_mode"][i] = power_mode(float(params.p))
    rec["q_mode"][i] = power_mode(float(params.q) - 1.0)


@njit(cache=True, inline="always")
def sgnpow(y, e, mode):
    """``sgn(y)*|y|^e`` with fast paths selected by ``mode`` (see [`power_mode`][dwo_env.dynamics.power_mode])."""
    if mode == 2:
        return math.copysign(math.sqrt(abs(y)), y)
    elif mode == 3:
        return y
    elif mode == 4:
        return y * math.sqrt(abs(y))
    elif mode == 5:
        return y * abs(y)
    elif mode == 6:
        return y * y * y
    elif mode == 1:
        return float((y > 0.0) - (y < 0.0))
    return math.copysign(abs(y) ** e, y)


@njit(cache=True, inline="always")
def accel(x, v, c, u, ph, pm, qm):
    """Acceleration ``v'`` at ``(x, v)`` with forcing phase cosine ``c = cos(omega*t)``, control
    ``u``, physics record ``ph`` and power modes ``pm, qm``."""
    return (-ph.alpha * sgnpow(v, ph.p, pm) - ph.delta * x - ph.gamma * sgnpow(x, ph.q - 1.0, qm)
            + ph.mu * c + u)


@njit(cache=True, inline="always")
def stage_phases(c, s, ch, sh):
    """The forcing phase at the RK4 stage times t + h/2 and t + h from ``(c, s)`` at t: two
    rotations by ``(ch, sh) = (cos, sin)(omega*h/2)``. Returns ``cm, sm, ce, se``; every RK4
    kernel (state, tangent, phase alone) advances the phase through it."""
    cm = c * ch - s * sh
    sm = s * ch + c * sh
    return cm, sm, cm * ch - sm * sh, sm * ch + cm * sh


@njit(cache=True, inline="always")
def rotate(c, s, ch, sh):
    """The phase one RK4 step on (the end phase of [`stage_phases`][dwo_env.dynamics.stage_phases],
    as in [`rk4`][dwo_env.dynamics.rk4])."""
    _, _, ce, se = stage_phases(c, s, ch, sh)
    return ce, se


@njit(cache=True, inline="always")
def rk4(x, v, c, s, u, h, ch, sh, ph, pm, qm):
    """The one RK4 step: from ``(x, v)`` and phase ``(c, s)`` at t, control ``u`` held, step
    ``h``, ``(ch, sh) = (cos, sin)(omega*h/2)``, physics record ``ph``, power modes ``pm, qm``.
    Returns ``x, v, c, s`` at t + h."""
    hh = 0.5 * h
    cm, _, ce, se = stage_phases(c, s, ch, sh)
    k1x = v
    k1v = accel(x, v, c, u, ph, pm, qm)
    k2x = v + hh * k1v
    k2v = accel(x + hh * k1x, k2x, cm, u, ph, pm, qm)
    k3x = v + hh * k2v
    k3v = accel(x + hh * k2x, k3x, cm, u, ph, pm, qm)
    k4x = v + h * k3v
    k4v = accel(x + h * k3x, k4x, ce, u, ph, pm, qm)
    h6 = h / 6.0
    xn = x + h6 * (k1x + 2.0 * (k2x + k3x) + k4x)
    vn = v + h6 * (k1v + 2.0 * (k2v + k3v) + k4v)
    return xn, vn, ce, se


# not inline="always" (numba-level inlining copies the loop into every caller's IR before
# typing): LLVM inlines it into each kernel all the same, with the callers' constant modes, so
# the kernels run as fast (bench_env, same run) and compile about a quarter faster.
# Callers pass the modes, ``n``, ``lo`` and ``shared`` as run-time types (``np.int64(...)``,
# ``np.bool_(...)``): numba types a constant argument (a closure's mode, a literal 0) as its
# own ``Literal`` type, so each mode pair would compile its own copy of this function (6-8 s
# each); typed as plain int64 and bool it is compiled once, and LLVM still folds the constants
# after inlining (bench_env's ratios, same run; the dumps bitwise)
@njit(cache=True)
def advance(x, v, c, s, u, h, n, ch, sh, ph, pm, qm, lo, hi, shared):
    """The one substep loop: rows ``lo..hi-1`` of ``x, v`` (forcing phase ``c, s``, held
    controls ``u``) advanced by ``n`` RK4 steps of size ``h``, in place.

    Steps outer, rows inner (what LLVM vectorises; separate scalar stores, not a tuple target,
    keep it vectorisable). ``shared``: the rows are in lockstep (one forcing phase, that of row
    ``lo``): the phase is rotated once per step for all rows instead of once per row (the same
    operations, so bitwise the same states) and written back to every row at the end. Every row
    gets exactly the floating point operations of ``n`` successive [`rk4`][dwo_env.dynamics.rk4]
    steps on its own.
    """
    if shared:
        cs = c[lo]
        ss = s[lo]
        for _ in range(n):
            for i in range(lo, hi):
                xi, vi, _, _ = rk4(x[i], v[i], cs, ss, u[i], h, ch, sh, ph, pm, qm)
                x[i] = xi
                v[i] = vi
            cs, ss = rotate(cs, ss, ch, sh)
        for i in range(lo, hi):
            c[i] = cs
            s[i] = ss
    else:
        for _ in range(n):
            for i in range(lo, hi):
                xi, vi, ci, si = rk4(x[i], v[i], c[i], s[i], u[i], h, ch, sh, ph, pm, qm)
                x[i] = xi
                v[i] = vi
                c[i] = ci
                s[i] = si


@njit(cache=True)
def double_well_rhs(t, x, v, u, physics):
    """Vector field ``(x', v')`` at time ``t`` with control ``u`` (reference form, calls cos);
    ``physics`` a [`PHYSICS_DTYPE`][dwo_env.dynamics] array (row 0 and its modes)."""
    ph = physics[0]
    c = math.cos(ph.omega * t)
    return v, accel(x, v, c, u, ph, ph.p_mode, ph.q_mode)


def double_well_rhs_numpy(t, y, params, u=0.0):
    """NumPy twin of [`double_well_rhs`][dwo_env.dynamics.double_well_rhs] for
    ``scipy.integrate.solve_ivp`` (``y = [x, v]``, ``params`` an
    [`OscillatorParams`][dwo_env.params.OscillatorParams])."""
    alpha, p, q, delta, gamma, mu, omega = (float(getattr(params, f)) for f in Physics._fields)
    x, v = y
    damp = np.copysign(np.abs(v) ** p, v) if p > 0 else np.sign(v)
    restore = np.copysign(np.abs(x) ** (q - 1.0), x) if q > 1 else np.sign(x)
    return np.array([v, -alpha * damp - delta * x - gamma * restore + mu * np.cos(omega * t) + u])


@njit(cache=True)
def rk4_step(t, x, v, u, h, physics):
    """One RK4 step of size ``h`` from ``(x, v)`` at time ``t`` with constant control ``u``;
    ``physics`` a [`PHYSICS_DTYPE`][dwo_env.dynamics] array (row 0 and its modes)."""
    ph = physics[0]
    w = ph.omega
    xn, vn, _, _ = rk4(x, v, math.cos(w * t), math.sin(w * t), u, h, math.cos(0.5 * w * h),
                       math.sin(0.5 * w * h), ph, ph.p_mode, ph.q_mode)
    return xn, vn


@njit(cache=True)
def integrate(x0, v0, t0, h, n, physics, out_x, out_v):
    """Fill ``out_x[0..n]``, ``out_v[0..n]`` with ``n`` RK4 steps (u = 0) from ``(x0, v0)`` at ``t0``.

    ``physics``: a [`PHYSICS_DTYPE`][dwo_env.dynamics] array (row 0 and its modes).
    The phase at the start of each step is computed from ``t_k = t0 + k*h`` (no drift over long
    runs); within a step it is rotated.
    """
    ph = physics[0]
    pm, qm = ph.p_mode, ph.q_mode
    w = ph.omega
    ch = math.cos(0.5 * w * h)
    sh = math.sin(0.5 * w * h)
    x, v = x0, v0
    out_x[0] = x
    out_v[0] = v
    for k in range(n):
        t = t0 + k * h
        x, v, _, _ = rk4(x, v, math.cos(w * t), math.sin(w * t), 0.0, h, ch, sh, ph, pm, qm)
        out_x[k + 1] = x
        out_v[k + 1] = v


def _make_batch(p_mode, q_mode):
    # p_mode, q_mode: ints closed over, compiled as constants (and part of numba's cache key);
    # RUN_TIME reads the modes from the record (the generic, branchy kernel); passed to advance
    # as np.int64 (its comment: one compile of advance for every kernel)
    # the branch is taken here, in Python: the compiled kernel holds one substep loop
    if p_mode == RUN_TIME:
        def batch(x, v, c, s, u, h, n, physics):
            ph = physics[0]
            ch = math.cos(0.5 * ph.omega * h)
            sh = math.sin(0.5 * ph.omega * h)
            advance(x, v, c, s, u, h, n, ch, sh, ph, ph.p_mode, ph.q_mode, np.int64(0), x.shape[0],
                    np.bool_(False))
    else:
        def batch(x, v, c, s, u, h, n, physics):
            ph = physics[0]
            ch = math.cos(0.5 * ph.omega * h)
            sh = math.sin(0.5 * ph.omega * h)
            advance(x, v, c, s, u, h, n, ch, sh, ph, np.int64(p_mode), np.int64(q_mode), np.int64(0),
                    x.shape[0], np.bool_(False))
    return batch


@functools.lru_cache(maxsize=None)
def _compiled_batch(p_mode: int, q_mode: int):
    return njit(cache=True)(_make_batch(p_mode, q_mode))


def batch_kernel(pm: int, qm: int):
    """The batched RK4 kernel ``kernel(x, v, c, s, u, h, n, physics)`` for power modes ``(pm, qm)``:
    specialised (SIMD) or generic ([`kernel_modes`][dwo_env.dynamics.kernel_modes]).

    All have the signature of [`rk4_batch`][dwo_env.dynamics.rk4_batch] and give bitwise the
    same results; each specialisation is compiled (and cached on disk) on first use.
    """
    return _compiled_batch(*kernel_modes(pm, qm))


def rk4_batch(x, v, c, s, u, h, n, physics):
    """Advance every trajectory ``i`` by ``n`` RK4 steps of size ``h``, in place.

    ``x, v`` are the states, ``c, s`` the forcing phase ``cos, sin(omega*t_i)`` (advanced in
    place by rotation), ``u`` the controls held over the interval (float64 arrays, same length),
    ``physics`` a [`PHYSICS_DTYPE`][dwo_env.dynamics] array (row 0 serves every
    trajectory). Trajectory ``i`` gets exactly the floating point operations of ``n`` successive
    [`rk4`][dwo_env.dynamics.rk4] steps on its own, so batched and single results agree bitwise
    (sqrt, copysign, + and * are exactly rounded, SIMD or not). Hot loops should fetch the kernel
    once with [`batch_kernel`][dwo_env.dynamics.batch_kernel].
    """
    ph = physics[0]
    batch_kernel(ph["p_mode"], ph["q_mode"])(x, v, c, s, u, float(h), int(n), physics)


def simulate(params, x0: float, v0: float, t_end: float, dt: float, t0: float = 0.0):
    """Integrate the uncontrolled oscillator (u = 0) with fixed-step RK4.

    Parameters
    ----------
    params : OscillatorParams
        Physical constants.
    x0, v0 : float
        Initial displacement and velocity at ``t0``.
    t_end : float
        Final time, ``t_end > t0``. ``(t_end - t0)/dt`` is rounded to the nearest integer
        number of steps ``n`` (it must be within 1e-9 relative of an integer) so both ends are
        included exactly.
    dt : float
        Step size, ``dt > 0``.
    t0 : float, optional
        Initial time (the forcing is ``mu*cos(omega*t)``), default 0.

    Returns
    -------
    t, x, v : ndarray of float64, shape (n + 1,)
        Times ``t0 + k*dt`` and the states, both ends included.

    Raises
    ------
    TypeError
        If ``params`` is not an OscillatorParams or a number is not real.
    ValueError
        For a non-finite number, ``dt <= 0``, ``t_end <= t0`` or a non-integer step count.
    """
    from .params import check_params
    from .validation import check_number

    check_params(params, "simulate")
    for name, val in (("x0", x0), ("v0", v0), ("t_end", t_end), ("dt", dt), ("t0", t0)):
        check_number(name, val)
    if not dt > 0:
        raise ValueError(f"dt={dt!r} is out of range: allowed dt > 0")
    if not t_end > t0:
        raise ValueError(f"t_end={t_end!r} is out of range: allowed t_end > t0={t0!r}")
    ratio = (t_end - t0) / dt
    n = int(round(ratio))
    if abs(ratio - n) > 1e-9 * max(1.0, ratio):
        raise ValueError(f"(t_end - t0)/dt = {ratio!r} must be an integer number of steps")
    x = np.empty(n + 1)
    v = np.empty(n + 1)
    integrate(float(x0), float(v0), float(t0), float(dt), n, physics_record(params), x, v)
    t = t0 + dt * np.arange(n + 1, dtype=np.float64)
    t[-1] = t_end
    return t, x, v
