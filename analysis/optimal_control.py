"""Optimal control on the env's own control grid: minimum time, minimum effort, a certified bound.

    from analysis.optimal_control import min_time, min_cost, lower_bound, Well, OrbitNeighbourhood
    vf = min_time(P, u_max=0.05, target=Well(+1))         # dynamic programming (value iteration)
    vf.periods(x, v, phase=0.0)                           # minimum time in forcing periods
    vf.policy                                             # the DP feedback, batched, SB3's predict
    lb = lower_bound(P, u_max=0.05, target=Well(+1))      # lb.periods(...) <= any policy's time
    fr = min_cost(P, u_max, target, effort_weight=lam)    # cost = int u^2 dt + lam * time

The problem is the env's, exactly: the control acts every ``dt = T/M`` (``M =
control_steps_per_period``, default 20) and is held over the interval, which is integrated by
``substeps`` RK4 steps (`dwo_env.dynamics.rk4_batch`, the env's arithmetic), the forcing at
the stage times. The state of the dynamic program is ``(x, v)`` on a grid times the *phase
slice* ``k`` (the control step within the forcing period, ``t = k*dt`` mod T), so a policy from
it is a function of what the env observes, ``(x, v, cos(omega t), sin(omega t))`` (plus the
commanded well for jump), and is implementable in the env as it is.

Method (Hsu's cell mapping for optimal control, J. Optim. Theory Appl. 1985; semi-Lagrangian
value iteration, Falcone & Ferretti):

* the one-interval maps ``F_{k,j}(z)`` of every grid node ``z``, slice ``k`` and control level
  ``u_j`` are computed once (``M * L * nx * nv`` trajectories of ``substeps`` RK4 steps);
* value iteration ``T(z, k) = 0`` on the target, else ``1 + min_j T~(F_{k,j}(z), k+1)`` (minimum
  time, in control steps) or ``C(z, k) = min_j (u_j^2 + lam) dt + C~(F_{k,j}(z), k+1)`` (minimum
  cost), ``~`` the bilinear interpolation of the grid values, swept backward over the slices
  (Gauss-Seidel) to the fixed point;
* the policy looks one interval ahead from the observed state: it integrates each level's
  interval exactly (the env's RK4) and takes the level whose end state has the smallest
  interpolated value (ties: the smallest ``|u|``). `ValueFunction.periods` is that same
  one-step lookahead, so the predicted time and the policy agree.

A state whose image leaves the grid is treated as unable to reach the target through that level
(the grid bounds the problem; `default_grid` covers the env's start box and the
uncontrolled attractor). The values are approximations: their convergence under grid
refinement is reported by `scripts/optimal_frontier.py` (part e) and pinned in
tests/analysis/test_optimal_control.py. `lower_bound` gives a certified lower bound
(set-oriented, Junge & Osinga, ESAIM COCV 10, 2004; Gruene & Junge, Syst. Control Lett. 2005)
with the elementary energy floor (`energy_floor`).
"""

from __future__ import annotations

import dataclasses
import math
import time
from typing import NamedTuple

import numpy as np
from numba import njit

from dwo_env import dynamics
from dwo_env.defaults import CONTROL_STEPS_PER_PERIOD, SUBSTEPS
from dwo_env.params import OscillatorParams, check_params, check_stability
from dwo_env.validation import check_int, check_positive

from ._lower_bound import adaptive_lower_bound, graph_lower_bound
from ._mpl import axes
from .periodic_orbits import orbit_linearization

__all__ = [
    "StateGrid",
    "default_grid",
    "Well",
    "OrbitNeighbourhood",
    "ValueFunction",
    "DPPolicy",
    "min_time",
    "min_cost",
    "hold_time",
    "lower_bound",
    "LowerBound",
    "energy_floor",
    "slice_of",
    "flow_maps",
]

#: Largest grid side and phase count accepted (memory: the flow maps hold M*L*nx*nv states).
MAX_GRID_SIDE = 4001
#: Largest number of DP states x levels (M * L * nx * nv), about 3 GB of flow-map tables.
MAX_TABLE = 2.5e8
#: Value iteration stops when no value moved by more than this (control steps, or cost units).
VI_TOL = 1e-9
#: Default levels of `min_cost`: 0 and +-2^-i, i = 0..7 (normalized actions).
EFFORT_LEVELS = np.concatenate([[0.0], 2.0 ** -np.arange(8), -(2.0 ** -np.arange(8))])
#: Levels whose lookahead values are within this of the best are ties (the smallest |u| wins).
TIE_TOL = 1e-9
#: A hold time (control steps) at least its cap minus this holds for the whole horizon: the
#: "holdable" test of a ``Well(sign, hold_periods)`` target (its mask, policy and plot).
HOLD_CAP_TOL = 1e-9
#: A predicted minimum time (control steps) at least the cap ``horizon + 1`` minus this is not
#: reached within the horizon (inf, NaN in plots): half a step, as predictions interpolate nodes.
TIME_CAP_MARGIN = 0.5
#: A predicted minimum cost at least ``cap*(1 - COST_CAP_RTOL)`` is not reached (inf, NaN in
#: plots): the relative rounding of a value that is the cap.
COST_CAP_RTOL = 1e-12
#: The horizon in control steps is ``ceil(horizon_periods*M - CEIL_GUARD)``: a product rounded
#: just past a whole number (``(0.1*3)*20 = 6.000000000000001``) adds no control step.
CEIL_GUARD = 1e-9


class StateGrid(NamedTuple):
    """A uniform grid of ``nx x nv`` nodes on ``[x_lo, x_hi] x [v_lo, v_hi]``."""

    x_lo: float
    x_hi: float
    v_lo: float
    v_hi: float
    nx: int
    nv: int

    @property
    def x(self) -> np.ndarray:
        return np.linspace(self.x_lo, self.x_hi, self.nx)

    @property
    def v(self) -> np.ndarray:
        return np.linspace(self.v_lo, self.v_hi, self.nv)

    @property
    def spacing(self) -> tuple[float, float]:
        return (self.x_hi - self.x_lo) / (self.nx - 1), (self.v_hi - self.v_lo) / (self.nv - 1)

    def nodes(self) -> tuple[np.ndarray, np.ndarray]:
        """``(x, v)`` of every node, flattened with index ``ix*nv + iv``."""
        X, V = np.meshgrid(self.x, self.v, indexing="ij")
        return X.ravel().copy(), V.ravel().copy()


def default_grid(n: int = 301, *, x: tuple[float, float] = (-1.8, 1.8),
                 v: tuple[float, float] = (-1.5, 1.5)) -> StateGrid:
    """The default DP grid: ``n x n`` nodes on ``x`` in [-1.8, 1.8], ``v`` in [-1.5, 1.5].

    It holds the env's default start box (|x| <= 1.5, |v| <= 1) and the uncontrolled chaotic
    attractor of the paper's case (mu = 0.24: |x| < 1.6, |v| < 1.2).
    """
    return _check_grid(StateGrid(float(x[0]), float(x[1]), float(v[0]), float(v[1]), n, n))


def _check_grid(grid) -> StateGrid:
    if isinstance(grid, int) and not isinstance(grid, bool):
        return default_grid(grid)
    if not isinstance(grid, StateGrid):
        try:
            grid = StateGrid(*grid)
        except TypeError:
            raise TypeError("grid must be a StateGrid, an int (nodes per side) or "
                            "(x_lo, x_hi, v_lo, v_hi, nx, nv)") from None
    nx = check_int("grid.nx", grid.nx, low=3, high=MAX_GRID_SIDE)
    nv = check_int("grid.nv", grid.nv, low=3, high=MAX_GRID_SIDE)
    vals = []
    for name in ("x_lo", "x_hi", "v_lo", "v_hi"):
        val = getattr(grid, name)
        if isinstance(val, bool) or not isinstance(val, (int, float, np.floating, np.integer)) \
                or not math.isfinite(float(val)) or abs(float(val)) > 1e6:
            raise ValueError(f"grid.{name}={val!r} is out of range: allowed a finite number "
                             f"with |value| <= 1e6")
        vals.append(float(val))
    if not (vals[0] < vals[1] and vals[2] < vals[3]):
        raise ValueError(f"grid bounds {vals} are out of range: allowed x_lo < x_hi, v_lo < v_hi")
    return StateGrid(*vals, nx, nv)


def slice_of(phase, M: int) -> np.ndarray:
    """The phase slice (control step within the period) nearest the forcing phase ``omega*t``
    (radians): ``rint(phase*M/(2 pi)) mod M``, as the OGY controllers read it."""
    return (np.rint(np.mod(np.asarray(phase, dtype=np.float64), 2 * np.pi) * M / (2 * np.pi))
            .astype(np.int64) % M)


# --------------------------------------------------------------------------------- targets
@dataclasses.dataclass(frozen=True)
class Well:
    """The commanded well as a target: the env's in-well rule, ``sgn(x) = sign`` and ``H < 0``
    (H the unperturbed energy, the barrier top at H = 0).

    Parameters
    ----------
    sign : {+1, -1}
        The well.
    hold_periods : float, optional
        0 (default): the target is the in-well set itself (first entry). ``> 0``: the states of
        the well from which some admissible control keeps the state in the well for
        ``hold_periods`` forcing periods (computed by `hold_time`): "reach the well and
        hold it", the jump task's rule.
    """

    sign: int
    hold_periods: float = 0.0

    def __post_init__(self):
        if isinstance(self.sign, bool) or self.sign not in (1, -1):
            raise ValueError(f"sign={self.sign!r} is out of range: allowed +1 or -1")
        object.__setattr__(self, "sign", int(self.sign))
        hp = self.hold_periods
        if isinstance(hp, bool) or not isinstance(hp, (int, float, np.floating, np.integer)) \
                or not (0.0 <= float(hp) <= 1e4):
            raise ValueError(f"hold_periods={hp!r} is out of range: allowed 0 <= hold_periods <= 1e4")
        object.__setattr__(self, "hold_periods", float(hp))

    def contains(self, params: OscillatorParams, x, v, k=None, M=None) -> np.ndarray:
        """The in-well rule at states ``(x, v)`` (any slice): ``sgn(x) = sign`` and ``H < 0``."""
        x = np.asarray(x, dtype=np.float64)
        v = np.asarray(v, dtype=np.float64)
        return (np.sign(x) == self.sign) & (params.energy(x, v) < 0.0)

    def box_mask(self, params: OscillatorParams, xlo, xhi, vlo, vhi, k=None, M=None) -> np.ndarray:
        """Boxes ``[xlo, xhi] x [vlo, vhi]`` that intersect the in-well set (exactly: the
        smallest H over the box's part on the well's side is below 0)."""
        s = self.sign
        lo = np.where(s > 0, np.maximum(xlo, 0.0), np.maximum(-xhi, 0.0))  # |x| range on the side
        hi = np.where(s > 0, xhi, -xlo)
        side = hi > 0.0
        xb = params.well_bottom if params.is_double_well else 0.0
        xs = np.clip(xb, lo, np.maximum(hi, lo))
        vmin = np.where((vlo <= 0.0) & (vhi >= 0.0), 0.0, np.minimum(np.abs(vlo), np.abs(vhi)))
        Hmin = params.energy(xs, vmin)
        # an open side: x = 0 itself is not in the well (sgn 0 != sign); xs > 0 there
        return side & (Hmin < 0.0) & (xs > 0.0)


@dataclasses.dataclass(frozen=True, eq=False)
class OrbitNeighbourhood:
    """The union of the discs of ``radius`` around unstable periodic orbits, at each phase
    slice: where the OGY locks act (`agents.controllers.OGY`, ``|z - ref_j| < radius``
    with ``ref_j`` the orbit's state at the start of control interval ``j``).

    Parameters
    ----------
    orbits : sequence of analysis.periodic_orbits.PeriodicOrbit
        The orbits (their section phase must be 0, the env's; their RK4 grid the env's).
    radius : float
        The neighbourhood's radius, > 0.
    section_only : bool, optional
        True: the target is the discs at the section phase only (slice 0 of each period of
        the orbit), as in "within ``radius`` of the orbit's section point".
    """

    orbits: tuple
    radius: float
    section_only: bool = False

    def __post_init__(self):
        orbits = tuple(self.orbits) if not hasattr(self.orbits, "period") else (self.orbits,)
        if not orbits:
            raise ValueError("orbits must hold at least one periodic orbit")
        object.__setattr__(self, "orbits", orbits)
        check_positive("radius", self.radius)
        object.__setattr__(self, "radius", float(self.radius))
        object.__setattr__(self, "_refs", {})

    def refs(self, M: int) -> np.ndarray:
        """``(M, branches, 2)``: every branch's state at the start of each slice (``inf`` where
        ``section_only`` excludes it)."""
        if M not in self._refs:
            out = []
            for o in self.orbits:
                if o.phase != 0.0:
                    raise ValueError(f"orbit phase={o.phase!r}: the targets need orbits at the env's "
                                     f"section phase 0")
                ref = orbit_linearization(o, M)[0].reshape(o.period, M, 2)   # (branch, slice, 2)
                if self.section_only:
                    ref = ref.copy()
                    ref[:, 1:, :] = np.inf
                out.append(ref)
            self._refs[M] = np.ascontiguousarray(np.concatenate(out).transpose(1, 0, 2))
        return self._refs[M]

    def _d2(self, x, v, k, M):
        ref = self.refs(M)[np.asarray(k) % M]                  # (..., branches, 2)
        dx = np.asarray(x, dtype=np.float64)[..., None] - ref[..., 0]
        dv = np.asarray(v, dtype=np.float64)[..., None] - ref[..., 1]
        return dx * dx + dv * dv

    def contains(self, params, x, v, k, M: int = CONTROL_STEPS_PER_PERIOD) -> np.ndarray:
        """States within ``radius`` of a branch of an orbit at slice ``k``."""
        with np.errstate(invalid="ignore"):
            return (self._d2(x, v, k, M) < self.radius ** 2).any(-1)

    def box_mask(self, params, xlo, xhi, vlo, vhi, k, M: int = CONTROL_STEPS_PER_PERIOD) -> np.ndarray:
        """Boxes that intersect a disc (exactly: the box's nearest point to the centre)."""
        ref = self.refs(M)[np.asarray(k) % M]
        with np.errstate(invalid="ignore"):
            dx = np.maximum(np.maximum(np.asarray(xlo)[..., None] - ref[..., 0],
                                       ref[..., 0] - np.asarray(xhi)[..., None]), 0.0)
            dv = np.maximum(np.maximum(np.asarray(vlo)[..., None] - ref[..., 1],
                                       ref[..., 1] - np.asarray(vhi)[..., None]), 0.0)
            return (dx * dx + dv * dv < self.radius ** 2).any(-1)


def _target_mask(target, params, grid: StateGrid, M: int) -> np.ndarray:
    """``(M, nx*nv)`` bool: the grid nodes in the target at each slice."""
    X, V = grid.nodes()
    if isinstance(target, Well):  # the same at every slice
        m = target.contains(params, X, V)
        return np.broadcast_to(m, (M, m.size)).copy()
    return np.stack([np.asarray(target.contains(params, X, V, np.full(X.size, k), M), dtype=bool)
                     for k in range(M)])


def _point_mask(target, params, x, v, k, M):
    return np.asarray(target.contains(params, x, v, k, M), dtype=bool)


# --------------------------------------------------------------------------------- kernels
@njit(cache=True)
def _locate(xe, ve, x_lo, v_lo, inv_dx, inv_dv, nx, nv, cell, fx, fv):
    """Bilinear interpolation data of the points ``(xe, ve)``: the cell's lower-left node index
    (``ix*nv + iv``; -1 outside the grid or non-finite) and the fractions within it."""
    for i in range(xe.shape[0]):
        gx = (xe[i] - x_lo) * inv_dx
        gv = (ve[i] - v_lo) * inv_dv
        if not (gx >= 0.0 and gx <= nx - 1 and gv >= 0.0 and gv <= nv - 1):
            cell[i] = -1
            fx[i] = 0.0
            fv[i] = 0.0
            continue
        ix = min(int(gx), nx - 2)
        iv = min(int(gv), nv - 2)
        cell[i] = ix * nv + iv
        fx[i] = gx - ix
        fv[i] = gv - iv


@njit(cache=True, inline="always")
def _interp(val, c, a, b, nv):
    return ((1.0 - a) * ((1.0 - b) * val[c] + b * val[c + 1])
            + a * ((1.0 - b) * val[c + nv] + b * val[c + nv + 1]))


@njit(cache=True)
def _sweeps(V, cell, fx, fv, mask, stage, nv, cap, max_sweeps, tol, hold):
    """Value iteration to the fixed point, in place, Gauss-Seidel backward over the slices
    (``V~`` bilinear; a level whose image leaves the grid is not admissible):

    * ``hold=False`` (minimum time or cost): ``V[k, i] = 0`` on the target (``mask``), else
      ``min(cap, min_j stage[j] + V~(F_{k,j}(i), k+1))``;
    * ``hold=True`` (hold time): ``V = 0`` outside the set (``mask``), else
      ``min(cap, 1 + max_j V~(F_{k,j}(i), k+1))``, the steps the state can be kept inside.

    ``V (M, N)``, ``cell/fx/fv (M, L, N)``, ``mask (M, N)`` bool, ``stage (L,)`` the stage cost
    (unused for hold). Returns ``(sweeps, last change)``."""
    M, L, N = cell.shape
    change = np.inf
    sweeps = 0
    while sweeps < max_sweeps:
        change = 0.0
        for kk in range(M):
            k = M - 1 - kk
            Vn = V[(k + 1) % M]
            Vk = V[k]
            for i in range(N):
                if mask[k, i] != hold:   # on the target (min), outside the set (hold)
                    Vk[i] = 0.0
                    continue
                best = 0.0 if hold else cap
                for j in range(L):
                    c = cell[k, j, i]
                    if c < 0:
                        continue
                    val = _interp(Vn, c, fx[k, j, i], fv[k, j, i], nv)
                    if hold:
                        if val > best:
                            best = val
                    else:
                        val += stage[j]
                        if val < best:
                            best = val
                new = min(cap, 1.0 + best) if hold else best
                d = abs(new - Vk[i])
                if d > change:
                    change = d
                Vk[i] = new
        sweeps += 1
        if change <= tol:
            break
    return sweeps, change


@njit(cache=True)
def _lookahead_values(V, cell, fx, fv, kn, stage, nv, cap, miss):
    """``(n, L)``: ``min(cap, stage[j] + V~[kn[i]](F_j(z_i)))`` of points whose images are
    located in ``cell/fx/fv (n, L)``; ``miss`` where an image leaves the grid (the level is not
    admissible: ``cap`` for a minimised value, 0 for a hold time)."""
    n, L = cell.shape
    out = np.empty((n, L))
    for i in range(n):
        Vn = V[kn[i]]
        for j in range(L):
            c = cell[i, j]
            if c < 0:
                out[i, j] = miss
            else:
                out[i, j] = min(cap, stage[j] + _interp(Vn, c, fx[i, j], fv[i, j], nv))
    return out


# ------------------------------------------------------------------------------- the problem
@dataclasses.dataclass(frozen=True, eq=False)
class ControlGrid:
    """The env's control grid for ``params``: ``M`` slices per period, the hold interval
    ``dt = T/M`` of ``substeps`` RK4 steps ``h = dt/substeps`` (computed as the env does), and
    the control levels (normalized actions ``a_j`` in [-1, 1]; force ``u_max*a_j``, with
    ``a_j`` rounded to float32 as the env's action is)."""

    params: OscillatorParams
    u_max: float
    levels: np.ndarray
    M: int = CONTROL_STEPS_PER_PERIOD
    substeps: int = SUBSTEPS

    @property
    def dt(self) -> float:
        return self.params.period / self.M

    @property
    def h(self) -> float:
        return self.dt / self.substeps

    @property
    def forces(self) -> np.ndarray:
        """The levels' forces as the env applies them: ``u_max * float32(a_j)``."""
        return self.u_max * self.levels.astype(np.float32).astype(np.float64)

    def phase(self, k) -> tuple[np.ndarray, np.ndarray]:
        """``(cos, sin)(omega * k * dt)`` of slices ``k``."""
        t = np.asarray(k, dtype=np.float64) * self.dt
        w = self.params.omega
        return np.cos(w * t), np.sin(w * t)

    def step(self, x, v, k, u) -> tuple[np.ndarray, np.ndarray]:
        """One control interval from states ``(x, v)`` at slices ``k`` under forces ``u``
        (arrays of one length), the env's RK4 arithmetic."""
        x = np.array(x, dtype=np.float64, copy=True).ravel()
        v = np.array(v, dtype=np.float64, copy=True).ravel()
        c, s = self.phase(np.broadcast_to(k, x.shape))
        c, s = np.ascontiguousarray(c), np.ascontiguousarray(s)
        u = np.ascontiguousarray(np.broadcast_to(np.asarray(u, dtype=np.float64), x.shape))
        dynamics.rk4_batch(x, v, c, s, u, self.h, self.substeps,
                           dynamics.physics_record(self.params))
        return x, v


def _control_grid(params, u_max, levels, control_steps_per_period, substeps) -> ControlGrid:
    check_params(params, "optimal control")
    u_max = check_positive("u_max", u_max, high=1e6)
    M = check_int("control_steps_per_period", control_steps_per_period, low=1, high=10**4)
    sub = check_int("substeps", substeps, low=1, high=10**4)
    # the env's stability check of the RK4 step, with the control's force; the potential need
    # not confine (the grid bounds the problem: the double integrator is a closed-form test case)
    check_stability(params, M * sub, f"T/(control_steps_per_period*substeps) = T/{M * sub}",
                    force=params.mu + u_max, force_name=f"u_max={u_max!r}")
    lv = np.asarray(levels, dtype=np.float64).ravel()
    if lv.size < 2 or lv.size > 101 or not np.all(np.isfinite(lv)) or np.any(np.abs(lv) > 1.0):
        raise ValueError(f"levels={levels!r} are out of range: allowed 2 to 101 normalized "
                         f"actions in [-1, 1]")
    lv = np.unique(lv)
    lv = lv[np.argsort(np.abs(lv), kind="stable")]  # smallest |u| first: ties go to it
    return ControlGrid(params, u_max, lv, M, sub)


def flow_maps(cg: ControlGrid, grid: StateGrid) -> tuple[np.ndarray, np.ndarray]:
    """``(xe, ve)``, each ``(M, L, nx*nv)``: the end of one control interval from every grid
    node, slice and level (the env's RK4 under zero-order hold)."""
    X, V = grid.nodes()
    M, L, N = cg.M, cg.levels.size, X.size
    xe = np.empty((M, L, N))
    ve = np.empty((M, L, N))
    phys = dynamics.physics_record(cg.params)
    kern = dynamics.batch_kernel(phys["p_mode"][0], phys["q_mode"][0])
    for k in range(M):
        c0, s0 = cg.phase(k)
        for j, u in enumerate(cg.forces):
            x, v = X.copy(), V.copy()
            c, s = np.full(N, float(c0)), np.full(N, float(s0))
            kern(x, v, c, s, np.full(N, u), cg.h, cg.substeps, phys)
            xe[k, j], ve[k, j] = x, v
    return xe, ve


def _locate_all(grid: StateGrid, xe, ve):
    shape = xe.shape
    xf, vf = xe.reshape(-1), ve.reshape(-1)
    cell = np.empty(xf.size, dtype=np.int64)
    fx = np.empty(xf.size)
    fv = np.empty(xf.size)
    ddx, ddv = grid.spacing
    _locate(xf, vf, grid.x_lo, grid.v_lo, 1.0 / ddx, 1.0 / ddv, grid.nx, grid.nv, cell, fx, fv)
    return cell.reshape(shape), fx.reshape(shape), fv.reshape(shape)


class _Tables(NamedTuple):
    cell: np.ndarray
    fx: np.ndarray
    fv: np.ndarray
    seconds: float


def _tables(cg: ControlGrid, grid: StateGrid) -> _Tables:
    n = cg.M * cg.levels.size * grid.nx * grid.nv
    if n > MAX_TABLE:
        raise ValueError(f"the DP tables would hold {n:.3g} entries (M*levels*nx*nv): allowed at "
                         f"most {MAX_TABLE:.3g}; use a coarser grid or fewer levels")
    t0 = time.perf_counter()
    xe, ve = flow_maps(cg, grid)
    cell, fx, fv = _locate_all(grid, xe, ve)
    return _Tables(cell, fx, fv, time.perf_counter() - t0)


# ------------------------------------------------------------------------------ the results
@dataclasses.dataclass(eq=False)
class ValueFunction:
    """A solved dynamic program on the env's control grid.

    Attributes
    ----------
    kind : {"min_time", "min_cost", "hold"}
    values : ndarray (M, nx, nv)
        At the grid nodes: control steps to the target (``min_time``; ``cap`` = not within the
        horizon), the cost ``int u^2 dt + lam*t`` (``min_cost``) or the steps the state can be
        kept in the set (``hold``).
    steps : ndarray (M, nx, nv) or None
        ``min_cost``: control steps to the target along its policy.
    grid, control : StateGrid, ControlGrid
    target : Well or OrbitNeighbourhood
    horizon_steps, effort_weight : int, float
    stats : dict
        ``flow_seconds`` (the flow-map tables), ``solve_seconds`` (value iteration),
        ``sweeps``, ``residual``.
    """

    kind: str
    values: np.ndarray
    steps: np.ndarray | None
    grid: StateGrid
    control: ControlGrid
    target: object
    horizon_steps: int
    effort_weight: float
    stats: dict
    hold: "ValueFunction | None" = None  # the hold-time function behind a Well(hold_periods > 0)

    @property
    def params(self) -> OscillatorParams:
        return self.control.params

    @property
    def u_max(self) -> float:
        return self.control.u_max

    @property
    def cap(self) -> float:
        return float(self.stats["cap"])

    # -- evaluation at arbitrary states: the one-interval lookahead of the policy -----------
    def lookahead(self, x, v, k):
        """``(values (n, L), in_target (n,))``: per level, the stage cost plus the value at the
        end of the interval (exact RK4 from the state, then interpolation at slice k+1)."""
        cg = self.control
        x = np.asarray(x, dtype=np.float64).ravel()
        v = np.asarray(v, dtype=np.float64).ravel()
        k = np.broadcast_to(np.asarray(k, dtype=np.int64), x.shape) % cg.M
        L = cg.levels.size
        xe, ve = cg.step(np.repeat(x, L), np.repeat(v, L), np.repeat(k, L), np.tile(cg.forces, x.size))
        cell, fx, fv = _locate_all(self.grid, xe.reshape(-1, L), ve.reshape(-1, L))
        V = self.values.reshape(cg.M, -1)
        vals = _lookahead_values(V, cell, fx, fv, ((k + 1) % cg.M).astype(np.int64),
                                 self.stats["stage"], self.grid.nv, self.cap,
                                 0.0 if self.kind == "hold" else self.cap)
        if self.kind == "hold":
            return vals, _point_mask(self.target, self.params, x, v, k, cg.M)
        return vals, self._in_target(x, v, k)

    def _in_target(self, x, v, k):
        inside = _point_mask(self.target, self.params, x, v, k, self.control.M)
        if self.hold is not None:
            inside = inside & self.hold.holdable(x, v, k)
        return inside

    def holdable(self, x, v, k):
        """``hold`` functions: states that can be kept in the set for the whole horizon."""
        return self.best_level(x, v, k)[1] >= self.cap - HOLD_CAP_TOL

    def best_level(self, x, v, k) -> tuple[np.ndarray, np.ndarray]:
        """``(level index, value)`` per state: the policy's choice and its predicted value
        (control steps for ``min_time``, cost for ``min_cost``, hold steps for ``hold``);
        0 (and level 0, the smallest |u|) in the target."""
        vals, inside = self.lookahead(x, v, k)
        if self.kind == "hold":
            best = vals.max(1)
            j = np.argmax(vals >= best[:, None] - TIE_TOL, axis=1)  # levels sorted by |u|
            value = np.minimum(self.cap, 1.0 + best)
            return np.where(inside, j, 0), np.where(inside, value, 0.0)
        best = vals.min(1)
        j = np.argmax(vals <= best[:, None] + TIE_TOL, axis=1)
        value = np.where(inside, 0.0, best)
        return np.where(inside, 0, j), value

    def periods(self, x, v, phase=0.0) -> np.ndarray:
        """Minimum time to the target in forcing periods from ``(x, v)`` at forcing phase
        ``phase`` (radians of omega*t; the nearest slice), ``inf`` where the target is not
        reachable within the horizon (or only through states off the grid).

        ``min_cost``: the time its policy takes (predicted by the same lookahead).
        """
        x, v, k, shape = self._points(x, v, phase)
        if self.kind == "min_cost":
            j, _ = self.best_level(x, v, k)
            inside = self._in_target(x, v, k)
            out = self._policy_steps(x, v, k, j)
            out = np.where(inside, 0.0, out)
        elif self.kind == "min_time":
            _, out = self.best_level(x, v, k)
            out = np.where(out >= self.cap - TIME_CAP_MARGIN, np.inf, out)
        else:
            raise TypeError("hold functions measure hold time: use .steps_held")
        return (out / self.control.M).reshape(shape)

    def cost(self, x, v, phase=0.0) -> np.ndarray:
        """``min_cost``: the optimal cost ``int u^2 dt + lam * t`` (``inf`` where unreachable)."""
        if self.kind != "min_cost":
            raise TypeError(f"cost() needs a min_cost value function, this is {self.kind!r}")
        x, v, k, shape = self._points(x, v, phase)
        _, out = self.best_level(x, v, k)
        return np.where(out >= self.cap * (1 - COST_CAP_RTOL), np.inf, out).reshape(shape)

    def _policy_steps(self, x, v, k, j):
        cg = self.control
        xe, ve = cg.step(x, v, k, cg.forces[j])
        cell, fx, fv = _locate_all(self.grid, xe[:, None], ve[:, None])
        S = self.steps.reshape(cg.M, -1)
        st = _lookahead_values(S, cell, fx, fv, ((k + 1) % cg.M).astype(np.int64),
                               np.ones(1), self.grid.nv, float(self.horizon_steps + 1),
                               float(self.horizon_steps + 1))[:, 0]
        return np.where(st >= self.horizon_steps + 0.5, np.inf, st)

    def _points(self, x, v, phase):
        x = np.asarray(x, dtype=np.float64)
        v = np.asarray(v, dtype=np.float64)
        shape = np.broadcast_shapes(x.shape, v.shape, np.shape(phase))
        k = slice_of(np.broadcast_to(phase, shape), self.control.M).ravel()
        return (np.broadcast_to(x, shape).ravel(), np.broadcast_to(v, shape).ravel(), k, shape)

    @property
    def policy(self) -> "DPPolicy":
        """The DP feedback as a batched policy (``policy(obs) -> actions``, SB3's ``predict``)."""
        return DPPolicy(self)

    def plot(self, phase: float = 0.0, ax=None, *, title: str | None = None):
        """The value function at ``phase`` over the grid, with the separatrix (H = 0) and the
        target drawn; minimum time in forcing periods (``min_time``), cost (``min_cost``).
        Returns the matplotlib Figure."""
        k = int(slice_of(phase, self.control.M))
        ax = axes(ax, figsize=(6.4, 5.0))
        fig = ax.figure
        g = self.grid
        vals = self.values[k].astype(float)
        if self.kind == "min_time":
            vals = np.where(vals >= self.cap - TIME_CAP_MARGIN, np.nan, vals / self.control.M)
            label = "minimum time T* (forcing periods)"
        elif self.kind == "min_cost":
            vals = np.where(vals >= self.cap * (1 - COST_CAP_RTOL), np.nan, vals)
            label = "minimum cost (int u^2 dt + lam t)"
        else:
            vals = vals / self.control.M
            label = "hold time (forcing periods)"
        finite = vals[np.isfinite(vals)]
        vmax = float(np.percentile(finite, 99)) if finite.size else None  # a few edge states aside
        im = ax.imshow(vals.T, origin="lower", aspect="auto", cmap="viridis", vmin=0.0, vmax=vmax,
                       extent=(g.x_lo, g.x_hi, g.v_lo, g.v_hi))
        fig.colorbar(im, ax=ax, label=label + ("" if vmax is None else ", clipped at its 99th percentile"),
                     extend="max")
        ax.set_facecolor("0.85")  # grey: unreachable within the horizon (or leaving the grid)
        X, V = np.meshgrid(g.x, g.v, indexing="ij")
        ax.contour(X, V, self.params.energy(X, V), levels=[0.0], colors="w", linewidths=0.8)
        tm = _target_mask(self.target, self.params, g, self.control.M)[k].reshape(g.nx, g.nv)
        if self.hold is not None:
            tm = tm & (self.hold.values[k] >= self.hold.cap - HOLD_CAP_TOL)
        if tm.any():
            ax.contour(X, V, tm.astype(float), levels=[0.5], colors="r", linewidths=1.0)
        ax.set_xlabel("x")
        ax.set_ylabel("v")
        ax.set_title(title or f"{self.kind}: {_target_name(self.target)}, u_max = {self.u_max:g}, "
                     f"mu = {self.params.mu:g}, phase {phase:.3g}\n(white: H = 0, red: target, "
                     f"grey: not within {self.horizon_steps / self.control.M:g} periods)", fontsize=9)
        return fig


def _target_name(target) -> str:
    if isinstance(target, Well):
        s = f"well {target.sign:+d}"
        return s + (f", hold {target.hold_periods:g} T" if target.hold_periods else "")
    return f"{len(target.orbits)} orbit(s), r = {target.radius:g}"


class DPPolicy:
    """The DP feedback of a `ValueFunction` as a policy of the env's observations.

    ``policy(obs) -> actions`` for a batch ``obs (n, obs_dim)`` (``x, v, cos, sin, ...``): the
    slice from the observed forcing phase, then the level of `ValueFunction.best_level`;
    actions ``(n, 1)`` float32 normalized (``u = u_max * a``). ``predict`` is SB3's.
    """

    def __init__(self, vf: ValueFunction):
        self.vf = vf
        self.u_max = vf.u_max

    def __call__(self, obs) -> np.ndarray:
        obs = np.asarray(obs, dtype=np.float64)
        if obs.ndim != 2 or obs.shape[1] < 4:
            raise ValueError(f"obs must have shape (n, >= 4) (x, v, cos, sin, ...), got {obs.shape}")
        k = slice_of(np.arctan2(obs[:, 3], obs[:, 2]), self.vf.control.M)
        j, _ = self.vf.best_level(obs[:, 0], obs[:, 1], k)
        return self.vf.control.levels[j].astype(np.float32)[:, None]

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        obs = np.asarray(observation)
        if obs.ndim == 1:
            return self(obs[None])[0], state
        return self(obs), state


# ------------------------------------------------------------------------------ the solvers
def _setup(params, u_max, levels, grid, control_steps_per_period, substeps, horizon_periods):
    cg = _control_grid(params, u_max, levels, control_steps_per_period, substeps)
    grid = default_grid() if grid is None else _check_grid(grid)
    hp = check_positive("horizon_periods", horizon_periods, high=1e4)
    horizon = max(1, int(math.ceil(hp * cg.M - CEIL_GUARD)))
    return cg, grid, horizon


def _check_target(target):
    """A target: a `Well`, an `OrbitNeighbourhood`, or any object with their two
    methods ``contains(params, x, v, k, M) -> bool array`` (states ``(x, v)`` at slices ``k`` of
    ``M``) and ``box_mask(params, xlo, xhi, vlo, vhi, k, M) -> bool array`` (boxes that
    intersect the set: an outer test, for `lower_bound`)."""
    if not (callable(getattr(target, "contains", None)) and callable(getattr(target, "box_mask", None))):
        raise TypeError(f"target must be a Well, an OrbitNeighbourhood or an object with "
                        f"contains(params, x, v, k, M) and box_mask(params, xlo, xhi, vlo, vhi, k, M); "
                        f"got {type(target).__name__}")
    return target


def hold_time(params: OscillatorParams, u_max: float, target, *, grid=None, levels=(-1.0, 0.0, 1.0),
              horizon_periods: float = 10.0, control_steps_per_period: int = CONTROL_STEPS_PER_PERIOD, substeps: int = SUBSTEPS,
              _tables_cache=None) -> ValueFunction:
    """How long the state can be kept in ``target`` (a set: a Well's in-well rule or an orbit
    neighbourhood), up to ``horizon_periods``: the viability value ``E(z, k) = 0`` outside,
    else ``min(horizon, 1 + max_j E~(F_{k,j}(z), k+1))`` control steps.

    Returns a ``ValueFunction`` of kind ``"hold"``; its ``holdable(x, v, k)`` are the states
    that can be held for the whole horizon, and its policy keeps them held (ties: smallest |u|).
    """
    target = _check_target(target)
    cg, grid, horizon = _setup(params, u_max, levels, grid, control_steps_per_period, substeps,
                               horizon_periods)
    tab = _tables_cache or _tables(cg, grid)
    base = Well(target.sign) if isinstance(target, Well) else target  # the set itself
    inside = _target_mask(base, cg.params, grid, cg.M)
    E = np.zeros((cg.M, grid.nx * grid.nv))
    t0 = time.perf_counter()
    sweeps, res = _sweeps(E, tab.cell, tab.fx, tab.fv, inside, np.zeros(cg.levels.size), grid.nv,
                          float(horizon), horizon + 2, VI_TOL, True)
    stats = {"flow_seconds": tab.seconds, "solve_seconds": time.perf_counter() - t0,
             "sweeps": int(sweeps), "residual": float(res), "cap": float(horizon),
             "stage": np.zeros(cg.levels.size)}
    return ValueFunction("hold", E.reshape(cg.M, grid.nx, grid.nv), None, grid, cg, base, horizon,
                         0.0, stats)


def min_time(params: OscillatorParams, u_max: float, target, *, grid=None,
             levels=(-1.0, 0.0, 1.0), horizon_periods: float = 50.0,
             control_steps_per_period: int = CONTROL_STEPS_PER_PERIOD, substeps: int = SUBSTEPS) -> ValueFunction:
    """Minimum time to ``target`` on the env's control grid, by value iteration.

    Parameters
    ----------
    params : OscillatorParams
    u_max : float
        Force bound, ``0 < u_max <= 1e6``.
    target : Well or OrbitNeighbourhood
        ``Well(+1)``: the right well (env's in-well rule); ``Well(+1, hold_periods=h)``: reach
        a state of it that can be held for ``h`` periods (`hold_time`).
    grid : StateGrid, int or tuple, optional
        The (x, v) grid (default `default_grid`, 301 x 301); an int n gives n x n nodes.
    levels : sequence of float, optional
        Normalized control levels in [-1, 1] (default -1, 0, +1: bang-off-bang).
    horizon_periods : float, optional
        Times beyond this many periods count as unreachable (default 50).
    control_steps_per_period, substeps : int, optional
        The env's control grid (defaults 20 and 10, the env's).

    Returns
    -------
    ValueFunction
        ``.periods(x, v, phase)``, ``.policy``, ``.plot()``; ``.stats`` has the timings.

    Examples
    --------
    >>> vf = min_time(OscillatorParams(mu=0.05), 0.1, Well(+1), grid=101)  # doctest: +SKIP
    >>> vf.periods(-0.86, 0.0)                                             # doctest: +SKIP
    """
    target = _check_target(target)
    cg, grid, horizon = _setup(params, u_max, levels, grid, control_steps_per_period, substeps,
                               horizon_periods)
    tab = _tables(cg, grid)
    mask = _target_mask(target, cg.params, grid, cg.M)
    hold = None
    if isinstance(target, Well) and target.hold_periods > 0:
        hold = hold_time(cg.params, cg.u_max, target, grid=grid, levels=cg.levels,
                         horizon_periods=target.hold_periods, control_steps_per_period=cg.M,
                         substeps=cg.substeps, _tables_cache=tab)
        mask &= hold.values.reshape(cg.M, -1) >= hold.cap - HOLD_CAP_TOL
    cap = float(horizon + 1)
    T = np.full((cg.M, grid.nx * grid.nv), cap)
    stage = np.ones(cg.levels.size)
    t0 = time.perf_counter()
    sweeps, res = _sweeps(T, tab.cell, tab.fx, tab.fv, mask, stage, grid.nv, cap,
                          20 * horizon + 10, VI_TOL, False)
    stats = {"flow_seconds": tab.seconds, "solve_seconds": time.perf_counter() - t0,
             "sweeps": int(sweeps), "residual": float(res), "cap": cap, "stage": stage}
    return ValueFunction("min_time", T.reshape(cg.M, grid.nx, grid.nv), None, grid, cg, target,
                         horizon, 0.0, stats, hold)


def min_cost(params: OscillatorParams, u_max: float, target, *, effort_weight: float,
             grid=None, levels=None, horizon_periods: float = 50.0,
             control_steps_per_period: int = CONTROL_STEPS_PER_PERIOD, substeps: int = SUBSTEPS) -> ValueFunction:
    """Minimum of ``int u^2 dt + effort_weight * t`` to ``target`` on the env's control grid.

    ``effort_weight`` (lam > 0) is the price of time in units of force squared: lam -> inf
    gives the minimum-time policy, small lam the least-effort approach. Levels default to
    `EFFORT_LEVELS`, 0 and +-2^-i for i = 0..7 (geometric: a cheap approach is made of
    small kicks, down to u_max/128; powers of 2 are exact float32 actions). The
    other arguments are `min_time`'s. ``.cost(x, v, phase)`` is the optimal cost,
    ``.periods(...)`` the time its policy takes, ``.steps`` that time on the grid.
    """
    target = _check_target(target)
    lam = check_positive("effort_weight", effort_weight, high=1e12)
    levels = EFFORT_LEVELS if levels is None else levels
    cg, grid, horizon = _setup(params, u_max, levels, grid, control_steps_per_period, substeps,
                               horizon_periods)
    tab = _tables(cg, grid)
    mask = _target_mask(target, cg.params, grid, cg.M)
    stage = (cg.forces ** 2 + lam) * cg.dt
    # unreachable: the cost of the horizon at full force, plus one step
    cap = float((cg.u_max ** 2 + lam) * cg.dt * (horizon + 1))
    C = np.full((cg.M, grid.nx * grid.nv), cap)
    t0 = time.perf_counter()
    sweeps, res = _sweeps(C, tab.cell, tab.fx, tab.fv, mask, stage, grid.nv, cap,
                          20 * horizon + 10, VI_TOL * float(stage.max()), False)
    steps = _policy_time(C, tab, mask, stage, grid.nv, cap, horizon)
    stats = {"flow_seconds": tab.seconds, "solve_seconds": time.perf_counter() - t0,
             "sweeps": int(sweeps), "residual": float(res), "cap": cap, "stage": stage}
    return ValueFunction("min_cost", C.reshape(cg.M, grid.nx, grid.nv),
                         steps.reshape(cg.M, grid.nx, grid.nv), grid, cg, target, horizon, lam, stats)


def _policy_time(C, tab, mask, stage, nv, cap, horizon):
    """Control steps to the target along the greedy policy of ``C`` (policy evaluation)."""
    M, L, N = tab.cell.shape
    j = _greedy(C, tab.cell, tab.fx, tab.fv, stage, nv, cap)
    cell = np.take_along_axis(tab.cell, j[:, None, :], 1)
    fx = np.take_along_axis(tab.fx, j[:, None, :], 1)
    fv = np.take_along_axis(tab.fv, j[:, None, :], 1)
    S = np.full((M, N), float(horizon + 1))
    _sweeps(S, cell, fx, fv, mask, np.ones(1), nv, float(horizon + 1), 20 * horizon + 10, VI_TOL, False)
    return S


@njit(cache=True)
def _greedy(V, cell, fx, fv, stage, nv, cap):
    M, L, N = cell.shape
    out = np.zeros((M, N), dtype=np.int64)
    for k in range(M):
        Vn = V[(k + 1) % M]
        for i in range(N):
            best = cap
            bj = 0
            for j in range(L):
                c = cell[k, j, i]
                if c < 0:
                    continue
                val = stage[j] + _interp(Vn, c, fx[k, j, i], fv[k, j, i], nv)
                if val < best - TIE_TOL:
                    best = val
                    bj = j
            out[k, i] = bj
    return out


# ---------------------------------------------------------------------------- lower bounds
def energy_floor(params: OscillatorParams, u_max: float, target, x, v) -> np.ndarray:
    """The elementary energy bound on the time (forcing periods) to enter a `Well`.

    Along any trajectory ``dH/dt = v (mu cos(omega t) + u) - alpha v sgn(v)|v|^p <=
    |v| (mu + u_max)`` and ``|v| <= sqrt(2 (H - V_b))`` (``V_b`` the well bottom's energy, the
    potential's minimum), so ``d sqrt(2 (H - V_b))/dt <= mu + u_max``. A state on the other side
    of the barrier must reach ``H = 0`` to cross ``x = 0``, which takes at least
    ``(sqrt(-2 V_b) - sqrt(2 (H0 - V_b))) / (mu + u_max)``: from the well bottom,
    ``sqrt(2 dV)/(mu + u_max)``. 0 for states on the well's side or above the barrier. (A bound
    for the exact flow; the env's RK4 map differs from it by its truncation error, ~1e-8 per
    period at the default step.) Other targets: 0.
    """
    x = np.asarray(x, dtype=np.float64)
    v = np.asarray(v, dtype=np.float64)
    if not isinstance(target, Well) or not params.is_double_well:
        return np.zeros(np.broadcast_shapes(x.shape, v.shape))
    Vb = float(params.potential(params.well_bottom))
    H = params.energy(x, v)
    other = (np.sign(x) != target.sign) & (H < 0.0)
    gap = np.sqrt(-2.0 * Vb) - np.sqrt(np.maximum(2.0 * (H - Vb), 0.0))
    t = np.where(other, np.maximum(gap, 0.0) / (params.mu + u_max), 0.0)
    return t / params.period


@dataclasses.dataclass(eq=False)
class LowerBound:
    """A certified lower bound on the minimum time to a target (`lower_bound`).

    ``periods(x, v, phase)`` is the larger of the box-graph bound (``table``, a
    `analysis._lower_bound.BoundTable`, or an `analysis._lower_bound.AdaptiveBoundTable` with
    ``refine_at``) and the `energy_floor`; ``inf`` where the
    graph proves the target unreachable within ``horizon_periods`` (no admissible control,
    ``|u| <= u_max`` at every instant, gets there sooner), 0 outside the boxes' domain (no claim).
    """

    table: object
    target: object
    u_max: float
    horizon_periods: float

    @property
    def params(self) -> OscillatorParams:
        return self.table.params

    def steps(self, x, v, phase=0.0) -> np.ndarray:
        """The graph bound in control steps (``horizon_steps + 1``: beyond the horizon)."""
        k = slice_of(phase, self.table.control_steps_per_period)
        return self.table.steps_at(x, v, k)

    def periods(self, x, v, phase=0.0) -> np.ndarray:
        """Lower bound on the minimum time (forcing periods) from ``(x, v)`` at ``phase``."""
        M = self.table.control_steps_per_period
        st = np.asarray(self.steps(x, v, phase), dtype=np.float64)
        out = np.where(st > self.table.horizon_steps, np.inf, st / M)
        return np.maximum(out, energy_floor(self.params, self.u_max, self.target, x, v))[()]

    def plot(self, phase: float = 0.0, ax=None):
        """The graph bound at ``phase`` over the domain (forcing periods); returns the Figure."""
        t = self.table
        k = int(slice_of(phase, t.control_steps_per_period))
        ax = axes(ax, figsize=(6.4, 5.0))
        if hasattr(t, "image"):   # adaptive boxes: read on a raster
            steps, extent = t.image(k)
            what = f"{t.leaves} adaptive boxes ({t.base[0]}x{t.base[1]} base)"
        else:
            steps, extent = t.steps[k], (t.x_edges[0], t.x_edges[-1], t.v_edges[0], t.v_edges[-1])
            what = f"{t.boxes[0]}x{t.boxes[1]} boxes"
        vals = np.where(steps > t.horizon_steps, np.nan, steps / t.control_steps_per_period)
        im = ax.imshow(vals.T, origin="lower", aspect="auto", cmap="viridis", extent=extent)
        ax.figure.colorbar(im, ax=ax, label="certified lower bound (forcing periods)")
        ax.set_xlabel("x")
        ax.set_ylabel("v")
        ax.set_title(f"lower bound: {_target_name(self.target)}, u_max = {self.u_max:g}, "
                     f"{what}, phase {phase:.3g}", fontsize=9)
        return ax.figure


def lower_bound(params: OscillatorParams, u_max: float, target, *, boxes=301, domain=None,
                horizon_periods: float = 50.0, control_steps_per_period: int = CONTROL_STEPS_PER_PERIOD,
                substeps: int = SUBSTEPS, state_samples: int = 3, control_samples: int = 3,
                safety: float = 2.0, control_margin: str = "chord", refine_at=None,
                max_boxes: int = 2_000_000, max_depth: int = 5, path_slack: int = 1,
                patience: int = 3, progress: bool = False) -> LowerBound:
    """A certified lower bound on the minimum time to ``target`` on the env's control grid.

    Set-oriented (Junge & Osinga 2004; Gruene & Junge 2005): the domain is cut into boxes, each
    box's image under the one-interval map for **every** ``|u| <= u_max`` is enclosed (sampled
    images inflated by measured constants times ``safety``: the one assumption, see
    `analysis._lower_bound`; by default the control margin is the ``"chord"`` one, which
    covers the distance of the image curve from its chords between the control samples with
    the measured change of dF/du, since the map is nearly affine in u), and shortest paths on that graph bound the minimum
    number of control steps from below; the `energy_floor` is a second, independent
    floor. A ``Well(sign, hold_periods)`` target is bounded by its entry (holding can only take
    longer).

    Parameters
    ----------
    boxes : int or (nx, nv)
        Boxes per axis (default 301); the slack of the bound is about a box per step.
    domain : (x_lo, x_hi, v_lo, v_hi), optional
        Default: `default_grid`'s bounds.
    horizon_periods : float
        Bounds beyond this are reported as ``inf`` (unreachable within it).
    state_samples, control_samples, safety, control_margin :
        See `analysis._lower_bound.graph_lower_bound` (``control_margin="lipschitz"``: the
        plain Lipschitz margin, looser).
    refine_at : array_like of (x, v) or (x, v, phase), optional
        None (default): the uniform ``boxes`` grid. Else adaptive subdivision (GAIO-style,
        `analysis._lower_bound.adaptive_lower_bound`): ``boxes`` is the base grid (101 is a good
        start), and the boxes on the bound's near-optimal paths from these states are quartered,
        round after round, each quarter with its own enclosure (the same sampled construction
        and the same one assumption, at its own size) intersected with its parent's. The bound
        is valid at every state and every round, and never falls from round to round; it is
        tightest at and near these states (``phase`` in radians, default 0, read at the nearest
        slice as `slice_of`).
    max_boxes, max_depth, path_slack, patience :
        With ``refine_at``: the budget of leaf boxes over all phase slices, the most halvings of a
        base box, the paths followed (up to ``path_slack`` control steps longer than the bound),
        and the rounds without a rise before it stops (``max_leaves``, ``max_depth``, ``slack``
        and ``patience`` of `analysis._lower_bound.adaptive_lower_bound`). The rounds are in
        ``LowerBound.table.rounds``.
    """
    target = _check_target(target)
    cg = _control_grid(params, u_max, (-1.0, 1.0), control_steps_per_period, substeps)
    hp = check_positive("horizon_periods", horizon_periods, high=1e4)
    horizon = max(1, int(math.ceil(hp * cg.M - CEIL_GUARD)))
    if domain is None:
        g = default_grid(3)
        domain = (g.x_lo, g.x_hi, g.v_lo, g.v_hi)
    bx = (boxes, boxes) if isinstance(boxes, (int, np.integer)) and not isinstance(boxes, bool) else boxes
    entry = Well(target.sign) if isinstance(target, Well) else target
    M = cg.M

    def target_boxes(xlo, xhi, vlo, vhi, k):
        return entry.box_mask(cg.params, xlo, xhi, vlo, vhi, np.full(np.shape(xlo), k), M)

    kw = dict(domain=domain, boxes=bx, control_steps_per_period=M, substeps=cg.substeps,
              horizon_steps=horizon, state_samples=state_samples, control_samples=control_samples,
              safety=safety, control_margin=control_margin, progress=progress)
    if refine_at is None:
        table = graph_lower_bound(cg.params, cg.u_max, target_boxes, **kw)
    else:
        try:
            pts = np.array(refine_at, dtype=np.float64)
        except (TypeError, ValueError):
            raise ValueError(f"refine_at={refine_at!r} must be states (x, v) or (x, v, phase)") from None
        pts = pts.reshape(1, -1) if pts.ndim == 1 else pts
        if pts.ndim != 2 or pts.shape[1] not in (2, 3) or pts.shape[0] == 0:
            raise ValueError(f"refine_at={refine_at!r} must be states (x, v) or (x, v, phase), "
                             f"shape (n, 2) or (n, 3)")
        if not np.all(np.isfinite(pts)):
            raise ValueError(f"refine_at={refine_at!r} must be finite")
        phase = pts[:, 2] if pts.shape[1] == 3 else np.zeros(pts.shape[0])
        queries = np.column_stack([pts[:, 0], pts[:, 1], slice_of(phase, M)])
        table = adaptive_lower_bound(cg.params, cg.u_max, target_boxes, queries=queries,
                                     max_leaves=max_boxes, max_depth=max_depth, slack=path_slack,
                                     patience=patience, **kw)
    return LowerBound(table, entry, cg.u_max, float(hp))
