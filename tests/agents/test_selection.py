"""agents.selection: the one rule by which every tuning sweep picks its setting."""

import math

import pytest

from agents.selection import select_best, selection_key


def _rows():
    return [
        {"name": "fails, cheapest", "captured": 0.5, "effort_median": 0.1, "capture_time_median": 9.0},
        {"name": "ok, dear", "captured": 1.0, "effort_median": 3.0, "capture_time_median": 1.0},
        {"name": "ok, cheap, slow", "captured": 0.95, "effort_median": 2.0, "capture_time_median": 50.0},
        {"name": "ok, cheap, fast", "captured": 0.97, "effort_median": 2.0, "capture_time_median": 5.0},
    ]


def test_the_cheapest_sufficiently_successful_row_wins_ties_by_the_next_cost():
    rows = _rows()
    costs = ("effort_median", "capture_time_median")
    assert select_best(rows, "captured", costs)["name"] == "ok, cheap, fast"
    # the first cost alone: a tie, the first row of it wins
    assert select_best(rows, "captured", ("effort_median",))["name"] == "ok, cheap, slow"
    # 0.95 is inclusive; above it only "ok, dear" and "ok, cheap, fast" remain
    assert select_best(rows, "captured", costs, min_success=0.96)["name"] == "ok, cheap, fast"
    assert select_best(rows, "captured", costs, min_success=0.99)["name"] == "ok, dear"
    assert select_best(rows, "captured", costs, min_success=0.0)["name"] == "fails, cheapest"


def test_without_a_successful_row_the_most_successful_then_the_cheapest():
    rows = [{"s": 0.5, "c": 2.0}, {"s": 0.7, "c": 5.0}, {"s": 0.7, "c": 4.0}, {"s": 0.1, "c": 0.0}]
    assert select_best(rows, "s", ("c",)) is rows[2]
    # a NaN cost counts as the worst
    rows = [{"s": 0.7, "c": math.nan}, {"s": 0.7, "c": 9.0}]
    assert select_best(rows, "s", ("c",)) is rows[1]
    assert sorted(rows, key=selection_key("s", ("c",)))[0] is rows[1]
    with pytest.raises(ValueError, match="rows is empty"):
        select_best([], "s", ("c",))
