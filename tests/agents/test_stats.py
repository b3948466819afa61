"""Interval estimates of agents.stats: coverage on synthetic data with a known truth."""

import math

import numpy as np
import pytest

from agents import stats


def test_t_interval_covers_the_mean_at_the_nominal_rate_with_few_samples():
    rng = np.random.default_rng(0)
    hits, hits_z = 0, 0
    for _ in range(1000):
        a = rng.normal(2.0, 3.0, size=5)
        m, lo, hi = stats.t_interval(a)
        hits += lo <= 2.0 <= hi
        h = 1.96 * a.std(ddof=1) / math.sqrt(a.size)
        hits_z += m - h <= 2.0 <= m + h
    assert 0.93 <= hits / 1000 <= 0.97
    assert hits_z / 1000 < 0.91  # z = 1.96 at n = 5 undercovers: the reason for t


def test_t_interval_no_spread_gives_no_interval():
    assert stats.t_interval(np.zeros(32))[0] == 0.0
    assert all(math.isnan(v) for v in stats.t_interval(np.zeros(32))[1:])
    assert all(math.isnan(v) for v in stats.t_interval([1.5])[1:])
    assert all(math.isnan(v) for v in stats.t_interval([np.nan, np.nan]))
    m, lo, hi = stats.t_interval([1.0, np.nan, 3.0])
    assert m == 2.0 and lo < 2.0 < hi
    assert stats.format_estimate(*stats.t_interval(np.zeros(32))) == "0"
    assert stats.format_estimate(math.nan, math.nan, math.nan) == "n/a"


def test_wilson_covers_a_small_proportion():
    rng = np.random.default_rng(1)
    p, n = 0.1, 32
    hits = 0
    for _ in range(1000):
        k = rng.binomial(n, p)
        _, lo, hi = stats.wilson(k, n)
        hits += lo <= p <= hi
    assert 0.90 <= hits / 1000 <= 0.99
    assert stats.wilson(0, 32)[2] > 0  # 0/32 still has a positive upper bound
    with pytest.raises(ValueError, match="k=5, n=3"):
        stats.wilson(5, 3)


def _synthetic(rng, runs=5, strata=32):
    # stratum means symmetric about 1.0, run-to-run noise symmetric: mean and IQM are both 1.0
    centers = 1.0 + np.linspace(-0.5, 0.5, strata)
    return centers[None, :] + rng.normal(0, 0.3, size=(runs, strata))


@pytest.mark.parametrize("statistic, draws", [("mean", 1000), ("iqm", 500)])
def test_stratified_bootstrap_covers_the_truth(statistic, draws):
    rng = np.random.default_rng(2)
    hits = 0
    for i in range(draws):
        _, lo, hi = stats.stratified_bootstrap(_synthetic(rng), statistic, n_boot=500, seed=i)
        hits += lo <= 1.0 <= hi
    # 5 runs: the percentile interval is ~sqrt(4/5) too narrow, ~92% for a nominal 95%
    assert 0.88 <= hits / draws <= 0.99


def test_stratified_bootstrap_resamples_within_strata():
    # every run agrees at each start: resampling runs within a start changes nothing
    s = np.tile(np.arange(8.0), (5, 1))
    est, lo, hi = stats.stratified_bootstrap(s, "mean")
    assert est == 3.5 and math.isnan(lo) and math.isnan(hi)  # a degenerate bootstrap: no interval
    # the IQM of mostly zeros: every resample gives 0, printed without "[0, 0]"
    s = np.zeros((5, 32))
    s[0, 0] = 1.0
    assert stats.format_estimate(*stats.stratified_bootstrap(s, "iqm")) == "0"
    # a plain bootstrap over all 40 scores would vary; the stratified one must not
    s = np.array([[0.0, 10.0], [1.0, 11.0], [2.0, 12.0]])
    est, lo, hi = stats.stratified_bootstrap(s, "mean", n_boot=2000)
    assert est == pytest.approx(6.0)
    assert 5.0 <= lo < est < hi <= 7.0  # each stratum's mean moves within [min, max] of its runs


def test_stratified_bootstrap_edge_cases():
    assert all(math.isnan(v) for v in stats.stratified_bootstrap(np.zeros((5, 3)))[1:])
    assert all(math.isnan(v) for v in stats.stratified_bootstrap(np.ones((1, 30)))[1:])
    assert all(math.isnan(v) for v in stats.stratified_bootstrap([[1.0, np.nan], [2.0, 3.0]]))
    with pytest.raises(ValueError, match="statistic='median'"):
        stats.stratified_bootstrap(np.ones((3, 2)), "median")
    with pytest.raises(ValueError, match="n_boot=10"):
        stats.stratified_bootstrap(np.ones((3, 2)), n_boot=10)


def test_iqm_trims_a_quarter_each_side():
    x = np.array([100.0, 1, 2, 3, 4, 5, 6, -100])
    assert stats.iqm(x) == pytest.approx(3.5)  # mean of 2, 3, 4, 5
    assert stats.iqm(np.arange(5.0)) == pytest.approx(2.0)  # one trimmed each side


def test_scores_round_trip_and_aggregate(tmp_path):
    rng = np.random.default_rng(3)
    scores = {"u_rms": rng.uniform(0, 1, (5, 8)), "met": rng.uniform(0, 1, (5, 1))}
    path = stats.save_scores(tmp_path / "s.npz", scores, runs=[f"s{i}" for i in range(5)], n=8)
    back, runs, meta = stats.load_scores(path)
    assert runs == ["s0", "s1", "s2", "s3", "s4"] and meta == {"n": 8}
    for k in scores:
        np.testing.assert_array_equal(back[k], scores[k])
    agg = stats.aggregate(back)
    assert agg["u_rms"]["mean"][0] == pytest.approx(scores["u_rms"].mean())
    assert agg["met"]["strata"] == 1 and agg["met"]["runs"] == 5
    text = stats.format_aggregate(agg, "label")
    assert text.splitlines()[0] == "label" and "u_rms" in text and "5 x 8" in text
