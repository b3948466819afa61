"""agents.tuning: where the shipped Pyragas gains come from (a tiny sweep) and pick_best's rule."""

import math

import numpy as np
import pytest

from agents import controllers as C
from agents.evaluate import evaluate
from agents.tuning import pick_best, tune_cancellation_margin, tune_delayed_feedback

KW = {"mu": 0.24, "u_max": 0.1}
SMALL = dict(n=4, periods=150, seed=0)


def _row(name, regular, rms):
    return {"name": name, "regular": regular, "u_rms_median": rms}


def test_pick_best_takes_the_cheapest_sufficiently_successful_row():
    rows = [_row("cheap but failing", 0.5, 0.001), _row("ok", 0.96, 0.03),
            _row("ok and cheaper", 0.95, 0.02), _row("best success, dearer", 1.0, 0.05)]
    assert pick_best(rows)["name"] == "ok and cheaper"  # regular >= 0.95 (inclusive), least RMS
    assert pick_best(rows, min_success=0.99)["name"] == "best success, dearer"
    assert pick_best(rows, min_success=0.0)["name"] == "cheap but failing"


def test_pick_best_without_a_successful_row_takes_the_most_successful_then_the_cheapest():
    rows = [_row("a", 0.5, 0.01), _row("b", 0.75, 0.04), _row("c", 0.75, 0.03), _row("d", 0.25, 0.001)]
    assert pick_best(rows)["name"] == "c"
    assert pick_best(rows[:1])["name"] == "a"


def test_tiny_pyragas_sweep_evaluates_each_gain_pair_like_evaluate():
    best, rows = tune_delayed_feedback(KW, Ks=(0.05, 0.2), Kvs=(0.1,), progress=False, **SMALL)
    assert [(r["gain_K"], r["gain_Kv"]) for r in rows] == [(0.05, 0.1), (0.2, 0.1)]
    assert best is pick_best(rows)
    for r in rows:
        assert 0.0 <= r["regular"] <= 1.0 and math.isfinite(r["u_rms_median"])
        assert 0.0 < r["u_rms_median"] <= KW["u_max"]  # the delayed feedback acts, within u_max
    # each row is the evaluation of that controller with the same initial conditions and horizon
    direct = evaluate(C.DelayedFeedback(KW["u_max"], 0.2, 0.1), "suppress", env_kwargs=KW, **SMALL)
    for key, val in direct.metrics.items():
        np.testing.assert_array_equal(rows[1][key], val, err_msg=key)
    with pytest.raises(ValueError, match="periods"):
        tune_delayed_feedback(KW, Ks=(0.05,), Kvs=(0.1,), n=2, periods=120, progress=False)


def test_tiny_cancellation_margin_sweep():
    best, rows = tune_cancellation_margin(KW, margins=(-0.2, 0.0), **SMALL)
    assert [r["margin"] for r in rows] == [-0.2, 0.0]
    assert best is pick_best(rows)
    # partial cancellation (margin < 0) cancels less of the forcing: less force
    assert rows[0]["u_rms_median"] < rows[1]["u_rms_median"]
