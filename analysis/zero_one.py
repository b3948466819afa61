"""0-1 test for chaos (Gottwald and Melbourne), correlation method.

For a scalar series ``phi(j)``, j = 1..N, and a frequency ``c`` the translation variables

    p_c(n) = sum_{j<=n} phi(j) cos(j c),     q_c(n) = sum_{j<=n} phi(j) sin(j c)

stay bounded for regular dynamics and behave like a Brownian motion for chaotic dynamics. The
mean square displacement ``M_c(n) = mean_j |(p, q)_c(j + n) - (p, q)_c(j)|^2`` (mean over the
N - n available pairs) minus the oscillatory term ``V_osc(c, n) = (E phi)^2 (1 - cos(n c)) /
(1 - cos c)`` is ``D_c(n)``, and ``K_c`` is the correlation of ``D_c(n)`` with ``n`` for
``n = 1..n_cut`` (``n_cut = N/10``). K is the median of ``K_c`` over ``n_c`` random ``c`` in
``(pi/5, 4*pi/5)`` (away from the resonances c = 0, pi): ``K ~ 0`` regular, ``K ~ 1`` chaotic.

Caveats (documented in docs/diagnostics.md too)
-----------------------------------------------
* Oversampling: applied to a flow sampled much faster than its natural time scale the test
  sees the smooth short-time motion and is unreliable (K can come out near 0 for chaos or drift
  with the sampling step). Use a map-like series: here the stroboscopic (Poincare) section, one
  sample per forcing period ([`zero_one_section`][analysis.zero_one.zero_one_section]).
* A series that is constant to rounding (a period-1 orbit on the stroboscopic section) has
  rounding noise as its only variation, and noise looks diffusive: such a series (standard
  deviation below ``tol`` times its scale) returns K = 0 instead.
* Period-n orbits resonate with c near 2*pi*k/n; taking the median over many c handles the few
  resonant ones. Transients must be discarded (they are not stationary).
* N of a few hundred is the practical minimum; N ~ 1000-5000 gives K within ~0.1 of 0 or 1.

References
----------
G. A. Gottwald, I. Melbourne, Proc. R. Soc. A 460 (2004) 603-611;
G. A. Gottwald, I. Melbourne, SIAM J. Appl. Dyn. Syst. 8 (2009) 129-145 (implementation).
"""

from __future__ import annotations

import functools
import math

import numpy as np
from numba import njit, prange

from dwo_env.defaults import STEPS_PER_PERIOD
from dwo_env.params import OscillatorParams

from ._checks import check_float, check_int
from .poincare import poincare_section

__all__ = ["zero_one_test", "zero_one_batch", "zero_one_section"]

_C_RANGE = (math.pi / 5, 4 * math.pi / 5)


def _make_msd(par):
    def kernel(sx, cosT, sinT, ncut, out):
        # sx (N, L) series; cosT, sinT (N, nc) = cos, sin(c_k*j), j = 1..N; out (L, nc, ncut).
        # Per column: the p_c, q_c cumulative sums (each c its own sequential sum, c innermost:
        # vectorised) and M_c(n) = mean over j of |(p, q)_c(j + n) - (p, q)_c(j)|^2.
        _par = par  # noqa: F841 (cache key: serial and parallel compile apart)
        N, L = sx.shape
        nc = cosT.shape[1]
        for i in prange(L):
            pr = np.empty((N, nc))
            qr = np.empty((N, nc))
            ap = np.zeros(nc)
            aq = np.zeros(nc)
            for j in range(N):
                f = sx[j, i]
                for k in range(nc):
                    ap[k] += f * cosT[j, k]
                    aq[k] += f * sinT[j, k]
                    pr[j, k] = ap[k]
                    qr[j, k] = aq[k]
            acc = np.empty(nc)
            for n in range(1, ncut + 1):
                for k in range(nc):
                    acc[k] = 0.0
                for j in range(N - n):
                    for k in range(nc):
                        dp = pr[j + n, k] - pr[j, k]
                        dq = qr[j + n, k] - qr[j, k]
                        acc[k] += dp * dp + dq * dq
                for k in range(nc):
                    out[i, k, n - 1] = acc[k] / (N - n)
    return kernel


@functools.lru_cache(maxsize=None)
def _msd_kernel(parallel: bool):
    par = bool(parallel)
    return njit(cache=True, parallel=par)(_make_msd(par))


def _check_settings(N, n_c, n_cut, c_range):
    if N < 50:
        raise ValueError(f"the series has {N} samples: the 0-1 test needs N >= 50 (better >= 1000)")
    n_c = check_int("n_c", n_c, 1)
    n_cut = N // 10 if n_cut is None else check_int("n_cut", n_cut, 3)
    if n_cut >= N // 2:
        raise ValueError(f"n_cut={n_cut} is out of range: allowed 3 <= n_cut < N/2 = {N // 2}")
    lo, hi = (check_float("c_range", c) for c in c_range)
    if not 0.0 < lo < hi < math.pi:
        raise ValueError(f"c_range={c_range!r} is out of range: allowed 0 < low < high < pi")
    return n_c, n_cut, lo, hi


def _kc(rows, c, n_cut, tol, parallel):
    """K_c (L, n_c) of the finite series ``rows`` (L, N); constant rows give zeros."""
    L, N = rows.shape
    n_c = c.size
    kc = np.zeros((L, n_c))
    scale = np.maximum(1.0, np.mean(np.abs(rows), axis=1))
    live = ~(np.std(rows, axis=1) <= tol * scale)
    if not np.any(live):
        return kc
    j = np.arange(1, N + 1, dtype=np.float64)
    arg = np.outer(c, j)
    cosT = np.ascontiguousarray(np.cos(arg).T)
    sinT = np.ascontiguousarray(np.sin(arg).T)
    sub = np.ascontiguousarray(rows[live].T)
    M = np.empty((sub.shape[1], n_c, n_cut))
    _msd_kernel(bool(parallel))(sub, cosT, sinT, n_cut, M)
    n = np.arange(1, n_cut + 1, dtype=np.float64)
    mean2 = np.mean(rows[live], axis=1) ** 2
    osc = 1.0 - np.cos(np.outer(c, n))
    den_c = (1.0 - np.cos(c))[:, None]
    D = M - (mean2[:, None, None] * osc[None]) / den_c[None]
    xi = n - n.mean()
    Dc = D - D.mean(axis=2, keepdims=True)
    den = np.sqrt(np.sum(xi * xi) * np.sum(Dc * Dc, axis=2))
    with np.errstate(invalid="ignore", divide="ignore"):
        kc[live] = np.where(den > 0, (Dc @ xi) / den, 0.0)
    return kc


def zero_one_test(phi, *, n_c: int = 100, n_cut: int | None = None,
                  c_range: tuple[float, float] = _C_RANGE,
                  seed: int | None = 0, tol: float = 1e-9, return_kc: bool = False):
    """K of the 0-1 test (correlation method) for the series ``phi``.

    Parameters
    ----------
    phi : array_like (N,)
        A stationary scalar series, N >= 50 (use a map-like sampling; see the module caveats).
    n_c : int
        Number of random frequencies c (default 100).
    n_cut : int, optional
        Largest lag n; default N // 10.
    c_range : (float, float)
        Interval of c, default (pi/5, 4*pi/5).
    seed : int or None
        Seed of the c draws (default 0: reproducible).
    tol : float
        A series whose standard deviation is below ``tol*max(1, mean |phi|)`` is treated as
        constant (regular) and gives K = 0.
    return_kc : bool
        Also return the c values and the K_c.

    Returns
    -------
    K : float
        Median of K_c; near 0 regular, near 1 chaotic.
    c, K_c : ndarray (n_c,), only with ``return_kc``
    """
    try:
        phi = np.asarray(phi, dtype=np.float64).ravel()
    except (TypeError, ValueError):
        raise ValueError("phi must be an array of numbers") from None
    N = phi.size
    if N < 50:
        raise ValueError(f"phi has {N} samples: the 0-1 test needs N >= 50 (better >= 1000)")
    if not np.all(np.isfinite(phi)):
        raise ValueError("phi must be finite")
    n_c, n_cut, lo, hi = _check_settings(N, n_c, n_cut, c_range)
    c = np.random.default_rng(seed).uniform(lo, hi, n_c)
    kc = _kc(phi[None, :], c, n_cut, tol, False)[0]
    kval = float(np.median(kc))
    return (kval, c, kc) if return_kc else kval


def zero_one_batch(series, *, n_c: int = 100, n_cut: int | None = None,
                   c_range: tuple[float, float] = _C_RANGE, seed: int | None = 0,
                   tol: float = 1e-9, parallel: bool = False) -> np.ndarray:
    """K of the 0-1 test for every column of ``series`` (N, L): [`zero_one_test`][analysis.zero_one.zero_one_test] batched.

    The same c draws, sums and arithmetic as [`zero_one_test`][analysis.zero_one.zero_one_test] (one implementation: the
    single test is the batch of one column), so each K equals ``zero_one_test`` of its column.
    A column with a non-finite value gives NaN (``zero_one_test`` refuses it); a column whose
    spread is below ``tol`` (relative) gives 0. ``parallel``: numba ``prange`` over columns.

    Raises
    ------
    ValueError
        ``series`` not 2-D, fewer than 50 rows (samples), or settings out of range.
    """
    try:
        series = np.asarray(series, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError("series must be an array of numbers") from None
    if series.ndim != 2:
        raise ValueError(f"series must be 2-D (samples, series), got shape {series.shape}")
    N, L = series.shape
    n_c, n_cut, lo, hi = _check_settings(N, n_c, n_cut, c_range)
    c = np.random.default_rng(seed).uniform(lo, hi, n_c)
    out = np.full(L, np.nan)
    rows = np.ascontiguousarray(series.T)      # (L, N): per-column reductions as on a 1-D series
    finite = np.all(np.isfinite(rows), axis=1)
    if np.any(finite):
        out[finite] = np.median(_kc(rows[finite], c, n_cut, tol, parallel), axis=1)
    return out


def zero_one_section(params: OscillatorParams, x0: float, v0: float, transient_periods: int,
                     periods: int, *, phase: float = 0.0, observable: str = "x",
                     steps_per_period: int = STEPS_PER_PERIOD, policy=None, n_c: int = 100,
                     seed: int | None = 0, **control) -> float:
    """K of the 0-1 test on the stroboscopic section of the orbit from ``(x0, v0)``.

    ``observable`` is "x" or "v" (the section coordinate used as phi); ``periods`` samples after
    ``transient_periods``; ``policy`` and ``control`` (control_steps_per_period, u_max, task,
    task_options) as [`analysis.poincare.poincare_section`][analysis.poincare.poincare_section].
    """
    if observable not in ("x", "v"):
        raise ValueError(f"observable={observable!r}: allowed 'x' or 'v'")
    if np.ndim(x0) != 0 or np.ndim(v0) != 0:
        raise ValueError("x0 and v0 must be scalars (one orbit)")
    xs, vs = poincare_section(params, x0, v0, transient_periods, periods, phase=phase,
                              steps_per_period=steps_per_period, policy=policy, **control)
    return zero_one_test(xs if observable == "x" else vs, n_c=n_c, seed=seed)
