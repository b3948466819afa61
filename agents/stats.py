"""Interval estimates for evaluation tables: few-sample means, proportions, and results across
training seeds (Agarwal et al., "Deep RL at the edge of the statistical precipice", NeurIPS 2021).

Within one agent's evaluation (one training seed, ``n`` initial conditions):

* [`t_interval`][agents.stats.t_interval]: the mean with a Student-t interval (not ``z = 1.96``; at ``n = 32`` the t
  quantile is 2.04, at ``n = 5`` it is 2.78); a column without spread (every start gave the
  same value, e.g. zero saturation) has no interval (NaN), since the sample says nothing about
  its width;
* [`wilson`][agents.stats.wilson] : a binomial proportion with the Wilson score interval.

Across training seeds (``runs`` agents trained with different seeds, each evaluated on the same
``starts`` initial conditions; scores of shape ``(runs, starts)``):

* [`iqm`][agents.stats.iqm]: the interquartile mean (the mean of the middle 50% of all ``runs * starts``
  scores), robust to one bad seed, more efficient than the median;
* [`stratified_bootstrap`][agents.stats.stratified_bootstrap]: percentile intervals of a statistic from the stratified bootstrap
  of Agarwal et al.: each stratum (here an initial condition, shared by all runs because every
  run is evaluated with the same evaluation seed) resamples its runs with replacement, so the
  interval reflects the variability across training seeds at each start. With 5 runs the
  percentile interval is a little narrow (it estimates each stratum's variance with a factor
  (runs - 1) / runs): a nominal 95% interval covers the truth about 92% of the time
  (tests/agents/test_stats.py measures it);
* [`aggregate`][agents.stats.aggregate] and [`format_aggregate`][agents.stats.format_aggregate]: the IQM and the mean of every metric with their
  intervals, as a table.

The per-start arrays are kept (``save_scores`` / ``load_scores``: one ``.npz``) so that a table
can be re-aggregated without re-running any evaluation.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

__all__ = ["t_interval", "wilson", "wilson_interval", "iqm", "stratified_bootstrap", "aggregate", "format_aggregate",
           "format_estimate", "save_scores", "load_scores"]


def t_interval(a, confidence: float = 0.95) -> tuple[float, float, float]:
    """``(mean, lo, hi)``: the sample mean of the finite entries of ``a`` with its Student-t
    confidence interval.

    Parameters
    ----------
    a : array_like
        Samples (non-finite entries are dropped).
    confidence : float
        Coverage of the interval, in (0, 1).

    Returns
    -------
    tuple of float
        ``(mean, lo, hi)``; ``lo`` and ``hi`` are NaN when fewer than two finite samples remain
        or all of them are equal (no spread: no interval can be estimated), and all three are NaN
        for no finite sample.
    """
    from scipy.stats import t as student_t  # lazy: scipy loads on first use

    _check_confidence(confidence)
    a = np.asarray(a, dtype=float).ravel()
    a = a[np.isfinite(a)]
    if a.size == 0:
        return (math.nan, math.nan, math.nan)
    m = float(a.mean())
    if a.size < 2 or np.all(a == a[0]):
        return (m, math.nan, math.nan)
    h = float(student_t.ppf(0.5 + confidence / 2, a.size - 1)) * float(a.std(ddof=1)) / math.sqrt(a.size)
    return (m, m - h, m + h)


def wilson_interval(k: int, n: int, z: float = 1.96) -> tuple[float, float]:
    """Wilson score interval ``(lo, hi)`` for a binomial proportion k/n at the normal quantile
    ``z`` (the kit's one Wilson interval: the evaluation's proportions and [`wilson`][agents.stats.wilson])."""
    if n == 0:
        return (math.nan, math.nan)
    p = k / n
    den = 1 + z * z / n
    mid = (p + z * z / (2 * n)) / den
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / den
    return (max(0.0, mid - half), min(1.0, mid + half))


def wilson(k: int, n: int, confidence: float = 0.95) -> tuple[float, float, float]:
    """``(k / n, lo, hi)``: a binomial proportion with its Wilson score interval
    ([`wilson_interval`][agents.stats.wilson_interval] at the normal quantile of ``confidence``)."""
    from scipy.stats import norm  # lazy: scipy loads on first use

    _check_confidence(confidence)
    if n < 0 or not 0 <= k <= max(n, 0):
        raise ValueError(f"k={k}, n={n}: allowed 0 <= k <= n")
    lo, hi = wilson_interval(int(k), int(n), z=float(norm.ppf(0.5 + confidence / 2)))
    return (k / n if n else math.nan, lo, hi)


def iqm(x, axis=None):
    """Interquartile mean: the mean of the middle 50% of ``x`` (25% trimmed from each end),
    along ``axis`` (None: over all entries)."""
    from scipy.stats import trim_mean  # lazy: scipy loads on first use

    return trim_mean(np.asarray(x, dtype=float), 0.25, axis=axis)


def _mean(x, axis=None):
    return np.mean(x, axis=axis)


STATISTICS = {"iqm": iqm, "mean": _mean}


def stratified_bootstrap(scores, statistic="iqm", *, confidence: float = 0.95, n_boot: int = 2000,
                         seed: int = 0) -> tuple[float, float, float]:
    """``(estimate, lo, hi)`` of ``statistic`` over all scores with a stratified-bootstrap
    percentile interval.

    Parameters
    ----------
    scores : array_like, shape (runs, strata)
        One row per run (training seed), one column per stratum (initial condition, or task).
        A 1-d array is one stratum (a plain bootstrap over runs).
    statistic : {"iqm", "mean"} or callable
        ``statistic(x, axis)`` of a 2-d array along ``axis=1`` (the flattened scores of one
        bootstrap sample per row).
    confidence : float
        Coverage of the interval, in (0, 1).
    n_boot : int
        Bootstrap samples (>= 100).
    seed : int
        Seeds the resampling.

    Returns
    -------
    tuple of float
        The statistic of ``scores`` and the ``(1 - confidence) / 2`` and ``(1 + confidence) / 2``
        percentiles of its bootstrap distribution; NaN interval when the scores have no spread,
        there is a single run or every bootstrap sample gives the same value (the interval would
        read "[x, x]"); all NaN when a score is not finite.
    """
    if isinstance(statistic, str) and statistic not in STATISTICS:
        raise ValueError(f"statistic={statistic!r}: allowed {sorted(STATISTICS)} or a callable")
    fn = STATISTICS[statistic] if isinstance(statistic, str) else statistic
    _check_confidence(confidence)
    if int(n_boot) < 100:
        raise ValueError(f"n_boot={n_boot}: allowed >= 100")
    s = np.asarray(scores, dtype=float)
    if s.ndim == 1:
        s = s[:, None]
    if s.ndim != 2 or s.size == 0:
        raise ValueError(f"scores: expected a non-empty (runs, strata) array, got shape {np.shape(scores)}")
    if not np.isfinite(s).all():
        return (math.nan, math.nan, math.nan)
    est = float(fn(s.reshape(1, -1), axis=1)[0])
    runs, strata = s.shape
    if runs < 2 or np.all(s == s.flat[0]):
        return (est, math.nan, math.nan)
    rng = np.random.default_rng(seed)
    cols = np.arange(strata)
    boot = np.empty(int(n_boot))
    chunk = max(1, 2_000_000 // s.size)
    for i in range(0, int(n_boot), chunk):
        b = min(chunk, int(n_boot) - i)
        idx = rng.integers(0, runs, size=(b, runs, strata))  # runs resampled within each stratum
        boot[i:i + b] = fn(s[idx, cols].reshape(b, -1), axis=1)
    lo, hi = np.quantile(boot, [0.5 - confidence / 2, 0.5 + confidence / 2])
    if lo == hi:  # a degenerate bootstrap distribution (e.g. the IQM of mostly zeros): no interval
        return (est, math.nan, math.nan)
    return (est, float(lo), float(hi))


def aggregate(scores: dict, *, confidence: float = 0.95, n_boot: int = 2000, seed: int = 0) -> dict:
    """IQM and mean of every metric across runs, with stratified-bootstrap intervals.

    Parameters
    ----------
    scores : dict of str to array_like, shape (runs, strata)
        Per-run, per-start values of each metric ([`load_scores`][agents.stats.load_scores]); a metric measured once
        per run (e.g. the fraction of jump commands met) has one column.

    Returns
    -------
    dict
        ``{metric: {"iqm": (est, lo, hi), "mean": (est, lo, hi), "runs": int, "strata": int}}``.
    """
    out = {}
    for key, s in scores.items():
        s = np.asarray(s, dtype=float)
        s2 = s[:, None] if s.ndim == 1 else s
        out[key] = {"iqm": stratified_bootstrap(s2, "iqm", confidence=confidence, n_boot=n_boot, seed=seed),
                    "mean": stratified_bootstrap(s2, "mean", confidence=confidence, n_boot=n_boot, seed=seed),
                    "runs": s2.shape[0], "strata": s2.shape[1]}
    return out


def format_estimate(est: float, lo: float, hi: float) -> str:
    """``"est [lo, hi]"``, or ``"est"`` alone when the interval is not available (NaN), or
    ``"n/a"`` when the estimate itself is NaN."""
    if not math.isfinite(est):
        return "n/a"
    if math.isfinite(lo) and math.isfinite(hi):
        return f"{est:.4g} [{lo:.3g}, {hi:.3g}]"
    return f"{est:.4g}"


def format_aggregate(agg: dict, label: str = "", metrics=None) -> str:
    """A plain-text table: one row per metric, IQM and mean with their 95% intervals."""
    keys = [k for k in (metrics or agg) if k in agg]
    head = ["metric", "IQM [95% CI]", "mean [95% CI]", "runs x starts"]
    rows = [[k, format_estimate(*agg[k]["iqm"]), format_estimate(*agg[k]["mean"]),
             f"{agg[k]['runs']} x {agg[k]['strata']}"] for k in keys]
    w = [max(len(str(x)) for x in col) for col in zip(head, *rows)]
    lines = [label] if label else []
    lines += ["  ".join(h.ljust(k) for h, k in zip(head, w)), "  ".join("-" * k for k in w)]
    lines += ["  ".join(str(c).ljust(k) for c, k in zip(row, w)) for row in rows]
    return "\n".join(lines)


def save_scores(path, scores: dict, runs=None, **meta) -> Path:
    """Write per-run, per-start ``scores`` (``{metric: (runs, strata)}``), the run names and
    ``meta`` (evaluation settings, JSON-able) to one ``.npz``."""
    path = Path(path)
    arrays = {f"score/{k}": np.asarray(v, dtype=float) for k, v in scores.items()}
    np.savez(path, **arrays, runs=np.asarray(list(runs or []), dtype=str),
             meta=np.asarray(json.dumps(meta, default=str)))
    return path


def load_scores(path) -> tuple[dict, list, dict]:
    """``(scores, runs, meta)`` from [`save_scores`][agents.stats.save_scores]'s file."""
    with np.load(path, allow_pickle=False) as z:
        scores = {k[len("score/"):]: z[k] for k in z.files if k.startswith("score/")}
        return scores, [str(r) for r in z["runs"]], json.loads(str(z["meta"]))


def _check_confidence(confidence):
    if not 0 < confidence < 1:
        raise ValueError(f"confidence={confidence}: allowed 0 < confidence < 1")
