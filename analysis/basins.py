"""Basins of attraction on a grid of initial conditions at a given forcing phase.

Every grid point ``(x0, v0)`` is a lane of the batched SIMD kernel, started at the time
``t0 = phase/omega`` (so the forcing phase at the start is ``phase``) and sampled on the
stroboscopic section of the same phase, ``t0 + kT``, after a transient. Two labellings:

``method="well"``
    Which well the attractor lives in: +1 if every recorded section point has x > 0, -1 if every
    one has x < 0, 0 if the motion visits both wells (cross-well periodic or chaotic motion).
    With ``x_min/x_max`` this is the paper's notion of which well the oscillator settles in.
``method="attractor"``
    Attractor labels by stroboscopic clustering: the smallest period n <= ``max_period`` with
    ``|z_{k+n} - z_k| < tol`` over the recorded window identifies a period-n orbit; orbits are
    merged when their section points agree within ``10*tol`` (a cycle is represented by its
    point of smallest x). Labels 0, 1, ... in order of decreasing basin size, -1 for points whose
    motion is not periodic within the window (chaotic or not yet converged).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from dwo_env.defaults import STEPS_PER_PERIOD
from dwo_env.params import OscillatorParams

from ._checks import check_float, check_int, check_params, check_schedule, check_stability
from ._drivers import run_open
from ._results import lane_params

__all__ = ["basins", "Basins", "Attractor"]


@dataclasses.dataclass
class Attractor:
    """A periodic attractor found by [`basins`][analysis.basins.basins] (method "attractor")."""

    label: int
    period: int
    points: np.ndarray   # (period, 2): its section points (x, v), starting at smallest x
    fraction: float      # share of the grid in its basin
    well: int            # +1 / -1 if all points on one side, 0 otherwise


@dataclasses.dataclass
class Basins:
    """Labels on the grid: ``labels[i_v, i_x]`` for the initial condition ``(x[i_x], v[i_v])``."""

    x: np.ndarray
    v: np.ndarray
    labels: np.ndarray
    method: str
    phase: float
    attractors: list[Attractor]

    def fractions(self) -> dict[int, float]:
        """Share of the grid per label."""
        vals, counts = np.unique(self.labels, return_counts=True)
        return {int(a): float(b) / self.labels.size for a, b in zip(vals, counts)}


def _grid(name, rng, n):
    try:
        lo, hi = (float(r) for r in rng)
    except (TypeError, ValueError):
        raise ValueError(f"{name}={rng!r} must be a pair (low, high)") from None
    if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
        raise ValueError(f"{name}={rng!r} is out of range: allowed finite low < high")
    return np.linspace(lo, hi, n)


def basins(params: OscillatorParams, x_range=(-2.0, 2.0), v_range=(-2.0, 2.0), resolution=101, *,
           phase: float = 0.0, transient_periods: int = 200, periods: int = 32,
           steps_per_period: int = STEPS_PER_PERIOD, method: str = "well", tol: float = 1e-6,
           max_period: int = 8, progress: bool | None = None,
           parallel: bool | None = None) -> Basins:
    """Basins of attraction of the uncontrolled oscillator on a grid of initial conditions.

    Parameters
    ----------
    params : OscillatorParams
        Physical constants.
    x_range, v_range : (float, float)
        Grid extent in x0 and v0.
    resolution : int or (int, int)
        Grid points per axis, or ``(n_x, n_v)`` (each >= 2).
    phase : float
        Forcing phase at the start, in [0, 2*pi) (``t0 = phase/omega``); also the section phase.
    transient_periods : int
        Periods discarded before labelling (default 200).
    periods : int
        Section points recorded per initial condition (default 32; >= 2*max_period for the
        attractor method).
    steps_per_period : int
        RK4 steps per forcing period (default 200).
    method : str
        "well" or "attractor" (see the module docstring).
    tol : float
        Periodicity tolerance of the attractor method (section-point distance).
    max_period : int
        Largest period the attractor method looks for.
    progress, parallel
        As [`analysis.bifurcation.bifurcation_diagram`][analysis.bifurcation.bifurcation_diagram].

    Returns
    -------
    Basins
    """
    check_params(params)
    tr, n, spp, _ = check_schedule(transient_periods, periods, steps_per_period)
    if method not in ("well", "attractor"):
        raise ValueError(f"method={method!r}: allowed 'well' or 'attractor'")
    if np.ndim(resolution) == 0:
        nx = nv = check_int("resolution", resolution, 2)
    else:
        if len(resolution) != 2:
            raise ValueError(f"resolution={resolution!r}: give an int or (n_x, n_v)")
        nx = check_int("resolution", resolution[0], 2)
        nv = check_int("resolution", resolution[1], 2)
    xg = _grid("x_range", x_range, nx)
    vg = _grid("v_range", v_range, nv)
    # the env's stability check, at the grid's corners (the largest start energy)
    check_stability(params, spp, [xg[0], xg[-1]], [vg[0], vg[-1]])
    ph = check_float("phase", phase)
    if not 0.0 <= ph < 2.0 * math.pi:
        raise ValueError(f"phase={phase!r} is out of range: allowed 0 <= phase < 2*pi")
    tol = check_float("tol", tol, positive=True)
    max_period = check_int("max_period", max_period, 1)
    if method == "attractor" and n < 2 * max_period:
        raise ValueError(f"periods={n} is out of range for method='attractor': allowed periods >= "
                         f"2*max_period = {2 * max_period}")
    X, V = np.meshgrid(xg, vg)
    x0 = np.ascontiguousarray(X.ravel())
    v0 = np.ascontiguousarray(V.ravel())
    lp = lane_params(params, n=x0.size)
    run = run_open(lp, x0, v0, transient=tr, periods=n, spp=spp, lyap=False, n_strobe=n,
                     nsec=0, frac=0.0, anchor=ph, progress=progress, parallel=parallel,
                     desc="basins")
    sx, sv = run.sx, run.sv
    finite = np.all(np.isfinite(sx) & np.isfinite(sv), axis=0)
    if method == "well":
        lab = np.where(np.all(sx > 0, axis=0), 1, np.where(np.all(sx < 0, axis=0), -1, 0))
        lab = np.where(finite, lab, 0)
        return Basins(x=xg, v=vg, labels=lab.reshape(nv, nx).astype(np.int64), method=method,
                      phase=ph, attractors=[])
    labels, attractors = _cluster(sx, sv, finite, tol, max_period)
    return Basins(x=xg, v=vg, labels=labels.reshape(nv, nx), method=method, phase=ph,
                  attractors=attractors)


def _cluster(sx, sv, finite, tol, max_period):
    """Period detection and greedy merging of the cycles (see the module docstring)."""
    n, L = sx.shape
    period = np.zeros(L, dtype=np.int64)
    for k in range(1, max_period + 1):
        d = np.maximum(np.abs(sx[k:] - sx[:-k]), np.abs(sv[k:] - sv[:-k])).max(axis=0)
        new = (period == 0) & (d < tol) & finite
        period[new] = k
    labels = np.full(L, -1, dtype=np.int64)
    found: list[tuple[int, np.ndarray]] = []
    counts: list[int] = []
    for i in np.flatnonzero(period > 0):
        k = int(period[i])
        cyc = np.stack([sx[-k:, i], sv[-k:, i]], axis=1)
        j0 = int(np.argmin(cyc[:, 0]))
        cyc = np.roll(cyc, -j0, axis=0)
        for lab, (kk, pts) in enumerate(found):
            if kk == k and np.max(np.abs(pts - cyc)) < 10 * tol:
                labels[i] = lab
                counts[lab] += 1
                break
        else:
            found.append((k, cyc))
            counts.append(1)
            labels[i] = len(found) - 1
    order = np.argsort(-np.array(counts, dtype=np.int64), kind="stable") if found else np.array([], int)
    remap = np.full(len(found) + 1, -1, dtype=np.int64)
    attractors = []
    for new, old in enumerate(order):
        remap[old] = new
        k, pts = found[old]
        well = 1 if np.all(pts[:, 0] > 0) else (-1 if np.all(pts[:, 0] < 0) else 0)
        attractors.append(Attractor(label=new, period=k, points=pts, fraction=counts[old] / L,
                                    well=well))
    labels = np.where(labels >= 0, remap[labels], -1)
    return labels, attractors
