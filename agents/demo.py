"""The main job of ``make demo``: simulate the paper's case and draw its phase portrait and Poincare map.

    python -m agents.demo --out demo_out
"""

from __future__ import annotations

import argparse
import os
import time


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", default="demo_out", help="output folder (default demo_out)")
    ap.add_argument("--periods", type=int, default=1000, help="forcing periods to simulate")
    args = ap.parse_args(argv)
    os.makedirs(args.out, exist_ok=True)

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    from dwo_env import OscillatorParams, simulate

    steps = 200
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.5))
    for ax, mu, color in zip(axes, (0.05, 0.24), ("C0", "C3")):
        P = OscillatorParams(mu=mu)
        T = P.period
        t0 = time.perf_counter()
        t, x, v = simulate(P, 0.45, 0.1, t_end=args.periods * T, dt=T / steps)
        wall = time.perf_counter() - t0
        keep = t > 100 * T  # drop the transient
        ax.plot(x[keep], v[keep], "-", lw=0.15, color="0.7", label="phase portrait")
        ps = slice(100 * steps, None, steps)  # stroboscopic samples at omega*t = 0 mod 2 pi
        ax.plot(x[ps], v[ps], ".", ms=2.5, color=color, label="Poincare section")
        ax.set(xlabel="x", ylabel="v", title=f"mu = {mu} (alpha=0.1, p=0.5, q=2.5, omega=1.1)")
        ax.legend(loc="upper right", fontsize=8)
        print(f"mu = {mu}: {len(t) - 1} RK4 steps in {wall:.3f} s; "
              f"{len(x[ps])} Poincare points, x in [{x[keep].min():.3f}, {x[keep].max():.3f}]")
    fig.tight_layout()
    path = os.path.join(args.out, "phase_portrait_poincare.png")
    fig.savefig(path, dpi=120)
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
