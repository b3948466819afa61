"""Capture time and effort of the OGY locks on every UPO of period <= 2, per LQR weight R and radius
(issue 18, the suppress frontier's locks; docs/optimal.md).

    python scripts/suppress_locks.py [--R 1000 10 1 0.1 0.01] [--radius 0.02 0.04] [--approach none]
    python scripts/suppress_locks.py --R 1000 1 0.1 --radius 0.02 0.05 --approach mintime

For every (R, radius): the locks ([`agents.controllers.upo_locks`][agents.controllers.upo_locks]) alone (``none``: u = 0 away
from the orbits) or behind the minimum-time DP targeting of their neighbourhoods (``mintime``:
[`agents.controllers.MinimumTime`][agents.controllers.MinimumTime]), on the kit's protocol (32 starts, 500 periods, seed
1000): captured share, median capture time under the kit's rule (1e-4) and the strict one (1e-5),
median effort, the largest |u| over the last 100 periods, and the locks' largest closed-loop
multiplier per period. Prints one row each; ``--out`` gets them as JSON.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    ap.add_argument("--R", type=float, nargs="+", default=[1000.0, 10.0, 1.0, 0.1, 0.01],
                    help="the locks' LQR control weights")
    ap.add_argument("--radius", type=float, nargs="+", default=[0.02, 0.04], help="neighbourhood radii")
    ap.add_argument("--approach", choices=("none", "mintime"), default="none",
                    help="away from the orbits: u = 0, or the minimum-time DP targeting")
    ap.add_argument("--grid", type=int, default=301, help="DP grid side (with --approach mintime)")
    ap.add_argument("--out", default=None, help="JSON file for the rows (default: print only)")
    args = ap.parse_args(argv)
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    import torch

    from train_frontier_agents import SUPPRESS_KW, suppress_metrics

    from agents.controllers import MinimumTime, OGYLock, upo_locks
    from analysis.periodic_orbits import find_periodic_orbits
    from dwo_env import OscillatorParams

    torch.set_num_threads(1)
    P = OscillatorParams(mu=SUPPRESS_KW["mu"])
    u_max = SUPPRESS_KW["u_max"]
    ns = argparse.Namespace(eval_n=32, eval_periods_suppress=500, eval_seed=1000)
    orbits = find_periodic_orbits(P, 2, steps_per_period=200)
    rows = []
    for R in args.R:
        for r in args.radius:
            locks = upo_locks(P, u_max, radius=r, R=R, orbits=orbits)
            mult = max(float(np.abs(o.closed_loop_multipliers()[0])) for o in locks)
            t0 = time.perf_counter()
            ctrl = (OGYLock(None, locks) if args.approach == "none" else
                    MinimumTime(P, u_max, "suppress", grid=args.grid, horizon_periods=30, locks=locks))
            solve_s = time.perf_counter() - t0
            m = suppress_metrics(ctrl, SUPPRESS_KW, ns, f"{args.approach} R={R:g} r={r:g}")
            rows.append({"R": R, "radius": r, "approach": args.approach, "closed_loop_multiplier": mult,
                         "solve_s": solve_s, **m})
            print(f"R={R:<7g} r={r:<5g} {args.approach:<8} multiplier {mult:.2g}  captured "
                  f"{m['captured']:.2f}/{m['captured_strict']:.2f}  time {m['capture_time_median']:g}/"
                  f"{m['capture_time_strict_median']:g}  effort {m['effort_median']:.3g}  max|u| tail "
                  f"{m['u_abs_steady_max']:.1e}", flush=True)
    if args.out:
        Path(args.out).write_text(json.dumps(rows, indent=1, default=float))


if __name__ == "__main__":
    main()
