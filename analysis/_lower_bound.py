"""Certified set-oriented lower bound on the minimum time to a target (private; the public
wrapper is ``analysis.optimal_control.lower_bound``).

The method is the box-graph bound of Junge & Osinga (ESAIM COCV 10, 2004) and Gruene & Junge
(Syst. Control Lett. 54, 2005), on the env's own control grid:

* the state space is a box ``domain = (x_lo, x_hi, v_lo, v_hi)`` cut into ``nx x nv`` equal boxes,
  times the ``M = control_steps_per_period`` phase slices (slice ``k`` starts at ``t = k*dt``,
  ``dt = T/M``);
* the one-interval map ``F_k(z, u)`` is exactly the env's: ``substeps`` RK4 steps of
  ``h = dt/substeps`` with ``u`` held, through `dwo_env.dynamics.batch_kernel`;
* every box ``B`` at slice ``k`` gets an outer enclosure of ``{F_k(z, u): z in B, |u| <= u_max}``
  (every ``u`` in the interval, not only some levels), see below; the graph has an edge from
  ``(B, k)`` to every box at slice ``k + 1`` that meets the enclosure, and to an "outside" node
  (bound 0, no claim beyond the domain) when the enclosure leaves the domain;
* shortest paths to the target boxes (boxes that meet the target set) by backward Bellman sweeps.

Why it is a lower bound. If some admissible control takes a state ``z_0`` of box ``B_0`` at slice
``k`` into the target in ``n`` control steps, the states ``z_j`` lie in boxes ``B_j`` and each
``z_{j+1} = F(z_j, u_j)`` lies in the enclosure of ``B_j`` and in ``B_{j+1}``: the boxes are a path
of ``n`` edges to a target box (or to "outside" earlier). So the graph distance ``d(B_0, k) <= n``
for every such control: ``d`` bounds the minimum number of control steps from below, for every
state in the box. The target counts at the control instants only (as the env's task rules read it).
Slice k's map starts from the phase ``(cos, sin)(omega*k*dt)``; the env reaches it by rotations,
which differ in the last bits (~1e-15 in the state after an interval), far inside the margins.

The enclosure and the one assumption it rests on
------------------------------------------------
``state_samples**2`` points cell-centred in the box (the centres of an ``S x S`` sub-grid, so every
point of the box lies within half a sample spacing ``s_j/2`` of a sample in each coordinate) times
``control_samples`` values of ``u`` spanning ``[-u_max, u_max]`` (ends included) are mapped; their
images' bounding rectangle is inflated, per output coordinate ``i``, by

    safety * sum_j L_ij * s_j / 2          (j over x, v, u)

where ``L_ij`` is the largest finite-difference quotient ``|F_i(a) - F_i(b)| / s_j`` over the pairs
of neighbouring samples ``a, b`` (neighbours along input ``j``) of the box. Every ``(z, u)`` is
reached from its nearest sample by moving one coordinate at a time inside the box, so the rectangle
holds the exact image **provided the measured constants times ``safety`` bound the true Lipschitz
constants of F over the box**. That is the one assumption: it is not proved, it is measured. A
dense-sampling test (``tests/analysis/test_lower_bound.py``) checks it on random boxes, the v = 0
band and the boxes with the largest measured constants.

``control_margin="chord"`` replaces the u term: the images at the sampled u's are already in the
rectangle, so between two u samples only the distance from the chord counts, at most
``s_u/2 * sup|dF_i/du - chord slope|``, bounded by ``safety`` times the largest change of the u
quotient between neighbouring u intervals (the same kind of assumption, on the variation of
dF/du instead of its size). The one-interval map is nearly affine in u, so this margin is about
ten times smaller, and the u margin is what dominates the Lipschitz form: at 301 boxes the
Lipschitz u margin in v is ``safety * 0.29 * u_max/2``, 2.4 box widths at u_max = 0.1. Jump task,
mu = 0.05, u_max = 0.1, 301^2 boxes, from the left well's bottom: 11 control steps with the
Lipschitz margin, 23 with the chord margin.

Fractional damping (p = 0.5). ``sgn(v)|v|^p`` has an infinite slope at v = 0, so the RK4 map is
only Hoelder-1/2 in a thin band of states whose RK4 stage velocities pass near 0: there the true
``dF/dv`` is unbounded (``1 - h*alpha/(2 sqrt|v|)`` per stage dives to -inf), so strictly the
assumption fails in that band; what matters is the size of the effect. Measured (mu = 0.05,
alpha = 0.1, h = T/200 = 0.0286, v in [-1.5, 1.5]): finite-difference quotients dv'/dv across v = 0
stay below 1 down to spacings of 1e-7 and exceed 5 only at 1e-9 (the band where
``|1 - h*alpha/(2 sqrt|v|)| > 1`` is ``|v| < (h*alpha/4)^2 = 5e-7``); at box-sample spacings the
measured quotients in the boxes around v = 0 dip a few per cent below the rest (0.96 against 1.03
at 301 boxes: the damping compresses there), and the largest over all boxes are
``L = [[1.075, 0.288, 0.041], [0.817, 1.039, 0.289]]`` (x', v' against x, v, u). The Hoelder part a
stage near v = 0 adds is at most about ``(h*alpha/3)*sqrt(s/2) ~ 4e-5`` at 301 boxes (s = 0.0033),
far below the margin ``(safety - 1)*L*s/2 ~ 2e-3`` that the identity part alone provides. For much
larger ``alpha*h`` or much finer boxes (``h*alpha`` comparable with ``sqrt(s)``) the band would
need an explicit Hoelder term.

Monotonicity. Exactly, by construction: a larger ``safety`` (same samples and quotients, larger
margins) or a larger target set never raises the bound. For exact image enclosures a larger
``u_max`` never raises it and a nested refinement (each box halved, ``nx -> 2*nx``; ``2*nx - 1``
boxes do not nest) never lowers it; the sampled enclosures inherit both only where they nest in
the same way (a child's enclosure inside its parent's, the u_max enclosure inside the larger
one's), which the margins make typical but not certain: the tests check that premise on every
node, then the conclusion.

Adaptive subdivision (`adaptive_lower_bound`). The graph's slack is about a box per control
step; refining everywhere costs the square of the resolution, so the boxes on the bound's
near-optimal paths from given query states are quartered instead, round after round (GAIO-style),
each quarter enclosed by the same construction at its own size (so the same one assumption, at
the quarters' sizes too: the dense-sampling test covers them) and intersected with its parent's
enclosure. That makes the refined bound non-decreasing at every state, exactly.

Index arithmetic: box ``i`` is ``[x_lo + i*wx, x_lo + (i+1)*wx]``; a point's box is
``floor((x - x_lo)/wx)`` (clipped at the closed domain's top edge). An enclosure's index rectangle
is widened by a relative ``EDGE_EPS`` of a box on each side and the target test sees the box edges
widened the same, so rounding at a box edge can only add edges (a smaller, still valid bound).
"""

from __future__ import annotations

import dataclasses
import math
import time

import numpy as np
from numba import njit

from dwo_env import dynamics
from dwo_env.defaults import CONTROL_STEPS_PER_PERIOD, SUBSTEPS
from dwo_env.params import OscillatorParams, check_params, check_stability
from dwo_env.validation import check_float, check_int

__all__ = ["AdaptiveBoundTable", "BoundTable", "adaptive_lower_bound", "graph_lower_bound",
           "slice_enclosures"]

#: Relative widening (in box widths) of an enclosure's index rectangle and of the target test's box
#: edges: covers the rounding of ``x_lo + i*wx`` against ``floor((x - x_lo)/wx)``.
EDGE_EPS = 1e-9
#: Lanes per batch of the sampled one-interval maps (5 float64 arrays: ~40 MB at 1e6).
CHUNK_LANES = 1_000_000
#: Largest number of boxes per axis (memory: the enclosures are 16 bytes per box and slice).
MAX_BOXES = 4001


def _query(x, v, k):
    """The query states of a bound's ``steps_at``: ``x, v, k`` broadcast together, ``k`` as
    integers. ValueError for a non-finite ``x`` or ``v`` or a ``k`` that is not an integer."""
    x, v, k = np.broadcast_arrays(np.asarray(x, dtype=np.float64),
                                  np.asarray(v, dtype=np.float64), np.asarray(k))
    for name, a in (("x", x), ("v", v)):
        if not np.all(np.isfinite(a)):
            raise ValueError(f"{name} must be finite, got {a[~np.isfinite(a)][:3]}")
    if k.dtype.kind not in "iu":
        if k.dtype.kind != "f" or not np.all(np.isfinite(k)) or np.any(k != np.round(k)):
            raise ValueError(f"k must be an integer phase slice, got {k.ravel()[:3]}")
    return x, v, k.astype(np.int64)


@dataclasses.dataclass
class BoundTable:
    """Graph lower bound on the minimum number of control steps to a target.

    ``steps[k, i, j]`` bounds from below the number of control steps that any control with
    ``|u| <= u_max`` needs from any state of box ``(i, j)`` (``x`` box i, ``v`` box j) at phase
    slice ``k`` (``t = k*dt``); ``horizon_steps + 1`` means "more than the horizon" (itself a
    valid lower bound). Boxes whose enclosure leaves the domain have bound at most 1.

    Attributes
    ----------
    steps : ndarray, shape (M, nx, nv), int32
    x_edges, v_edges : ndarray
        Box edges, ``x_lo + i*wx`` (length nx + 1) and ``v_lo + j*wv`` (nv + 1).
    domain : tuple of 4 floats
    boxes : (nx, nv)
    control_steps_per_period, substeps : int
        The env's control grid (``dt = T/M``, ``h = dt/substeps``).
    dt : float
    horizon_steps : int
    u_max, safety : float
    state_samples, control_samples : int
    control_margin : str
        ``"lipschitz"`` or ``"chord"`` (see `graph_lower_bound`).
    lipschitz : ndarray, shape (2, 4)
        Largest measured quotient ``L_ij`` (rows x', v'; columns x, v, u, and the change of the u
        quotient between neighbouring u intervals) over every box inside the domain and every slice.
    lipschitz_by_slice : ndarray, shape (M, 2, 4)
    outside_fraction : float
        Share of (box, slice) nodes whose enclosure leaves the domain.
    sweeps : int
        Bellman passes over all slices until no value changed.
    seconds : dict
        Wall time of the enclosures and of the sweeps.
    params : OscillatorParams
    """

    steps: np.ndarray
    x_edges: np.ndarray
    v_edges: np.ndarray
    domain: tuple
    boxes: tuple
    control_steps_per_period: int
    substeps: int
    dt: float
    horizon_steps: int
    u_max: float
    safety: float
    control_margin: str
    state_samples: int
    control_samples: int
    lipschitz: np.ndarray
    lipschitz_by_slice: np.ndarray
    outside_fraction: float
    sweeps: int
    seconds: dict
    params: OscillatorParams

    def _box(self, x, v):
        x_lo, x_hi, v_lo, v_hi = self.domain
        nx, nv = self.boxes
        inside = (x >= x_lo) & (x <= x_hi) & (v >= v_lo) & (v <= v_hi)
        wx = (x_hi - x_lo) / nx
        wv = (v_hi - v_lo) / nv
        with np.errstate(invalid="ignore"):
            i = np.clip(np.floor((x - x_lo) / wx), 0, nx - 1)
            j = np.clip(np.floor((v - v_lo) / wv), 0, nv - 1)
        return inside, np.where(inside, i, 0).astype(np.intp), np.where(inside, j, 0).astype(np.intp)

    def steps_at(self, x, v, k=0):
        """The bound (control steps) at states ``(x, v)`` and phase slice ``k`` (broadcast).

        ``k`` is taken modulo M (the slices repeat every period). A point on an edge shared by two
        boxes reads the box above it (both bounds are valid there); outside the closed domain the
        bound is 0 (no claim).

        Raises
        ------
        ValueError
            For a non-finite ``x`` or ``v`` or a ``k`` that is not an integer.
        """
        x, v, k = _query(x, v, k)
        k = k % self.control_steps_per_period
        inside, i, j = self._box(x, v)
        return np.where(inside, self.steps[k, i, j], 0).astype(np.int32)[()]

    def periods_at(self, x, v, phase=0.0):
        """The bound in forcing periods (``steps / M``) at ``(x, v)`` and forcing phase ``phase``.

        ``phase`` (radians of ``omega*t``) maps to the nearest slice,
        ``rint(mod(phase, 2 pi) * M / (2 pi)) mod M`` as ``agents.controllers.OGY._interval``; the
        bound is certified at the slice phases (the env's control instants).
        """
        phase = np.asarray(phase, dtype=np.float64)
        if not np.all(np.isfinite(phase)):
            raise ValueError(f"phase must be finite, got {phase}")
        M = self.control_steps_per_period
        k = np.rint(np.mod(phase, 2 * np.pi) * M / (2 * np.pi)).astype(np.intp) % M
        return self.steps_at(x, v, k) / M


# --------------------------------------------------------------------------------- kernels
@njit(cache=True)
def _fill_samples(i0, i1, nv, x_lo, wx, v_lo, wv, S, levels, X, V, U):
    """Sample lanes of the boxes of x rows ``i0 <= i < i1`` (all v boxes): box-major, then the
    x sample, the v sample, the control level (innermost)."""
    C = levels.shape[0]
    n = 0
    for i in range(i0, i1):
        xb = x_lo + i * wx
        for j in range(nv):
            vb = v_lo + j * wv
            for a in range(S):
                xs = xb + (a + 0.5) * wx / S
                for b in range(S):
                    vs = vb + (b + 0.5) * wv / S
                    for c in range(C):
                        X[n] = xs
                        V[n] = vs
                        U[n] = levels[c]
                        n += 1


@njit(cache=True)
def _box_image(X1, V1, o, S, C, sx, sv, su, safety, chord, L):
    """One box's images (lanes ``o .. o + S*S*C`` of ``X1, V1``): fills ``L`` (2, 4) with the
    measured quotients (j = x, v, u, and the largest change of the u quotient between
    neighbouring u intervals) and returns ``(xmin, xmax, vmin, vmax, gx, gv, finite)``: the
    samples' bounding rectangle and the margins ``safety * sum_j L_ij s_j / 2`` (``chord``: the
    u term from the change of the u quotient, else from the u quotient itself)."""
    per = S * S * C
    xmin = math.inf
    xmax = -math.inf
    vmin = math.inf
    vmax = -math.inf
    finite = True
    for n in range(o, o + per):
        xi = X1[n]
        vi = V1[n]
        if not (math.isfinite(xi) and math.isfinite(vi)):
            finite = False
        xmin = min(xmin, xi)
        xmax = max(xmax, xi)
        vmin = min(vmin, vi)
        vmax = max(vmax, vi)
    lxx = 0.0
    lxv = 0.0
    lxu = 0.0
    lvx = 0.0
    lvv = 0.0
    lvu = 0.0
    cxu = 0.0
    cvu = 0.0
    for a in range(S):
        for b in range(S):
            for c in range(C):
                n = o + (a * S + b) * C + c
                if a + 1 < S:
                    m = n + S * C
                    lxx = max(lxx, abs(X1[m] - X1[n]) / sx)
                    lvx = max(lvx, abs(V1[m] - V1[n]) / sx)
                if b + 1 < S:
                    m = n + C
                    lxv = max(lxv, abs(X1[m] - X1[n]) / sv)
                    lvv = max(lvv, abs(V1[m] - V1[n]) / sv)
                if c + 1 < C and su > 0.0:
                    m = n + 1
                    qx = (X1[m] - X1[n]) / su
                    qv = (V1[m] - V1[n]) / su
                    lxu = max(lxu, abs(qx))
                    lvu = max(lvu, abs(qv))
                    if c + 2 < C:
                        cxu = max(cxu, abs((X1[m + 1] - X1[m]) / su - qx))
                        cvu = max(cvu, abs((V1[m + 1] - V1[m]) / su - qv))
    L[0, 0] = lxx
    L[0, 1] = lxv
    L[0, 2] = lxu
    L[0, 3] = cxu
    L[1, 0] = lvx
    L[1, 1] = lvv
    L[1, 2] = lvu
    L[1, 3] = cvu
    mxu = cxu if chord else lxu
    mvu = cvu if chord else lvu
    gx = safety * 0.5 * (lxx * sx + lxv * sv + mxu * su)
    gv = safety * 0.5 * (lvx * sx + lvv * sv + mvu * su)
    return xmin, xmax, vmin, vmax, gx, gv, finite


@njit(cache=True)
def _enclose(X1, V1, nbox, S, C, sx, sv, su, safety, chord, x_lo, x_hi, nx, wx, v_lo, v_hi, nv,
             wv, eps, rect, outside, L):
    """Per box (``nbox`` consecutive blocks of ``S*S*C`` lanes of images ``X1, V1``): the
    measured quotients ``L[b]`` and margins (`_box_image`), the inflated bounding rectangle and
    its index rectangle ``rect[b] = (ix_lo, ix_hi, iv_lo, iv_hi)`` (clipped to the grid);
    ``outside[b]`` when the enclosure leaves the domain or an image is not finite."""
    per = S * S * C
    for bx in range(nbox):
        xmin, xmax, vmin, vmax, gx, gv, finite = _box_image(X1, V1, bx * per, S, C, sx, sv, su,
                                                            safety, chord, L[bx])
        lo_x = xmin - gx
        hi_x = xmax + gx
        lo_v = vmin - gv
        hi_v = vmax + gv
        out = not finite or not (lo_x >= x_lo and hi_x <= x_hi and lo_v >= v_lo and hi_v <= v_hi)
        outside[bx] = out
        if finite:
            a0 = math.floor((lo_x - x_lo) / wx - eps)
            a1 = math.floor((hi_x - x_lo) / wx + eps)
            b0 = math.floor((lo_v - v_lo) / wv - eps)
            b1 = math.floor((hi_v - v_lo) / wv + eps)
            rect[bx, 0] = min(max(a0, 0), nx - 1)
            rect[bx, 1] = min(max(a1, 0), nx - 1)
            rect[bx, 2] = min(max(b0, 0), nv - 1)
            rect[bx, 3] = min(max(b1, 0), nv - 1)
        else:
            rect[bx, 0] = 0
            rect[bx, 1] = 0
            rect[bx, 2] = 0
            rect[bx, 3] = 0


@njit(cache=True)
def _bellman(rect, outside, target, cap, d):
    """Backward Bellman passes, in place on ``d`` (M, nx, nv) (``0`` on targets, ``cap``
    elsewhere on entry): ``d[k] = min(cap, 1 + min over the enclosure's boxes of d[k+1])``,
    ``1`` where the enclosure leaves the domain. The slices are swept from M-1 down to 0 (each
    pass carries M levels); passes repeat until none changes a value. Returns the passes."""
    M, nx, nv = d.shape
    passes = 0
    changed = True
    while changed:
        changed = False
        passes += 1
        for kk in range(M):
            k = M - 1 - kk
            nxt = d[(k + 1) % M]
            for i in range(nx):
                for j in range(nv):
                    if target[k, i, j]:
                        continue
                    if outside[k, i, j]:
                        best = 1
                    else:
                        m = cap
                        for a in range(rect[k, i, j, 0], rect[k, i, j, 1] + 1):
                            for b in range(rect[k, i, j, 2], rect[k, i, j, 3] + 1):
                                if nxt[a, b] < m:
                                    m = nxt[a, b]
                        best = min(cap, m + 1)
                    if best < d[k, i, j]:
                        d[k, i, j] = best
                        changed = True
    return passes


# --------------------------------------------------------------------------------- driver
def _check(params, u_max, domain, boxes, M, substeps, horizon_steps, state_samples,
           control_samples, safety, target_boxes):
    params = check_params(params, "graph_lower_bound")
    u_max = check_float("u_max", u_max, low=0.0, allowed="u_max >= 0 (the control bound), finite")
    try:
        dom = tuple(float(a) for a in domain)
    except (TypeError, ValueError):
        raise ValueError(f"domain={domain!r} must be four numbers (x_lo, x_hi, v_lo, v_hi)") from None
    if len(dom) != 4 or not all(math.isfinite(a) for a in dom) or not (dom[0] < dom[1] and dom[2] < dom[3]):
        raise ValueError(f"domain={domain!r} must be four finite numbers (x_lo, x_hi, v_lo, v_hi) "
                         "with x_lo < x_hi and v_lo < v_hi")
    try:
        nx, nv = boxes
    except (TypeError, ValueError):
        raise ValueError(f"boxes={boxes!r} must be a pair (nx, nv) of integers") from None
    nx = check_int("boxes[0]", nx, low=1, high=MAX_BOXES)
    nv = check_int("boxes[1]", nv, low=1, high=MAX_BOXES)
    M = check_int("control_steps_per_period", M, low=1, high=10**5)
    substeps = check_int("substeps", substeps, low=1, high=10**5)
    horizon_steps = check_int("horizon_steps", horizon_steps, low=1, high=2**30)
    S = check_int("state_samples", state_samples, low=2, high=64,
                  allowed="2 <= state_samples <= 64 (neighbouring samples measure the Lipschitz constants)")
    C = check_int("control_samples", control_samples, low=2, high=64,
                  allowed="2 <= control_samples <= 64 (the ends -u_max and u_max are always sampled)")
    safety = check_float("safety", safety, low=1.0, allowed="safety >= 1 (the factor on the measured "
                                                            "Lipschitz constants), finite")
    if not callable(target_boxes):
        raise TypeError(f"target_boxes={target_boxes!r} must be callable as "
                        "target_boxes(xlo, xhi, vlo, vhi, k) -> bool array")
    dt = params.period / M
    h = dt / substeps
    check_stability(params, M * substeps, f"T/(control_steps_per_period*substeps) = T/{M * substeps}",
                    force=params.mu + u_max, force_name=f"u_max={u_max!r}")
    return params, u_max, dom, (nx, nv), M, substeps, horizon_steps, S, C, safety, dt, h


def _check_margin(control_margin, C) -> bool:
    if control_margin not in ("lipschitz", "chord"):
        raise ValueError(f"control_margin={control_margin!r}: allowed 'lipschitz' or 'chord'")
    if control_margin == "chord" and C < 3:
        raise ValueError(f"control_samples={C}: control_margin='chord' needs control_samples >= 3 "
                         "(two neighbouring u intervals)")
    return control_margin == "chord"


def _grid(domain, boxes):
    x_lo, x_hi, v_lo, v_hi = domain
    nx, nv = boxes
    wx = (x_hi - x_lo) / nx
    wv = (v_hi - v_lo) / nv
    return wx, wv, x_lo + np.arange(nx + 1) * wx, v_lo + np.arange(nv + 1) * wv


def slice_enclosures(params, u_max, k, *, domain, boxes,
                     control_steps_per_period=CONTROL_STEPS_PER_PERIOD, substeps=SUBSTEPS,
                     state_samples=3, control_samples=3, safety=2.0, control_margin="lipschitz"):
    """The enclosures of every box at phase slice ``k`` (the graph's edges; for diagnostics).

    Returns
    -------
    rect : ndarray (nx, nv, 4) int32
        Index rectangle ``(ix_lo, ix_hi, iv_lo, iv_hi)`` of the boxes the enclosure meets.
    outside : ndarray (nx, nv) bool
        The enclosure leaves the domain (or an image is not finite).
    lip : ndarray (nx, nv, 2, 4)
        Measured quotients ``L_ij`` (rows x', v'; columns x, v, u, change of the u quotient).
    box : ndarray (nx, nv, 4)
        The inflated enclosure ``(x_lo, x_hi, v_lo, v_hi)`` itself, recomputed from ``lip``.
    """
    params, u_max, dom, bx, M, substeps, _, S, C, safety, dt, h = _check(
        params, u_max, domain, boxes, control_steps_per_period, substeps, 1, state_samples,
        control_samples, safety, lambda *a: None)
    chord = _check_margin(control_margin, C)
    return _slice(params, u_max, int(k) % M, dom, bx, M, substeps, S, C, safety, chord, dt, h,
                  box=True)


def _slice(params, u_max, k, dom, boxes, M, substeps, S, C, safety, chord, dt, h, box=False):
    phys = dynamics.physics_record(params)
    kernel = dynamics.batch_kernel(phys["p_mode"][0], phys["q_mode"][0])
    x_lo, x_hi, v_lo, v_hi = dom
    nx, nv = boxes
    wx, wv, _, _ = _grid(dom, boxes)
    levels = np.linspace(-u_max, u_max, C)
    levels[0], levels[-1] = -u_max, u_max
    sx, sv, su = wx / S, wv / S, 2.0 * u_max / (C - 1)
    per = S * S * C
    rows = max(1, CHUNK_LANES // (nv * per))
    t0 = k * dt
    c0, s0 = math.cos(params.omega * t0), math.sin(params.omega * t0)
    rect = np.empty((nx * nv, 4), dtype=np.int32)
    outside = np.empty(nx * nv, dtype=np.bool_)
    lip = np.empty((nx * nv, 2, 4))
    if box:
        lo_hi = np.empty((nx * nv, 4))
    for i0 in range(0, nx, rows):
        i1 = min(nx, i0 + rows)
        nb = (i1 - i0) * nv
        n = nb * per
        X = np.empty(n)
        V = np.empty(n)
        U = np.empty(n)
        _fill_samples(i0, i1, nv, x_lo, wx, v_lo, wv, S, levels, X, V, U)
        c = np.full(n, c0)
        s = np.full(n, s0)
        kernel(X, V, c, s, U, h, substeps, phys)
        sl = slice(i0 * nv, i1 * nv)
        _enclose(X, V, nb, S, C, sx, sv, su, safety, chord, x_lo, x_hi, nx, wx, v_lo, v_hi, nv,
                 wv, EDGE_EPS, rect[sl], outside[sl], lip[sl])
        if box:
            Xb = X.reshape(nb, per)
            Vb = V.reshape(nb, per)
            Lb = lip[sl]
            cu = 3 if chord else 2
            gx = safety * 0.5 * (Lb[:, 0, 0] * sx + Lb[:, 0, 1] * sv + Lb[:, 0, cu] * su)
            gv = safety * 0.5 * (Lb[:, 1, 0] * sx + Lb[:, 1, 1] * sv + Lb[:, 1, cu] * su)
            lo_hi[sl] = np.stack([Xb.min(1) - gx, Xb.max(1) + gx, Vb.min(1) - gv, Vb.max(1) + gv], 1)
    out = (rect.reshape(nx, nv, 4), outside.reshape(nx, nv), lip.reshape(nx, nv, 2, 4))
    return out + (lo_hi.reshape(nx, nv, 4),) if box else out


def _targets(target_boxes, x_edges, v_edges, wx, wv, M):
    nx, nv = x_edges.size - 1, v_edges.size - 1
    e = EDGE_EPS
    xlo = (x_edges[:-1] - e * wx)[:, None]
    xhi = (x_edges[1:] + e * wx)[:, None]
    vlo = (v_edges[:-1] - e * wv)[None, :]
    vhi = (v_edges[1:] + e * wv)[None, :]
    out = np.empty((M, nx, nv), dtype=np.bool_)
    for k in range(M):
        t = np.asarray(target_boxes(xlo, xhi, vlo, vhi, k))
        if t.dtype != np.bool_:
            raise TypeError(f"target_boxes must return a bool array, got dtype {t.dtype} at slice {k}")
        try:
            out[k] = np.broadcast_to(t, (nx, nv))
        except ValueError:
            raise ValueError(f"target_boxes returned shape {t.shape} at slice {k}; it must broadcast "
                             f"to the boxes' shape {(nx, nv)}") from None
    return out


def graph_lower_bound(params, u_max, target_boxes, *, domain, boxes=(301, 301),
                      control_steps_per_period=CONTROL_STEPS_PER_PERIOD, substeps=SUBSTEPS, horizon_steps,
                      state_samples=3, control_samples=3, safety=2.0, control_margin="lipschitz",
                      progress=False) -> BoundTable:
    """Certified (under one measured assumption) lower bound on the minimum number of control
    steps to a target set, by shortest paths on a box graph (module docstring).

    Parameters
    ----------
    params : OscillatorParams
    u_max : float
        Control bound, ``|u| <= u_max`` (every value in the interval is covered).
    target_boxes : callable
        ``target_boxes(xlo, xhi, vlo, vhi, k) -> bool array``: True where the box (edge arrays,
        broadcast to (nx, nv)) meets the target set at slice ``k``. It must be outer (True for
        every box that holds a target point); the bound is sound only then.
    domain : (x_lo, x_hi, v_lo, v_hi)
    boxes : (nx, nv)
    control_steps_per_period, substeps : int
        The env's control grid (``dt = T/M``, ``h = dt/substeps``, as ``EnvSettings``).
    horizon_steps : int
        Bound values are capped at ``horizon_steps + 1`` ("not within the horizon").
    state_samples : int
        Samples per axis in each box (``>= 2``).
    control_samples : int
        Control values spanning ``[-u_max, u_max]``, ends included (``>= 2``).
    safety : float
        Factor (``>= 1``) on the measured Lipschitz constants in the enclosures' margin.
    control_margin : {"lipschitz", "chord"}
        The margin for the u values between the samples. ``"lipschitz"``: ``safety * L_iu * s_u/2``
        with ``L_iu`` the largest u quotient (module docstring). ``"chord"`` (needs
        ``control_samples >= 3``): the images at the sampled u's are in the rectangle, so between
        two u samples only the distance from the chord counts, at most ``s_u/2`` times the
        deviation of dF_i/du from the chord's slope; that is bounded by ``safety`` times the
        largest change of the u quotient between neighbouring u intervals. The same kind of
        assumption (a measured constant times ``safety`` bounds the true one), on the variation
        of dF/du instead of its size: the map is nearly affine in u over one interval, so the
        margin is far smaller.
    progress : bool
        Print a line per slice.

    Returns
    -------
    BoundTable

    Raises
    ------
    TypeError, ValueError
        For an argument of the wrong type or out of range (named), or an RK4 step too long for
        the well (`dwo_env.params.check_stability`, the env's check with the force mu + u_max).
    """
    params, u_max, dom, bx, M, substeps, H, S, C, safety, dt, h = _check(
        params, u_max, domain, boxes, control_steps_per_period, substeps, horizon_steps,
        state_samples, control_samples, safety, target_boxes)
    chord = _check_margin(control_margin, C)
    nx, nv = bx
    wx, wv, x_edges, v_edges = _grid(dom, bx)
    target = _targets(target_boxes, x_edges, v_edges, wx, wv, M)
    t0 = time.perf_counter()
    rect = np.empty((M, nx, nv, 4), dtype=np.int32)
    outside = np.empty((M, nx, nv), dtype=np.bool_)
    lip_slice = np.zeros((M, 2, 4))
    for k in range(M):
        r, o, lip = _slice(params, u_max, k, dom, bx, M, substeps, S, C, safety, chord, dt, h)
        rect[k], outside[k] = r, o
        if np.any(~o):
            lip_slice[k] = lip[~o].max(axis=0)
        if progress:
            print(f"graph_lower_bound: slice {k + 1}/{M} enclosed ({time.perf_counter() - t0:.1f} s)",
                  flush=True)
    t1 = time.perf_counter()
    cap = H + 1
    d = np.where(target, 0, cap).astype(np.int32)
    sweeps = _bellman(rect, outside, target, np.int32(cap), d)
    t2 = time.perf_counter()
    if progress:
        print(f"graph_lower_bound: {sweeps} Bellman passes ({t2 - t1:.1f} s)", flush=True)
    return BoundTable(steps=d, x_edges=x_edges, v_edges=v_edges, domain=dom, boxes=bx,
                      control_steps_per_period=M, substeps=substeps, dt=dt, horizon_steps=H,
                      u_max=u_max, safety=safety, control_margin=control_margin, state_samples=S, control_samples=C,
                      lipschitz=lip_slice.max(axis=0), lipschitz_by_slice=lip_slice,
                      outside_fraction=float(outside.mean()), sweeps=int(sweeps),
                      seconds={"enclosures": t1 - t0, "sweeps": t2 - t1}, params=params)


# ===================================================================== adaptive subdivision
# The box collection of every slice is a quadtree over the uniform base grid (GAIO-style:
# Dellnitz & Junge; Junge & Osinga 2004; Gruene & Junge 2005). Node arrays are global over the
# slices; the base boxes are the roots, node ``k*n0x*n0v + a*n0v + b`` for slice k and base box
# (a, b); the four children of a node are consecutive, ``child[n] + 2*ca + cb`` (ca, cb the x
# and v halves), and have larger ids than their parent. A node at level l with indices (ix, iv)
# is ``[x_lo + ix*wx0*2^-l, x_lo + (ix+1)*wx0*2^-l] x [...]``: a child's edges are its parent's
# exactly (scaling by powers of 2 is exact). ``d`` holds a leaf's bound and an internal node's
# subtree minimum (a node inside an enclosure stands for all its leaves).

@njit(cache=True)
def _node_box(n, level, ix, iv, x_lo, v_lo, wx0, wv0):
    """Edges ``(x0, x1, v0, v1)`` of node ``n``."""
    s = 0.5 ** level[n]
    wx = wx0 * s
    wv = wv0 * s
    return x_lo + ix[n] * wx, x_lo + (ix[n] + 1) * wx, v_lo + iv[n] * wv, v_lo + (iv[n] + 1) * wv


@njit(cache=True)
def _root_range(lo, hi, o, w, n0):
    """Base-grid index range of the boxes that meet ``[lo, hi]`` (widened by ``EDGE_EPS``)."""
    a0 = math.floor((lo - o) / w - EDGE_EPS)
    a1 = math.floor((hi - o) / w + EDGE_EPS)
    return min(max(a0, 0), n0 - 1), min(max(a1, 0), n0 - 1)


@njit(cache=True)
def _meets(x0, x1, v0, v1, r, tx, tv):
    """Box ``[x0, x1] x [v0, v1]`` meets the rectangle ``r`` (widened by ``tx, tv``)."""
    return x0 <= r[1] + tx and x1 >= r[0] - tx and v0 <= r[3] + tv and v1 >= r[2] - tv


@njit(cache=True)
def _rect_min(r, k1, n0x, n0v, x_lo, v_lo, wx0, wv0, level, ix, iv, child, d, cap, stack):
    """The smallest ``d`` over the leaves of slice ``k1`` that meet rectangle ``r`` (``cap`` if
    none is smaller): branch and bound on the subtree minima."""
    tx = EDGE_EPS * wx0
    tv = EDGE_EPS * wv0
    a0, a1 = _root_range(r[0], r[1], x_lo, wx0, n0x)
    b0, b1 = _root_range(r[2], r[3], v_lo, wv0, n0v)
    m = cap
    for a in range(a0, a1 + 1):
        for b in range(b0, b1 + 1):
            root = (k1 * n0x + a) * n0v + b
            if d[root] >= m:
                continue
            top = 1
            stack[0] = root
            while top > 0:
                top -= 1
                n = stack[top]
                if d[n] >= m:
                    continue
                c = child[n]
                x0, x1, v0, v1 = _node_box(n, level, ix, iv, x_lo, v_lo, wx0, wv0)
                if c < 0 or (x0 >= r[0] and x1 <= r[1] and v0 >= r[2] and v1 <= r[3]):
                    m = d[n]   # a leaf that meets r, or a subtree inside r
                    continue
                for q in range(4):
                    cc = c + q
                    if d[cc] < m:
                        y0, y1, w0, w1 = _node_box(cc, level, ix, iv, x_lo, v_lo, wx0, wv0)
                        if _meets(y0, y1, w0, w1, r, tx, tv):
                            stack[top] = cc
                            top += 1
    return m


@njit(cache=True)
def _subtree_mins(order, p0, p1, child, d):
    """Internal nodes of ``order[p0:p1]`` (one slice, ids ascending) get their children's
    minimum, children first (they have the larger ids)."""
    for p in range(p1 - 1, p0 - 1, -1):
        n = order[p]
        c = child[n]
        if c >= 0:
            d[n] = min(min(d[c], d[c + 1]), min(d[c + 2], d[c + 3]))


@njit(cache=True)
def _bellman_tree(order, start, M, n0x, n0v, x_lo, v_lo, wx0, wv0, level, ix, iv, child, rect,
                  outside, target, cap, d):
    """`_bellman` on the quadtrees: ``d`` (0 on target leaves, ``cap`` on the other leaves on
    entry) becomes the shortest-path bound. Returns the passes."""
    stack = np.empty(256, dtype=np.int64)
    for k in range(M):
        _subtree_mins(order, start[k], start[k + 1], child, d)
    passes = 0
    changed = True
    while changed:
        changed = False
        passes += 1
        for kk in range(M):
            k = M - 1 - kk
            k1 = (k + 1) % M
            for p in range(start[k], start[k + 1]):
                n = order[p]
                if child[n] >= 0 or target[n]:
                    continue
                if outside[n]:
                    best = 1
                else:
                    best = min(cap, _rect_min(rect[n], k1, n0x, n0v, x_lo, v_lo, wx0, wv0, level,
                                              ix, iv, child, d, cap, stack) + 1)
                if best < d[n]:
                    d[n] = best
                    changed = True
            _subtree_mins(order, start[k], start[k + 1], child, d)
    return passes


@njit(cache=True)
def _locate(x, v, k, n0x, n0v, x_lo, v_lo, wx0, wv0, level, ix, iv, child):
    """The leaf of slice ``k`` that holds ``(x, v)`` (inside the domain; a point on an edge
    reads the box above it, as `BoundTable.steps_at`)."""
    a = min(max(math.floor((x - x_lo) / wx0), 0), n0x - 1)
    b = min(max(math.floor((v - v_lo) / wv0), 0), n0v - 1)
    n = (k * n0x + a) * n0v + b
    while child[n] >= 0:
        s = 0.5 ** (level[n] + 1)
        ca = 1 if x >= x_lo + (2 * ix[n] + 1) * (wx0 * s) else 0
        cb = 1 if v >= v_lo + (2 * iv[n] + 1) * (wv0 * s) else 0
        n = child[n] + 2 * ca + cb
    return n


@njit(cache=True)
def _near_optimal(seeds, limit, M, n0x, n0v, x_lo, v_lo, wx0, wv0, slice_, level, ix, iv, child,
                  rect, outside, target, d, mark):
    """Marks every leaf on a graph path of at most ``limit`` edges from a seed leaf to a target
    (or out of the domain): the leaves ``n`` with ``f(n) + d(n) <= limit``, ``f`` the graph
    distance from the seeds. Breadth first, each leaf expanded once, at ``f``; only leaves with
    ``j + 1 + d <= limit`` enter layer ``j + 1`` (the subtree minima prune). That misses none:
    along a shortest path to such a leaf every predecessor ``p`` has ``f(p) + d(p) <=
    f(p) + 1 + d(next)``, so it is in the set too. Returns the leaves marked."""
    N = d.shape[0]
    stamp = np.full(N, -1, dtype=np.int32)
    cur = np.empty(N, dtype=np.int64)
    nxt = np.empty(N, dtype=np.int64)
    stack = np.empty(256, dtype=np.int64)
    tx = EDGE_EPS * wx0
    tv = EDGE_EPS * wv0
    nc = 0
    for s in seeds:
        if d[s] <= limit and stamp[s] != 0:
            stamp[s] = 0
            cur[nc] = s
            nc += 1
    marked = 0
    for j in range(limit + 1):
        nn = 0
        room = limit - j - 1   # a successor needs d <= room
        for p in range(nc):
            n = cur[p]
            if not mark[n]:
                mark[n] = True
                marked += 1
            if target[n] or outside[n] or room < 0:
                continue
            r = rect[n]
            k1 = (slice_[n] + 1) % M
            a0, a1 = _root_range(r[0], r[1], x_lo, wx0, n0x)
            b0, b1 = _root_range(r[2], r[3], v_lo, wv0, n0v)
            for a in range(a0, a1 + 1):
                for b in range(b0, b1 + 1):
                    top = 1
                    stack[0] = (k1 * n0x + a) * n0v + b
                    while top > 0:
                        top -= 1
                        m = stack[top]
                        if d[m] > room:
                            continue
                        c = child[m]
                        if c < 0:
                            if stamp[m] < 0:
                                stamp[m] = j + 1
                                nxt[nn] = m
                                nn += 1
                            continue
                        for q in range(4):
                            cc = c + q
                            if d[cc] <= room:
                                y0, y1, w0, w1 = _node_box(cc, level, ix, iv, x_lo, v_lo, wx0, wv0)
                                if _meets(y0, y1, w0, w1, r, tx, tv):
                                    stack[top] = cc
                                    top += 1
        cur, nxt = nxt, cur
        nc = nn
        if nc == 0:
            break
    return marked


@njit(cache=True)
def _fill_box_samples(x0, v0, wx, wv, S, levels, X, V, U):
    """Sample lanes of the boxes with lower corners ``(x0[b], v0[b])``, all ``wx x wv``: in
    `_fill_samples`' order (box, x sample, v sample, control level)."""
    C = levels.shape[0]
    n = 0
    for bx in range(x0.shape[0]):
        for a in range(S):
            xs = x0[bx] + (a + 0.5) * wx / S
            for b in range(S):
                vs = v0[bx] + (b + 0.5) * wv / S
                for c in range(C):
                    X[n] = xs
                    V[n] = vs
                    U[n] = levels[c]
                    n += 1


@njit(cache=True)
def _enclose_rects(X1, V1, nbox, S, C, sx, sv, su, safety, chord, rect, raw, finite, L):
    """Per box: the inflated enclosure ``rect[b] = (x_lo, x_hi, v_lo, v_hi)`` (as `_enclose`,
    in coordinates), the samples' own bounding rectangle ``raw[b]`` and ``finite[b]``."""
    per = S * S * C
    for bx in range(nbox):
        xmin, xmax, vmin, vmax, gx, gv, fin = _box_image(X1, V1, bx * per, S, C, sx, sv, su,
                                                         safety, chord, L[bx])
        finite[bx] = fin
        raw[bx, 0] = xmin
        raw[bx, 1] = xmax
        raw[bx, 2] = vmin
        raw[bx, 3] = vmax
        rect[bx, 0] = xmin - gx
        rect[bx, 1] = xmax + gx
        rect[bx, 2] = vmin - gv
        rect[bx, 3] = vmax + gv


@njit(cache=True)
def _locate_many(x, v, k, n0x, n0v, x_lo, v_lo, wx0, wv0, level, ix, iv, child, out):
    for p in range(x.shape[0]):
        out[p] = _locate(x[p], v[p], k[p], n0x, n0v, x_lo, v_lo, wx0, wv0, level, ix, iv, child)


@dataclasses.dataclass
class AdaptiveBoundTable:
    """Graph lower bound on adaptively subdivided boxes (`adaptive_lower_bound`): the readers
    of `BoundTable` (``steps_at``, ``periods_at``) on per-slice quadtrees over a base grid.

    Attributes
    ----------
    slice_, level, ix, iv, child : ndarray
        The nodes (module comment above `_node_box`): slice, level, indices at the level,
        first child (-1 for a leaf).
    rect : ndarray (N, 4)
        Each node's enclosure ``(x_lo, x_hi, v_lo, v_hi)`` (a child's is intersected with its
        parent's, see `adaptive_lower_bound`).
    outside, target : ndarray (N,) bool
    d : ndarray (N,) int32
        A leaf's bound (control steps; ``horizon_steps + 1``: beyond the horizon), an internal
        node's subtree minimum.
    domain, base : the domain and the base grid ``(n0x, n0v)``
    control_steps_per_period, substeps, dt, horizon_steps, u_max, safety, control_margin,
    state_samples, control_samples : as `BoundTable`
    max_depth : int
    queries : ndarray (q, 3)
        The states ``(x, v, k)`` the refinement followed.
    rounds : list of dict
        Per refinement round: ``leaves``, ``finest`` (the smallest box's ``(wx, wv)``),
        ``steps`` (the bound at each query), ``seconds`` (cumulative wall time), ``new`` (boxes
        split after it), ``passes``, ``split`` (cumulative seconds of enclosures, sweeps and the
        path search).
    violations : int
        Children whose sampled images left their parent's enclosure (a measured failure of the
        assumption on the parent; such a child keeps its own enclosure). 0 in every case tried.
    lipschitz : ndarray (2, 4)
        Largest measured quotients over the nodes whose enclosure stays in the domain.
    stop : str
        Why the refinement stopped.
    params : OscillatorParams
    """

    slice_: np.ndarray
    level: np.ndarray
    ix: np.ndarray
    iv: np.ndarray
    child: np.ndarray
    rect: np.ndarray
    outside: np.ndarray
    target: np.ndarray
    d: np.ndarray
    domain: tuple
    base: tuple
    control_steps_per_period: int
    substeps: int
    dt: float
    horizon_steps: int
    u_max: float
    safety: float
    control_margin: str
    state_samples: int
    control_samples: int
    max_depth: int
    queries: np.ndarray
    rounds: list
    violations: int
    lipschitz: np.ndarray
    stop: str
    params: OscillatorParams

    @property
    def leaves(self) -> int:
        """Number of leaf boxes over all slices."""
        return int(np.count_nonzero(self.child < 0))

    def _geometry(self):
        x_lo, x_hi, v_lo, v_hi = self.domain
        n0x, n0v = self.base
        return n0x, n0v, x_lo, v_lo, (x_hi - x_lo) / n0x, (v_hi - v_lo) / n0v

    def leaf_at(self, x, v, k):
        """Leaf ids at ``(x, v)`` and slice ``k`` (broadcast), and the inside-domain mask."""
        x, v, k = np.broadcast_arrays(np.asarray(x, dtype=np.float64),
                                      np.asarray(v, dtype=np.float64), np.asarray(k))
        x_lo, x_hi, v_lo, v_hi = self.domain
        inside = (x >= x_lo) & (x <= x_hi) & (v >= v_lo) & (v <= v_hi)
        k = (k.astype(np.int64) % self.control_steps_per_period).ravel()
        out = np.empty(x.size, dtype=np.int64)
        xi = np.where(inside, x, x_lo).ravel()
        vi = np.where(inside, v, v_lo).ravel()
        _locate_many(xi, vi, k, *self._geometry(), self.level, self.ix, self.iv, self.child, out)
        return out.reshape(x.shape), inside

    def steps_at(self, x, v, k=0):
        """The bound (control steps) at ``(x, v)`` and slice ``k`` (as `BoundTable.steps_at`)."""
        x, v, k = _query(x, v, k)
        leaf, inside = self.leaf_at(x, v, k)
        return np.where(inside, self.d[leaf], 0).astype(np.int32)[()]

    def periods_at(self, x, v, phase=0.0):
        """The bound in forcing periods at ``(x, v)`` and forcing phase ``phase`` (as
        `BoundTable.periods_at`)."""
        return BoundTable.periods_at(self, x, v, phase)

    def image(self, k, n=401):
        """The bound at slice ``k`` on the centres of an ``n x n`` raster of the domain (for
        pictures), with the raster's ``extent``."""
        x_lo, x_hi, v_lo, v_hi = self.domain
        xc = x_lo + (np.arange(n) + 0.5) * (x_hi - x_lo) / n
        vc = v_lo + (np.arange(n) + 0.5) * (v_hi - v_lo) / n
        X, V = np.meshgrid(xc, vc, indexing="ij")
        return self.steps_at(X, V, k), (x_lo, x_hi, v_lo, v_hi)


def _enclose_nodes(params, u_max, ids, slice_, level, ix, iv, dom, base, M, substeps, S, C,
                   safety, chord, dt, h):
    """Enclosures of nodes ``ids`` (grouped by slice and level: one sample spacing per group):
    ``rect, raw, finite, lip`` in the order of ``ids``."""
    phys = dynamics.physics_record(params)
    kernel = dynamics.batch_kernel(phys["p_mode"][0], phys["q_mode"][0])
    x_lo, x_hi, v_lo, v_hi = dom
    wx0, wv0 = (x_hi - x_lo) / base[0], (v_hi - v_lo) / base[1]
    levels = np.linspace(-u_max, u_max, C)
    levels[0], levels[-1] = -u_max, u_max
    su = 2.0 * u_max / (C - 1)
    per = S * S * C
    nb_chunk = max(1, CHUNK_LANES // per)
    n = ids.size
    rect = np.empty((n, 4))
    raw = np.empty((n, 4))
    finite = np.empty(n, dtype=np.bool_)
    lip = np.empty((n, 2, 4))
    key = slice_[ids].astype(np.int64) * 64 + level[ids]
    order = np.argsort(key, kind="stable")
    bounds = np.flatnonzero(np.diff(key[order])) + 1
    for grp in np.split(order, bounds):
        if grp.size == 0:
            continue
        g = ids[grp]
        k, lev = int(slice_[g[0]]), int(level[g[0]])
        wx, wv = wx0 * 0.5 ** lev, wv0 * 0.5 ** lev
        x0 = x_lo + ix[g] * wx
        v0 = v_lo + iv[g] * wv
        c0, s0 = math.cos(params.omega * k * dt), math.sin(params.omega * k * dt)
        for p0 in range(0, g.size, nb_chunk):
            sl = grp[p0:p0 + nb_chunk]
            nb = sl.size
            X = np.empty(nb * per)
            V = np.empty(nb * per)
            U = np.empty(nb * per)
            _fill_box_samples(x0[p0:p0 + nb], v0[p0:p0 + nb], wx, wv, S, levels, X, V, U)
            kernel(X, V, np.full(X.size, c0), np.full(X.size, s0), U, h, substeps, phys)
            r = np.empty((nb, 4))
            rw = np.empty((nb, 4))
            f = np.empty(nb, dtype=np.bool_)
            L = np.empty((nb, 2, 4))
            _enclose_rects(X, V, nb, S, C, wx / S, wv / S, su, safety, chord, r, rw, f, L)
            rect[sl], raw[sl], finite[sl], lip[sl] = r, rw, f, L
    return rect, raw, finite, lip


def _node_targets(target_boxes, ids, slice_, level, ix, iv, dom, base):
    """The target test of nodes ``ids`` (edges widened by ``EDGE_EPS`` of their own width, as
    `_targets`)."""
    x_lo, x_hi, v_lo, v_hi = dom
    wx0, wv0 = (x_hi - x_lo) / base[0], (v_hi - v_lo) / base[1]
    out = np.empty(ids.size, dtype=np.bool_)
    ks = slice_[ids]
    for k in np.unique(ks):
        sel = np.flatnonzero(ks == k)
        g = ids[sel]
        s = 0.5 ** level[g].astype(np.float64)
        wx, wv = wx0 * s, wv0 * s
        xlo = x_lo + ix[g] * wx
        xhi = x_lo + (ix[g] + 1) * wx
        vlo = v_lo + iv[g] * wv
        vhi = v_lo + (iv[g] + 1) * wv
        e = EDGE_EPS
        t = np.asarray(target_boxes(xlo - e * wx, xhi + e * wx, vlo - e * wv, vhi + e * wv, int(k)))
        if t.dtype != np.bool_:
            raise TypeError(f"target_boxes must return a bool array, got dtype {t.dtype} at slice {k}")
        try:
            out[sel] = np.broadcast_to(t, (g.size,))
        except ValueError:
            raise ValueError(f"target_boxes returned shape {t.shape} at slice {k}; it must broadcast "
                             f"to the boxes' shape {(g.size,)}") from None
    return out


def _new_nodes(tree, parents):
    """Geometry of the four children of each of ``parents`` (ids consecutive from the tree's
    size): returns ``(slice_, level, ix, iv)`` of the children, parent-major, ``2*ca + cb``."""
    ca = np.tile(np.array([0, 0, 1, 1]), parents.size)
    cb = np.tile(np.array([0, 1, 0, 1]), parents.size)
    p = np.repeat(parents, 4)
    return (tree["slice_"][p], (tree["level"][p] + 1).astype(np.int32),
            (2 * tree["ix"][p] + ca).astype(np.int32), (2 * tree["iv"][p] + cb).astype(np.int32))


def adaptive_lower_bound(params, u_max, target_boxes, *, domain, queries, boxes=(101, 101),
                         control_steps_per_period=20, substeps=10, horizon_steps,
                         state_samples=3, control_samples=3, safety=2.0,
                         control_margin="lipschitz", max_leaves=2_000_000, max_depth=4,
                         slack=1, patience=2, max_rounds=10_000, progress=False) -> AdaptiveBoundTable:
    """`graph_lower_bound` with adaptive subdivision near the bound's optimal paths from some
    query states (GAIO-style: Dellnitz & Junge; Junge & Osinga 2004; Gruene & Junge 2005).

    Start: the uniform base grid ``boxes`` at every slice, enclosed and solved exactly as
    `graph_lower_bound` (same samples, margins and edges: the same bound). Then, per round:

    1. for each query ``(x, v, k)`` with bound ``b`` (control steps), mark every leaf box that
       lies on a graph path of at most ``b + slack`` edges from the query's box to a target box
       (or out of the domain): the boxes where the bound's (near-)optimal paths run;
    2. split each marked leaf (coarsest first, while the leaves stay within ``max_leaves``) into
       its four quarters, unless it is at ``max_depth`` or a target box all of whose quarters
       meet the target; each quarter gets its own enclosure (the same sampled construction and
       margins at its own size), **intersected with its parent's** (both hold the quarter's
       image under the assumption; the parent's is the larger set), and its own target test;
    3. recompute the shortest paths; an enclosure has an edge to every leaf, of whatever size,
       that meets it (quadtree search), and to "outside" where it leaves the domain.

    It stops when every query's bound exceeds the horizon, at ``max_leaves``, ``max_rounds``,
    when nothing is left to split, or when the smallest query bound has not risen for
    ``patience`` rounds.

    Why it stays a lower bound, and never falls. Every leaf is a box with its own enclosure of
    its image under every ``|u| <= u_max`` (the one measured assumption of the module
    docstring, now also at the smaller sizes), so the argument of `graph_lower_bound` holds at
    every round. A quarter's enclosure lies in its parent's and a quarter meets the target only
    if its parent does (for a target test that is monotone in the box, as an exact one such as
    ``Well.box_mask`` is), so a path in the refined graph, read through the parents, is a path
    of the same length in the previous graph: the bound at every state is non-decreasing from
    round to round (exactly, by construction). The exception, reported in ``violations``: a
    quarter whose sampled images (true images) leave the parent's enclosure proves that
    enclosure wrong; the quarter then keeps its own enclosure and the monotonicity is not
    claimed for it.

    Parameters
    ----------
    params, u_max, target_boxes, domain, control_steps_per_period, substeps, horizon_steps,
    state_samples, control_samples, safety, control_margin :
        As `graph_lower_bound` (``target_boxes`` is called with 1-D edge arrays, one entry
        per box, and must return a bool array of their shape).
    queries : array_like (q, 3)
        States ``(x, v, k)`` (``k`` the phase slice, an integer) whose optimal paths the
        refinement follows; inside the domain.
    boxes : (n0x, n0v)
        The base grid (default 101 x 101).
    max_leaves : int
        Budget of leaf boxes over all slices.
    max_depth : int
        Most halvings of a base box (0 to 12).
    slack : int
        Paths up to ``slack`` control steps longer than the query's bound are followed too.
    patience : int
        Rounds without a rise of the smallest query bound before it stops.
    max_rounds : int
        Most refinement rounds (the budget, the depth or ``patience`` normally stops it first;
        a long horizon needs many rounds: the bound rises by a step or two per round).
    progress : bool
        Print a line per round.

    Returns
    -------
    AdaptiveBoundTable

    Raises
    ------
    TypeError, ValueError
        As `graph_lower_bound`, and for queries outside the domain or a budget out of range.
    """
    params, u_max, dom, bx, M, substeps, H, S, C, safety, dt, h = _check(
        params, u_max, domain, boxes, control_steps_per_period, substeps, horizon_steps,
        state_samples, control_samples, safety, target_boxes)
    chord = _check_margin(control_margin, C)
    max_leaves = check_int("max_leaves", max_leaves, low=1, high=10**8)
    max_depth = check_int("max_depth", max_depth, low=0, high=12)
    slack = check_int("slack", slack, low=0, high=10**6)
    patience = check_int("patience", patience, low=1, high=10**6)
    max_rounds = check_int("max_rounds", max_rounds, low=0, high=10**6)
    try:
        q = np.array(queries, dtype=np.float64).reshape(-1, 3)
    except (TypeError, ValueError):
        raise ValueError(f"queries={queries!r} must be states (x, v, k), shape (q, 3)") from None
    x_lo, x_hi, v_lo, v_hi = dom
    if q.shape[0] == 0 or not np.all(np.isfinite(q)) or np.any(q[:, 2] != np.round(q[:, 2])) or not np.all(
            (q[:, 0] >= x_lo) & (q[:, 0] <= x_hi) & (q[:, 1] >= v_lo) & (q[:, 1] <= v_hi)):
        raise ValueError(f"queries={queries!r}: need at least one state (x, v, k), finite, inside the "
                         f"domain {dom}, k an integer slice")
    n0x, n0v = bx
    wx0, wv0 = (x_hi - x_lo) / n0x, (v_hi - v_lo) / n0v
    geo = (n0x, n0v, x_lo, v_lo, wx0, wv0)
    t_start = time.perf_counter()
    # the base grid: roots k*n0x*n0v + a*n0v + b
    N = M * n0x * n0v
    ids = np.arange(N)
    tree = {"slice_": (ids // (n0x * n0v)).astype(np.int32), "level": np.zeros(N, np.int32),
            "ix": ((ids // n0v) % n0x).astype(np.int32), "iv": (ids % n0v).astype(np.int32),
            "child": np.full(N, -1, np.int64)}
    rect, raw, finite, lip = _enclose_nodes(params, u_max, ids, tree["slice_"], tree["level"], tree["ix"],
                                            tree["iv"], dom, bx, M, substeps, S, C, safety, chord, dt, h)
    inside = finite & (rect[:, 0] >= x_lo) & (rect[:, 1] <= x_hi) & (rect[:, 2] >= v_lo) & (rect[:, 3] <= v_hi)
    tree.update(rect=rect, outside=~inside, finite=finite,
                target=_node_targets(target_boxes, ids, tree["slice_"], tree["level"], tree["ix"],
                                     tree["iv"], dom, bx))
    lip_max = lip[inside].max(axis=0) if inside.any() else np.zeros((2, 4))
    qk = (q[:, 2].astype(np.int64) % M)
    cap = H + 1
    rounds, violations, best, stale, stop = [], 0, -1, 0, ""
    split = {"enclosures": time.perf_counter() - t_start, "sweeps": 0.0, "paths": 0.0}
    while True:
        order = np.argsort(tree["slice_"], kind="stable")
        start = np.searchsorted(tree["slice_"][order], np.arange(M + 1)).astype(np.int64)
        leaf = tree["child"] < 0
        d = np.where(tree["target"] & leaf, 0, cap).astype(np.int32)
        t_b = time.perf_counter()
        passes = _bellman_tree(order, start, M, *geo, tree["level"], tree["ix"], tree["iv"],
                               tree["child"], tree["rect"], tree["outside"], tree["target"],
                               np.int32(cap), d)
        split["sweeps"] += time.perf_counter() - t_b
        qleaf = np.empty(q.shape[0], dtype=np.int64)
        _locate_many(q[:, 0], q[:, 1], qk, *geo, tree["level"], tree["ix"], tree["iv"], tree["child"], qleaf)
        steps = d[qleaf]
        lev_max = int(tree["level"][leaf].max())
        rounds.append({"leaves": int(leaf.sum()), "finest": (wx0 * 0.5 ** lev_max, wv0 * 0.5 ** lev_max),
                       "steps": steps.tolist(), "passes": int(passes),
                       "seconds": time.perf_counter() - t_start, "new": 0, "split": dict(split)})
        if progress:
            print(f"adaptive_lower_bound: round {len(rounds) - 1}: {rounds[-1]['leaves']} leaves, bound "
                  f"{steps.tolist()} steps, {passes} passes ({rounds[-1]['seconds']:.1f} s)", flush=True)
        if np.all(steps >= cap):
            stop = "every query beyond the horizon"
            break
        if steps.min() > best:
            best, stale = int(steps.min()), 0
        else:
            stale += 1
            if stale >= patience:
                stop = f"no rise for {patience} rounds"
                break
        if len(rounds) > max_rounds:
            stop = "max_rounds"
            break
        t_p = time.perf_counter()
        mark = np.zeros(d.size, dtype=np.bool_)
        for i in range(q.shape[0]):
            if steps[i] < cap:
                _near_optimal(qleaf[i:i + 1], int(min(steps[i] + slack, cap - 1)), M, *geo, tree["slice_"],
                              tree["level"], tree["ix"], tree["iv"], tree["child"], tree["rect"],
                              tree["outside"], tree["target"], d, mark)
        split["paths"] += time.perf_counter() - t_p
        cand = np.flatnonzero(mark & leaf & (tree["level"] < max_depth))
        cand = cand[np.argsort(tree["level"][cand], kind="stable")]
        room = (max_leaves - int(leaf.sum())) // 3
        if room <= 0:
            stop = "max_leaves"
            break
        cut = cand.size > room
        cand = cand[:room]
        if cand.size == 0:
            stop = "nothing left to split (max_depth)"
            break
        # the quarters: targets first (a target box whose quarters all meet the target stays whole)
        c_sl, c_lev, c_ix, c_iv = _new_nodes(tree, cand)
        n_old = tree["child"].size
        c_ids = n_old + np.arange(4 * cand.size)
        tmp = {k: np.concatenate([tree[k], v]) for k, v in
               (("slice_", c_sl), ("level", c_lev), ("ix", c_ix), ("iv", c_iv))}
        c_t = _node_targets(target_boxes, c_ids, tmp["slice_"], tmp["level"], tmp["ix"], tmp["iv"], dom, bx)
        keep = ~(tree["target"][cand] & c_t.reshape(-1, 4).all(axis=1))
        if not keep.any():
            stop = "max_leaves" if cut else "nothing left to split (only target boxes inside the target)"
            break
        cand = cand[keep]
        k4 = np.repeat(keep, 4)
        c_sl, c_lev, c_ix, c_iv, c_t = c_sl[k4], c_lev[k4], c_ix[k4], c_iv[k4], c_t[k4]
        c_ids = n_old + np.arange(4 * cand.size)
        for k, v in (("slice_", c_sl), ("level", c_lev), ("ix", c_ix), ("iv", c_iv)):
            tree[k] = np.concatenate([tree[k], v])
        t_e = time.perf_counter()
        r, rw, fin, L = _enclose_nodes(params, u_max, c_ids, tree["slice_"], tree["level"], tree["ix"],
                                       tree["iv"], dom, bx, M, substeps, S, C, safety, chord, dt, h)
        par = np.repeat(cand, 4)
        pr = tree["rect"][par]
        pfin = tree["finite"][par]
        viol = pfin & fin & ((rw[:, 0] < pr[:, 0]) | (rw[:, 1] > pr[:, 1]) |
                             (rw[:, 2] < pr[:, 2]) | (rw[:, 3] > pr[:, 3]))
        violations += int(viol.sum())
        split["enclosures"] += time.perf_counter() - t_e
        both = pfin & fin & ~viol
        r[both, 0] = np.maximum(r[both, 0], pr[both, 0])
        r[both, 1] = np.minimum(r[both, 1], pr[both, 1])
        r[both, 2] = np.maximum(r[both, 2], pr[both, 2])
        r[both, 3] = np.minimum(r[both, 3], pr[both, 3])
        ins = fin & (r[:, 0] >= x_lo) & (r[:, 1] <= x_hi) & (r[:, 2] >= v_lo) & (r[:, 3] <= v_hi)
        if ins.any():
            lip_max = np.maximum(lip_max, L[ins].max(axis=0))
        tree["child"][cand] = n_old + 4 * np.arange(cand.size)
        tree["child"] = np.concatenate([tree["child"], np.full(c_ids.size, -1, np.int64)])
        tree["rect"] = np.concatenate([tree["rect"], r])
        tree["outside"] = np.concatenate([tree["outside"], ~ins])
        tree["finite"] = np.concatenate([tree["finite"], fin])
        tree["target"] = np.concatenate([tree["target"], c_t])
        rounds[-1]["new"] = int(cand.size)
    return AdaptiveBoundTable(
        slice_=tree["slice_"], level=tree["level"], ix=tree["ix"], iv=tree["iv"], child=tree["child"],
        rect=tree["rect"], outside=tree["outside"], target=tree["target"], d=d, domain=dom, base=bx,
        control_steps_per_period=M, substeps=substeps, dt=dt, horizon_steps=H, u_max=u_max,
        safety=safety, control_margin=control_margin, state_samples=S, control_samples=C,
        max_depth=max_depth, queries=q, rounds=rounds, violations=violations, lipschitz=lip_max,
        stop=stop, params=params)
