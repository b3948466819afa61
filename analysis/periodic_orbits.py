"""Periodic orbits of the stroboscopic map (unstable periodic orbits, UPOs, included).

    orbits = find_periodic_orbits(P, max_period=6)
    orbits[0].period, orbits[0].points, orbits[0].multipliers, orbits[0].stable

The forced oscillator is T-periodic in time (T = 2*pi/omega), so its natural discrete dynamics is
the stroboscopic map ``S: z(t0) -> z(t0 + T)`` at the section ``t0 = phase/omega`` (z = (x, v)).
A period-k orbit is a fixed point of ``S^k`` that is not a fixed point of ``S^j`` for j < k; its
k points are stored in orbit order ``points[i+1] = S(points[i])``. The chaotic attractor of the
paper's case (mu = 0.24) has infinitely many unstable ones embedded in it: these are what
non-invasive controllers (OGY, delayed feedback) stabilise.

Method
------
* The map is the kit's own fixed-step RK4 (``steps_per_period`` steps per period, the same
  arithmetic as the env and the Lyapunov diagnostics), so an orbit found here is an orbit of the
  discretized system the env integrates, to rounding.
* Damped Newton on ``F(z) = S^k(z) - z``: ``dz = -(J - I)^{-1} F`` with step halving until
  ``|F|`` decreases (at most 12 halvings), converged when ``|F| < tol``.
* Seeds: near-returns of the uncontrolled attractor (``|z_{n+k} - z_n| < seed_radius`` along a
  long stroboscopic series from several starts) and a grid over ``box``; up to ``max_seeds``
  per period.
* The Jacobian ``J = dS^k/dz``: for ``p >= 1`` (a C^1 field) by the variational equations,
  integrated by the same RK4 step as the state (so J is the exact derivative of the discrete
  map); for ``0 <= p < 1`` the damping ``|v|^p`` has an infinite slope at v = 0 and the map is only
  piecewise smooth, so J is a central finite difference with step ``fd_step`` (1e-6, relative
  to ``max(1, |z|)``), whose error is O(fd_step^2) away from the orbits that graze v = 0 at a
  step point.
* One entry per orbit: cyclic shifts of one orbit are merged; points of different orbits are
  compared with ``merge_tol``.
* Symmetry: the field is odd under ``(x, v, t) -> (-x, -v, t + T/2)``, so with the half-period
  map ``H(z) = -z(t0 + T/2)`` one has ``S = H o H`` and ``H`` maps orbits to orbits.
  ``partner`` is the index of an orbit's image under ``H`` in the returned list (its own index
  for a symmetric orbit; -1 when the partner was not found).

References: ChaosTools.jl ``periodicorbits`` (Schmelcher-Diakonos); P. Cvitanovic et al.,
*Chaos: Classical and Quantum*, ch. "Fixed points, and how to get them".
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
from numba import njit

from dwo_env import dynamics
from dwo_env.defaults import STEPS_PER_PERIOD
from dwo_env.dynamics import physics_record, stage_phases
from dwo_env.params import OscillatorParams

from dwo_env import validation

from ._checks import MAX_STEPS, MAX_STEPS_PER_PERIOD, check_samples, check_stability
from ._tangent import rk4_stage_jacobians, tangent_step

__all__ = ["PeriodicOrbit", "find_periodic_orbits", "period_map", "period_map_jacobian",
           "orbit_linearization", "refine_orbit", "MAX_PERIOD", "NEWTON_TOL", "NEWTON_MAX_ITER",
           "FD_STEP", "MERGE_TOL"]

# Bounds of the arguments (each refusal a ValueError naming the argument and its range; the RK4
# grid also passes the env's stability check, analysis._checks.check_stability):
#: Largest period searched or refined (forcing periods).
MAX_PERIOD = 12
#: Largest ``n_starts``, ``grid`` (per side), ``max_seeds``, ``max_iter``.
MAX_STARTS, MAX_GRID, MAX_SEEDS, MAX_ITER = 10**4, 1000, 10**5, 10**4
#: Largest ``|box|`` component and smallest/largest ``fd_step``.
MAX_BOX, FD_STEP_RANGE = 1e6, (1e-12, 1e-2)

# Newton and orbit-search tolerances (the defaults of the keywords named in each comment):
#: Residual ``|S^k(z) - z|`` below which Newton has converged (``tol``).
NEWTON_TOL = 1e-10
#: Newton iterations per seed (``max_iter``).
NEWTON_MAX_ITER = 40
#: Step halvings of the damped Newton step before a seed is dropped as stuck.
NEWTON_MAX_HALVINGS = 12
#: ``|det(J - I)|`` below which the Newton system is singular (the seed takes no step).
NEWTON_SINGULAR_DET = 1e-14
#: Box ``|x|, |v| <`` within which ``refine_orbit``'s Newton iterates stay active.
REFINE_BOX = (1e3, 1e3)
#: Central finite-difference step of Jacobians, relative to ``max(1, |z|)`` (``fd_step``).
FD_STEP = 1e-6
#: Distance below which two orbit points are one (duplicates, minimal period) (``merge_tol``).
MERGE_TOL = 1e-6
#: Half-period partner match: distance below ``max(merge_tol, PARTNER_RESIDUAL_FACTOR*residual +
#: PARTNER_ABS_TOL)``.
PARTNER_RESIDUAL_FACTOR, PARTNER_ABS_TOL = 1e3, 1e-8


def _int(name, value, *, low, high) -> int:
    return validation.check_int(name, value, low=low, high=high, lenient=True)


def _float(name, value, **bounds) -> float:
    return validation.check_float(name, value, lenient=True, **bounds)


def _check_map(params, k, phase, steps_per_period, *, z=None, k_low: int = 0, what: str = "period_map"):
    """Validated ``(k, phase, spp)`` of a map call: ``k`` iterates (``k_low..`` MAX_STEPS/spp),
    ``phase`` finite (reduced mod 2*pi; -0.0 and tiny negatives give 0, not 2*pi), ``spp`` in
    4..MAX_STEPS_PER_PERIOD passing the stability check from the points ``z``."""
    if not isinstance(params, OscillatorParams):
        raise TypeError(f"params must be an OscillatorParams, got {type(params).__name__}")
    spp = _int("steps_per_period", steps_per_period, low=4, high=MAX_STEPS_PER_PERIOD)
    k = _int("k" if what == "period_map" else "period", k, low=k_low,
                  high=min(MAX_STEPS // spp, MAX_PERIOD if what != "period_map" else MAX_STEPS))
    phase = _phase(phase)
    if z is not None:
        check_stability(params, spp, z[..., 0], z[..., 1])
    return k, phase, spp


def _phase(phase) -> float:
    """A section phase reduced to [0, 2*pi) (a value within rounding of 2*pi reads 0)."""
    phase = _float("phase", phase)
    out = phase % (2 * math.pi)
    if out >= 2 * math.pi - 1e-12 * max(1.0, abs(phase)) or out == 2 * math.pi:
        out = 0.0
    return out + 0.0


def _check_points(z, name: str = "z") -> np.ndarray:
    """A float64 array (..., 2) of finite section points."""
    try:
        z = np.asarray(z, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be an array (..., 2) of real (x, v) points, got {z!r}") from None
    if z.ndim == 0 or z.shape[-1] != 2:
        raise ValueError(f"{name} must have shape (..., 2) (x, v points), got shape {z.shape}")
    if not np.all(np.isfinite(z)):
        raise ValueError(f"{name} must be finite, got {z[~np.isfinite(z)][:3]}")
    check_samples(z.size, f"{name}", f"{name} with {z.shape[:-1]} points")
    return z


@dataclasses.dataclass(frozen=True, eq=False)
class PeriodicOrbit:
    """A periodic orbit of the stroboscopic map at ``phase``.

    Attributes
    ----------
    period : int
        Minimal period k (in forcing periods).
    points : ndarray (k, 2)
        The orbit's section points (x, v), in orbit order: ``S(points[i]) = points[i+1]``.
    multipliers : ndarray (2,) complex
        Eigenvalues of the Jacobian of ``S^k`` at ``points[0]`` (the Floquet multipliers),
        sorted by decreasing modulus.
    stable : bool
        Both multipliers inside the unit circle.
    jacobian : ndarray (2, 2)
        ``dS^k/dz`` at ``points[0]``.
    residual : float
        ``|S^k(points[0]) - points[0]|`` at convergence.
    phase, steps_per_period : float, int
        The section and the RK4 grid the orbit belongs to.
    partner : int
        Index (in the list returned with it) of the symmetric image ``H(orbit)``; its own index
        when the orbit is symmetric, -1 when not found.
    params : OscillatorParams
    """

    period: int
    points: np.ndarray
    multipliers: np.ndarray
    stable: bool
    jacobian: np.ndarray
    residual: float
    phase: float
    steps_per_period: int
    params: OscillatorParams
    partner: int = -1

    @property
    def kind(self) -> str:
        """``"stable"``, ``"flip saddle"`` (one multiplier < -1), ``"saddle"`` (> 1) or
        ``"repeller"`` / ``"complex unstable"``."""
        m = self.multipliers
        if self.stable:
            return "stable"
        big = np.abs(m) > 1
        if big.all():
            return "repeller" if np.all(np.isreal(m)) else "complex unstable"
        lead = m[np.argmax(np.abs(m))].real
        return "flip saddle" if lead < 0 else "saddle"

    @property
    def wells(self) -> str:
        """``"right"``, ``"left"`` or ``"cross"``: the sign of x on the continuous orbit."""
        _, x, _ = self.trajectory()
        if np.all(x > 0):
            return "right"
        if np.all(x < 0):
            return "left"
        return "cross"

    def trajectory(self, samples_per_period: int | None = None):
        """The continuous orbit over ``period`` forcing periods from ``points[0]``.

        Returns ``t, x, v`` on the RK4 grid (every ``steps_per_period // samples_per_period``
        steps; all steps by default), ``t`` starting at ``phase/omega``.
        """
        P = self.params
        n = self.period * self.steps_per_period
        h = P.period / self.steps_per_period
        t0 = self.phase / P.omega
        t, x, v = dynamics.simulate(P, float(self.points[0, 0]), float(self.points[0, 1]),
                                    t_end=t0 + n * h, dt=h, t0=t0)
        if samples_per_period:
            every = max(1, self.steps_per_period // samples_per_period)
            t, x, v = t[::every], x[::every], v[::every]
        return t, x, v

    def __repr__(self):
        m = ", ".join(f"{z.real:.4g}{z.imag:+.3g}j" if abs(z.imag) > 1e-12 else f"{z.real:.4g}"
                      for z in self.multipliers)
        return (f"PeriodicOrbit(period={self.period}, {self.kind}, x0={self.points[0, 0]:.6f}, "
                f"v0={self.points[0, 1]:.6f}, multipliers=({m}))")


# --- the map ---------------------------------------------------------------------------------


def _section_phase(phase: float, n: int):
    c = np.full(n, math.cos(phase))
    s = np.full(n, math.sin(phase))
    return c, s


def period_map(params: OscillatorParams, z, k: int = 1, *, phase: float = 0.0,
               steps_per_period: int = STEPS_PER_PERIOD) -> np.ndarray:
    """``S^k(z)`` for a batch ``z`` (..., 2) of finite section points (u = 0).

    ``k >= 0`` iterates (``k = 0`` is the identity) with ``k*steps_per_period`` at most 1e11 RK4
    steps; ``steps_per_period`` in 4..1e6 and passing the env's stability check; ``phase`` finite.
    """
    z = _check_points(z)
    k, phase, spp = _check_map(params, k, phase, steps_per_period, z=z)
    return _pmap(params, z, k, phase=phase, steps_per_period=spp)


def _pmap(params, z, k, *, phase, steps_per_period):
    """[`period_map`][analysis.periodic_orbits.period_map] without the checks (the search's inner calls)."""
    z = np.asarray(z, dtype=np.float64)
    flat = z.reshape(-1, 2)
    x, v = flat[:, 0].copy(), flat[:, 1].copy()
    c, s = _section_phase(phase, len(x))
    dynamics.rk4_batch(x, v, c, s, np.zeros(len(x)), params.period / steps_per_period,
                       int(k) * int(steps_per_period), physics_record(params))
    return np.stack([x, v], axis=-1).reshape(z.shape)


@njit(cache=True)
def _tangent_map(x, v, c, s, h, n, physics, J):
    """RK4 of the state and its variational equations (p >= 1): fills J[i] = dS/dz (2x2).

    The state step and the stage Jacobians are `analysis._tangent.rk4_stage_jacobians`'s
    (the state exactly as [`dwo_env.dynamics.rk4`][dwo_env.dynamics.rk4], u = 0), shared with the
    tangent-space Lyapunov kernel, so J is the exact derivative of the discrete map. ``physics``:
    a [`dwo_env.dynamics.PHYSICS_DTYPE`][dwo_env.dynamics] array (row 0 and its modes).
    """
    ph = physics[0]
    pm, qm = ph.p_mode, ph.q_mode
    w = ph.omega
    ch = math.cos(0.5 * w * h)
    sh = math.sin(0.5 * w * h)
    hh = 0.5 * h
    h6 = h / 6.0
    for i in range(x.shape[0]):
        xi, vi, ci, si = x[i], v[i], c[i], s[i]
        a1, b1, a2, b2 = 1.0, 0.0, 0.0, 1.0  # the columns (dx, dv) of J
        for _ in range(n):
            cm, _, ce, se = stage_phases(ci, si, ch, sh)
            xn, vn, j1x, j1v, j2x, j2v, j3x, j3v, j4x, j4v = rk4_stage_jacobians(
                xi, vi, ci, cm, ce, h, ph, pm, qm)
            a1, b1 = tangent_step(a1, b1, hh, h, h6, j1x, j1v, j2x, j2v, j3x, j3v, j4x, j4v)
            a2, b2 = tangent_step(a2, b2, hh, h, h6, j1x, j1v, j2x, j2v, j3x, j3v, j4x, j4v)
            xi, vi, ci, si = xn, vn, ce, se
        x[i] = xi
        v[i] = vi
        J[i, 0, 0] = a1
        J[i, 1, 0] = b1
        J[i, 0, 1] = a2
        J[i, 1, 1] = b2


def period_map_jacobian(params: OscillatorParams, z, k: int = 1, *, phase: float = 0.0,
                        steps_per_period: int = STEPS_PER_PERIOD, method: str = "auto", fd_step: float = FD_STEP):
    """``(S^k(z), dS^k/dz)`` for a batch ``z`` (n, 2): images (n, 2) and Jacobians (n, 2, 2).

    ``method="variational"`` (the default for p >= 1) integrates the variational equations with
    the state; ``"fd"`` (the default for p < 1, where the damping is not differentiable at v = 0)
    uses central differences with step ``fd_step*max(1, |z_j|)`` per coordinate (``fd_step`` in
    [1e-12, 1e-2]); ``k >= 1``, other arguments as [`period_map`][analysis.periodic_orbits.period_map].
    """
    z = np.atleast_2d(_check_points(z))
    if z.ndim != 2:
        raise ValueError(f"z must have shape (n, 2), got shape {z.shape}")
    k, phase, spp = _check_map(params, k, phase, steps_per_period, z=z, k_low=1)
    fd_step = _check_fd_step(fd_step)
    return _pjac(params, z, k, phase=phase, steps_per_period=spp, method=method, fd_step=fd_step)


def _check_fd_step(fd_step) -> float:
    return _float("fd_step", fd_step, low=FD_STEP_RANGE[0], high=FD_STEP_RANGE[1])


def _check_method(params, method) -> str:
    if not isinstance(method, str) or method not in ("auto", "variational", "fd"):
        raise ValueError(f"method={method!r}: allowed 'auto', 'variational' or 'fd'")
    if method == "variational" and params.p < 1.0:
        raise ValueError(f"method='variational' needs p >= 1 (a C^1 damping); p={params.p}")
    return method


def _pjac(params, z, k, *, phase, steps_per_period, method, fd_step):
    """[`period_map_jacobian`][analysis.periodic_orbits.period_map_jacobian] without the checks."""
    z = np.atleast_2d(np.asarray(z, dtype=np.float64))
    n = len(z)
    if method == "auto":
        method = "variational" if params.p >= 1.0 else "fd"
    if method not in ("variational", "fd"):
        raise ValueError(f"method={method!r}: allowed 'auto', 'variational' or 'fd'")
    if method == "variational":
        if params.p < 1.0:
            raise ValueError(f"method='variational' needs p >= 1 (a C^1 damping); p={params.p}")
        x, v = z[:, 0].copy(), z[:, 1].copy()
        c, s = _section_phase(phase, n)
        J = np.empty((n, 2, 2))
        _tangent_map(x, v, c, s, params.period / steps_per_period, int(k) * int(steps_per_period),
                     physics_record(params), J)
        return np.stack([x, v], axis=-1), J
    scale = fd_step * np.maximum(1.0, np.abs(z))  # (n, 2)
    pts = np.repeat(z[:, None, :], 5, axis=1)  # center, +x, -x, +v, -v
    pts[:, 1, 0] += scale[:, 0]
    pts[:, 2, 0] -= scale[:, 0]
    pts[:, 3, 1] += scale[:, 1]
    pts[:, 4, 1] -= scale[:, 1]
    img = _pmap(params, pts, k, phase=phase, steps_per_period=steps_per_period)
    J = np.empty((n, 2, 2))
    J[:, :, 0] = (img[:, 1] - img[:, 2]) / (2 * scale[:, 0:1])
    J[:, :, 1] = (img[:, 3] - img[:, 4]) / (2 * scale[:, 1:2])
    return img[:, 0], J


# --- the search ------------------------------------------------------------------------------


def _attractor_seeds(params, k, phase, spp, rng, n_starts, periods, transient, seed_radius, box):
    x0 = rng.uniform(-box[0], box[0], n_starts)
    v0 = rng.uniform(-box[1], box[1], n_starts)
    z = np.stack([x0, v0], axis=1)
    z = _pmap(params, z, transient, phase=phase, steps_per_period=spp)
    series = np.empty((periods + 1, n_starts, 2))
    series[0] = z
    for j in range(periods):
        series[j + 1] = _pmap(params, series[j], 1, phase=phase, steps_per_period=spp)
    d = np.linalg.norm(series[k:] - series[:-k], axis=-1)  # (periods + 1 - k, n_starts)
    ok = np.isfinite(d) & (d < seed_radius)
    return series[:-k][ok], series


def _newton(params, z, k, phase, spp, method, fd_step, tol, max_iter, box):
    """Batched damped Newton on S^k(z) - z; returns (z, |F|, J) per seed."""
    z = z.copy()
    eye = np.eye(2)
    for _ in range(max_iter):
        img, J = _pjac(params, z, k, phase=phase, steps_per_period=spp, method=method,
                       fd_step=fd_step)
        F = img - z
        nF = np.linalg.norm(F, axis=1)
        active = np.isfinite(nF) & (nF > tol) & (np.abs(z) < box).all(axis=1)
        if not active.any():
            break
        A = J[active] - eye
        det = A[:, 0, 0] * A[:, 1, 1] - A[:, 0, 1] * A[:, 1, 0]
        good = np.abs(det) > NEWTON_SINGULAR_DET
        step = np.zeros((active.sum(), 2))
        Fa = F[active]
        step[good] = -np.linalg.solve(A[good], Fa[good][..., None])[..., 0]
        za = z[active]
        best_z = za.copy()
        best_F = nF[active].copy()
        lam = 1.0
        pending = good.copy()
        for _h in range(NEWTON_MAX_HALVINGS):
            trial = za + lam * step
            tF = np.linalg.norm(_pmap(params, trial, k, phase=phase, steps_per_period=spp)
                                - trial, axis=1)
            better = pending & np.isfinite(tF) & (tF < best_F)
            best_z[better] = trial[better]
            best_F[better] = tF[better]
            pending &= ~better
            if not pending.any():
                break
            lam *= 0.5
        stuck = pending  # no decrease at any step length: drop this seed
        best_F[stuck] = np.inf
        z[active] = best_z
        z[np.where(active)[0][stuck]] = np.nan
    img, J = _pjac(params, z, k, phase=phase, steps_per_period=spp, method=method,
                   fd_step=fd_step)
    return z, np.linalg.norm(img - z, axis=1), J


def _orbit_points(params, z0, k, phase, spp):
    pts = np.empty((k + 1, 2))
    pts[0] = z0
    for i in range(k):
        pts[i + 1] = _pmap(params, pts[i], 1, phase=phase, steps_per_period=spp)
    return pts


def find_periodic_orbits(params: OscillatorParams, max_period: int, *, phase: float = 0.0,
                         steps_per_period: int = STEPS_PER_PERIOD, periods: tuple[int, ...] | None = None,
                         n_starts: int = 8, seed_periods: int = 400, transient_periods: int = 100,
                         seed_radius: float = 0.3, grid: int = 12, box=(2.5, 2.5),
                         max_seeds: int = 400, tol: float = NEWTON_TOL, max_iter: int = NEWTON_MAX_ITER,
                         merge_tol: float = MERGE_TOL, method: str = "auto", fd_step: float = FD_STEP,
                         seed: int = 0) -> list[PeriodicOrbit]:
    """The periodic orbits of the stroboscopic map at ``phase``, periods 1 to ``max_period``.

    Parameters
    ----------
    params : OscillatorParams
        Physical constants (u = 0).
    max_period : int
        Largest period searched (1 <= max_period <= 12).
    phase : float
        Section ``t = phase/omega (mod T)``, radians.
    steps_per_period : int
        RK4 steps per forcing period (the env's ``control_steps_per_period*substeps``, 200).
    periods : tuple of int, optional
        Search only these periods (default ``1..max_period``).
    n_starts, seed_periods, transient_periods, seed_radius : int, int, int, float
        Attractor seeds: ``n_starts`` random starts in ``box``, ``transient_periods`` discarded,
        then near-returns ``|z_{n+k} - z_n| < seed_radius`` along ``seed_periods`` periods.
    grid : int
        Also seed from a ``grid x grid`` lattice over ``box`` (0: none).
    box : (float, float)
        ``|x| < box[0]``, ``|v| < box[1]``: the search region (Newton iterates leaving it are dropped).
    max_seeds : int
        Seeds per period (a random subset of the attractor seeds, then the grid).
    tol : float
        Newton convergence ``|S^k(z) - z| < tol``.
    merge_tol : float
        Two points closer than this are the same point (orbit merging, minimal period).
    method : {"auto", "variational", "fd"}
        The Jacobian (see [`period_map_jacobian`][analysis.periodic_orbits.period_map_jacobian]).
    seed : int
        Seeds the random starts.

    Returns
    -------
    list of PeriodicOrbit
        Sorted by period, then by the leading multiplier's modulus; one entry per orbit.
    """
    if not isinstance(params, OscillatorParams):
        raise TypeError(f"params must be an OscillatorParams, got {type(params).__name__}")
    max_period = _int("max_period", max_period, low=1, high=MAX_PERIOD)
    if periods is None:
        ks = tuple(range(1, max_period + 1))
    else:
        if isinstance(periods, (str, bytes)) or not hasattr(periods, "__iter__"):
            raise ValueError(f"periods={periods!r}: allowed a sequence of integers in "
                             f"1..max_period={max_period}")
        ks = tuple(_int("periods", k, low=1, high=max_period) for k in periods)
        if not ks:
            raise ValueError(f"periods={periods!r} is empty: allowed integers in 1..max_period={max_period}")
    box = _check_box(box)
    n_starts = _int("n_starts", n_starts, low=1, high=MAX_STARTS)
    grid = _int("grid", grid, low=0, high=MAX_GRID)
    max_seeds = _int("max_seeds", max_seeds, low=0, high=MAX_SEEDS)
    max_iter = _int("max_iter", max_iter, low=1, high=MAX_ITER)
    seed_radius = _float("seed_radius", seed_radius, low=0.0, low_open=True)
    tol = _float("tol", tol, low=0.0, low_open=True)
    merge_tol = _float("merge_tol", merge_tol, low=0.0, low_open=True)
    fd_step = _check_fd_step(fd_step)
    method = _check_method(params, method)
    corners = np.array([[box[0], box[1]], [box[0], 0.0], [0.0, box[1]]])
    _, phase, spp = _check_map(params, 1, phase, steps_per_period, z=corners, what="period")
    seed_periods = _int("seed_periods", seed_periods, low=1, high=MAX_STEPS // spp)
    transient_periods = _int("transient_periods", transient_periods, low=0,
                                  high=MAX_STEPS // spp - seed_periods)
    check_samples(2 * (seed_periods + 1) * n_starts, "the seed series",
                  f"seed_periods={seed_periods}, n_starts={n_starts}")
    rng = np.random.default_rng(seed)
    found: list[tuple[int, np.ndarray, np.ndarray, float]] = []
    gx, gv = np.meshgrid(np.linspace(-box[0], box[0], grid + 2)[1:-1],
                         np.linspace(-box[1], box[1], grid + 2)[1:-1]) if grid else (np.empty(0),) * 2
    grid_seeds = np.stack([gx.ravel(), gv.ravel()], axis=1)
    for k in ks:
        att, _ = _attractor_seeds(params, k, phase, spp, rng, n_starts, seed_periods,
                                  transient_periods, seed_radius, box)
        if len(att) > max_seeds:
            att = att[rng.choice(len(att), max_seeds, replace=False)]
        seeds = np.concatenate([att, grid_seeds])
        if not len(seeds):
            continue
        z, res, J = _newton(params, seeds, k, phase, spp, method, fd_step, tol, max_iter, box)
        ok = np.isfinite(res) & (res < tol) & (np.abs(z) < box).all(axis=1)
        for zi, ri, Ji in zip(z[ok], res[ok], J[ok]):
            pts = _orbit_points(params, zi, k, phase, spp)
            # minimal period: the first return within merge_tol
            if any(np.linalg.norm(pts[j] - pts[0]) < merge_tol for j in range(1, k)):
                continue
            if any(kk == k and np.min(np.linalg.norm(pp - zi, axis=1)) < merge_tol
                   for kk, pp, _, _ in found):
                continue
            found.append((k, pts[:k], Ji, float(ri)))
    orbits = []
    for k, pts, J0, res in found:
        mult = np.linalg.eigvals(J0).astype(complex)
        mult = mult[np.argsort(-np.abs(mult))]
        orbits.append(dict(period=k, points=pts, multipliers=mult, stable=bool(np.all(np.abs(mult) < 1)),
                           jacobian=J0, residual=res))
    orbits.sort(key=lambda o: (o["period"], float(np.abs(o["multipliers"][0])), o["points"][0, 0]))
    partners = _partners(params, orbits, phase, spp, merge_tol)
    return [PeriodicOrbit(phase=phase, steps_per_period=spp, params=params, partner=int(pi), **o)
            for o, pi in zip(orbits, partners)]


def _check_box(box) -> np.ndarray:
    """``(|x|, |v|)`` bounds of the search region: two finite numbers in (0, MAX_BOX]."""
    try:
        b = np.asarray(box, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(f"box={box!r} must be two positive numbers (|x| < box[0], |v| < box[1])") from None
    if b.shape != (2,):
        raise ValueError(f"box={box!r} must be two positive numbers (|x| < box[0], |v| < box[1]), "
                         f"got shape {b.shape}")
    if not (np.all(np.isfinite(b)) and np.all(b > 0) and np.all(b <= MAX_BOX)):
        raise ValueError(f"box={box!r} is out of range: allowed 0 < box[0], box[1] <= {MAX_BOX:g}, finite")
    return b


def _half_map(params, z, phase, spp):
    """``H(z) = -z(t0 + T/2)`` (the symmetry; needs an even ``spp``)."""
    z = np.atleast_2d(np.asarray(z, dtype=np.float64))
    x, v = z[:, 0].copy(), z[:, 1].copy()
    c, s = _section_phase(phase, len(x))
    dynamics.rk4_batch(x, v, c, s, np.zeros(len(x)), params.period / spp, spp // 2,
                       physics_record(params))
    return -np.stack([x, v], axis=1)


def _partners(params, orbits, phase, spp, merge_tol):
    out = [-1] * len(orbits)
    if spp % 2:
        return out
    for i, o in enumerate(orbits):
        img = _half_map(params, o["points"], phase, spp)
        for j, q in enumerate(orbits):
            if q["period"] != o["period"]:
                continue
            d = np.min(np.linalg.norm(q["points"] - img[0], axis=1))
            if d < max(merge_tol, PARTNER_RESIDUAL_FACTOR * o["residual"] + PARTNER_ABS_TOL):
                out[i] = j
                break
    return out


def orbit_linearization(orbit: PeriodicOrbit, control_steps_per_period: int, *,
                        fd_step: float = FD_STEP):
    """The orbit sampled at the starts of the env's control intervals, with the interval maps'
    linearisation: the data of a per-interval (periodic) controller.

    Interval ``j`` (``j = 0 .. period*m - 1``, ``m = control_steps_per_period``) starts at phase
    ``orbit.phase + 2*pi*j/m`` and lasts ``steps_per_period/m`` RK4 steps with the control ``u``
    held (zero-order hold, as in the env). Its map ``z_{j+1} = Phi_j(z_j, u_j)`` is linearised at
    the orbit (u = 0) by central differences (``fd_step``, relative to ``max(1, |z|)``; valid for
    every p, the damping's kink at v = 0 included, away from grazing).

    Returns
    -------
    ref : ndarray (period*m, 2)
        The orbit's state at the start of each interval (``ref[0] = orbit.points[0]``).
    A : ndarray (period*m, 2, 2)
        ``dPhi_j/dz``.
    B : ndarray (period*m, 2)
        ``dPhi_j/du``.
    """
    m = _int("control_steps_per_period", control_steps_per_period, low=1, high=MAX_STEPS_PER_PERIOD)
    fd_step = _check_fd_step(fd_step)
    spp = orbit.steps_per_period
    if spp % m:
        raise ValueError(f"control_steps_per_period={control_steps_per_period!r} must divide the "
                         f"orbit's steps_per_period={spp}")
    sub = spp // m
    P = orbit.params
    phys = physics_record(P)
    h = P.period / spp
    n = orbit.period * m
    # the orbit at the interval starts
    ref = np.empty((n + 1, 2))
    x, v = np.array([orbit.points[0, 0]]), np.array([orbit.points[0, 1]])
    c, s = _section_phase(orbit.phase, 1)
    ref[0] = x[0], v[0]
    phases = np.empty((n, 2))
    for j in range(n):
        phases[j] = c[0], s[0]
        dynamics.rk4_batch(x, v, c, s, np.zeros(1), h, sub, phys)
        ref[j + 1] = x[0], v[0]
    # central differences in x, v and u: 6 lanes per interval
    eps = fd_step * np.maximum(1.0, np.abs(ref[:n]))
    eu = fd_step
    lx = np.repeat(ref[:n, 0], 6)
    lv = np.repeat(ref[:n, 1], 6)
    lu = np.zeros(6 * n)
    lx[0::6] += eps[:, 0]
    lx[1::6] -= eps[:, 0]
    lv[2::6] += eps[:, 1]
    lv[3::6] -= eps[:, 1]
    lu[4::6] += eu
    lu[5::6] -= eu
    lc = np.repeat(phases[:, 0], 6)
    ls = np.repeat(phases[:, 1], 6)
    dynamics.rk4_batch(lx, lv, lc, ls, lu, h, sub, phys)
    img = np.stack([lx, lv], axis=1).reshape(n, 6, 2)
    A = np.empty((n, 2, 2))
    A[:, :, 0] = (img[:, 0] - img[:, 1]) / (2 * eps[:, 0:1])
    A[:, :, 1] = (img[:, 2] - img[:, 3]) / (2 * eps[:, 1:2])
    B = (img[:, 4] - img[:, 5]) / (2 * eu)
    return ref[:n], A, B


def refine_orbit(params: OscillatorParams, point, period: int, *, phase: float = 0.0,
                 steps_per_period: int = STEPS_PER_PERIOD, tol: float = NEWTON_TOL, method: str = "auto",
                 fd_step: float = FD_STEP) -> PeriodicOrbit:
    """The period-``period`` orbit through (or Newton-converged from) ``point`` = (x, v).

    Raises ValueError when Newton does not converge to ``|S^k(z) - z| < tol``.
    """
    pt = _check_points(point, "point")
    if pt.shape != (2,):
        raise ValueError(f"point={point!r} must be one (x, v) pair, got shape {pt.shape}")
    k, phase, spp = _check_map(params, period, phase, steps_per_period, z=pt, k_low=1, what="period")
    tol = _float("tol", tol, low=0.0, low_open=True)
    fd_step = _check_fd_step(fd_step)
    method = _check_method(params, method)
    if method == "auto":
        method = "variational" if params.p >= 1.0 else "fd"
    z, res, J = _newton(params, pt.reshape(1, 2), k, phase, spp, method,
                        fd_step, tol, NEWTON_MAX_ITER, np.array(REFINE_BOX))
    if not (np.isfinite(res[0]) and res[0] < tol):
        raise ValueError(f"no period-{k} orbit found from point={list(point)!r} (residual {res[0]:.3g})")
    pts = _orbit_points(params, z[0], k, phase, spp)[:k]
    mult = np.linalg.eigvals(J[0]).astype(complex)
    mult = mult[np.argsort(-np.abs(mult))]
    return PeriodicOrbit(period=k, points=pts, multipliers=mult, stable=bool(np.all(np.abs(mult) < 1)),
                         jacobian=J[0], residual=float(res[0]), phase=phase, steps_per_period=spp,
                         params=params)
