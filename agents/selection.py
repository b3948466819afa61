"""The kit's one rule for picking the best setting of a tuning sweep.

Every sweep that tunes a controller (the Pyragas gains and the cancellation margin in
[`agents.tuning`][agents.tuning], the OGY orbit, radius and gain weight in
[`OGY.tune`][agents.controllers.OGY.tune], the common radius of
[`OGYLock.tune`][agents.controllers.OGYLock.tune]) scores each candidate with
[`agents.evaluate.evaluate`][agents.evaluate.evaluate] and then picks with
[`select_best`][agents.selection.select_best]: among the candidates that succeed on at least
``min_success`` of the starts, the cheapest; if none does, the most successful, then the
cheapest. "Success" and "cost" are metric names, chosen per sweep.
"""

from __future__ import annotations

import math

__all__ = ["select_best", "selection_key", "MIN_SUCCESS"]

#: Fraction of the starts a candidate must succeed on to be ranked by its cost alone.
MIN_SUCCESS = 0.95


def selection_key(success: str, costs: tuple[str, ...], min_success: float = MIN_SUCCESS):
    """The sort key of [`select_best`][agents.selection.select_best]'s rule: smaller is better.

    ``key(row) = (False, 0, row[c] for c in costs)`` when ``row[success] >= min_success``, else
    ``(True, -row[success], row[c] for c in costs)``: every sufficiently successful row ranks
    before every other, the former by their costs (lexicographic), the latter by success first.
    A NaN cost counts as ``+inf`` (worst).
    """
    def cost(row, c):
        val = float(row[c])
        return math.inf if math.isnan(val) else val

    def key(row):
        ok = row[success] >= min_success
        return (not ok, 0.0 if ok else -float(row[success]), *(cost(row, c) for c in costs))

    return key


def select_best(rows, success: str, costs: tuple[str, ...], min_success: float = MIN_SUCCESS):
    """The best row of a sweep: the smallest ``costs`` (lexicographic: ties of the first go to
    the second, ...) among the rows with ``row[success] >= min_success``; if there is none, the
    row with the highest ``row[success]`` (ties: the smallest costs). Remaining ties: the first
    row.

    Parameters
    ----------
    rows : sequence of dict
        One per candidate: its metrics (``EvalResult.metrics``) and whatever else it carries.
    success : str
        The metric that must reach ``min_success`` (a fraction of starts: ``"regular"``,
        ``"captured"``).
    costs : tuple of str
        The metrics to minimise, in order of priority (e.g. ``("effort_median",
        "capture_time_median")``).
    min_success : float
        The success threshold (inclusive).

    Returns
    -------
    dict
        The chosen row (the same object).
    """
    if not rows:
        raise ValueError("rows is empty: no setting to select")
    return min(rows, key=selection_key(success, tuple(costs), min_success))
