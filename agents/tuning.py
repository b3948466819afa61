"""Documented gain sweeps for the classical baselines.

    python -m agents.tuning --task suppress --mu 0.24 --u-max 0.1

[`tune_delayed_feedback`][agents.tuning.tune_delayed_feedback] sweeps the Pyragas gains ``(K, Kv)`` on a grid, evaluates each
controller with [`agents.evaluate.evaluate`][agents.evaluate.evaluate] (same initial conditions, horizon and
diagnostics as the agents) and picks by the kit's selection rule
([`agents.selection.select_best`][agents.selection.select_best]): the smallest median RMS force among those
that regularize at least ``min_success`` of the initial conditions (lambda_1 < 0 and K < 0.1);
if none does, the one with the highest success. [`tune_cancellation_margin`][agents.tuning.tune_cancellation_margin] does the same
for the margin of the Melnikov cancellation controller.
"""

from __future__ import annotations

import argparse
import itertools


from dwo_env.defaults import U_MAX
from dwo_env.settings import make_settings

from . import controllers as C
from .evaluate import evaluate
from .selection import MIN_SUCCESS, select_best

__all__ = ["tune_delayed_feedback", "tune_cancellation_margin", "pick_best"]


def pick_best(rows, min_success: float = MIN_SUCCESS):
    """The kit's selection rule ([`select_best`][agents.selection.select_best]) with success
    ``regular`` and cost ``u_rms_median``: the row with the smallest ``u_rms_median`` among
    ``regular >= min_success``, else the most successful (ties: smaller RMS)."""
    return select_best(rows, "regular", ("u_rms_median",), min_success)


def tune_delayed_feedback(env_kwargs: dict, Ks=(0.02, 0.035, 0.05, 0.075, 0.1, 0.2),
                          Kvs=(0.0, 0.05, 0.1, 0.15, 0.2, 0.3), *,
                          n: int = 32, periods: float = 500, seed: int = 0, min_success: float = MIN_SUCCESS,
                          progress: bool = True):
    """Sweep Pyragas gains; returns ``(best_row, rows)`` (rows: the metrics plus ``gain_K``,
    ``gain_Kv``; ``K`` in the metrics is the 0-1 test)."""
    u_max = float(env_kwargs.get("u_max", U_MAX))
    rows = []
    grid = list(itertools.product(Ks, Kvs))
    it = grid
    if progress:
        from tqdm.auto import tqdm  # lazy: progress bars only

        it = tqdm(grid, desc="Pyragas gain sweep")
    for K, Kv in it:
        res = evaluate(C.DelayedFeedback(u_max, K, Kv), "suppress", env_kwargs=env_kwargs,
                       name=f"Pyragas K={K} Kv={Kv}", n=n, periods=periods, seed=seed)
        rows.append({**res.metrics, "gain_K": K, "gain_Kv": Kv})
    return pick_best(rows, min_success), rows


def tune_cancellation_margin(env_kwargs: dict, margins=(-0.3, -0.2, -0.1, 0.0, 0.1), *, n: int = 32,
                             periods: float = 500, seed: int = 0, min_success: float = MIN_SUCCESS):
    """Sweep the margin of the cancellation controller (negative: partial cancellation)."""
    st = make_settings(task="suppress", **env_kwargs)
    rows = []
    for m in margins:
        ctrl = C.MelnikovCancellation(st.params, st.u_max, margin=m)
        res = evaluate(ctrl, "suppress", env_kwargs=env_kwargs, name=f"cancellation margin={m}", n=n,
                       periods=periods, seed=seed)
        rows.append({**res.metrics, "margin": m})
    return pick_best(rows, min_success), rows


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--mu", type=float, default=0.24)
    ap.add_argument("--u-max", type=float, default=0.1)
    ap.add_argument("--n", type=int, default=32)
    ap.add_argument("--periods", type=float, default=500)
    ap.add_argument("--seed", type=int, default=1000)
    args = ap.parse_args(argv)
    kw = {"mu": args.mu, "u_max": args.u_max}
    best, rows = tune_delayed_feedback(kw, n=args.n, periods=args.periods, seed=args.seed)
    print(f"{'K':>6} {'Kv':>6} {'regular':>8} {'u_rms_med':>10} {'u_rms':>8} {'sat':>6}")
    for r in rows:
        print(f"{r['gain_K']:6.3f} {r['gain_Kv']:6.3f} {r['regular']:8.3f} {r['u_rms_median']:10.5f} {r['u_rms']:8.5f} "
              f"{r['saturation']:6.3f}")
    print(f"best: K={best['gain_K']} Kv={best['gain_Kv']} regular={best['regular']:.3f} "
          f"median RMS={best['u_rms_median']:.5f}")


if __name__ == "__main__":
    main()
