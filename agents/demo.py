"""The main job of ``make demo``.

    python -m agents.demo --out demo_out

1. Simulates the paper's case (alpha=0.1, p=0.5, q=2.5, delta=-2, gamma=q, omega=1.1) at the
   regular point mu = 0.05 and the chaotic point mu = 0.24 and draws the phase portraits with
   their Poincare sections (``phase_portrait_poincare.png``).
2. Loads the pretrained ``suppress`` agent (and the domain-randomized ``suppress_dr`` and the
   non-invasive ``suppress_noninvasive``) and evaluates them at mu = 0.24 against the
   uncontrolled system and three baselines (Melnikov cancellation, Pyragas delayed feedback,
   tuned OGY): 32 initial conditions, 500 forcing periods, closed-loop Lyapunov exponents, the
   0-1 test, the capture fraction and time, total effort and the steady-state force. Prints the
   table and writes ``evaluation.txt`` and ``comparison.png``. The SB3 networks act through
   [`agents.rollout.numpy_policy`][agents.rollout] (their deterministic forward in numpy: the same
   statistics as ``predict``, a fifth of the time; the model cards' tables used ``predict``, so
   the last digits of a chaotic start's numbers may differ from theirs).
"""

from __future__ import annotations

import argparse
import os
import time

from analysis._mpl import subplots
from dwo_env import OscillatorParams, simulate

from . import pretrained
from .cli import build_policies
from .controllers import OGYLock
from .evaluate import evaluate, evaluation_kwargs, format_table
from .plots import plot_comparison
from .rollout import fast_policy


def phase_portraits(out: str, periods: int = 1000):
    steps = 200
    fig, axes = subplots(1, 2, figsize=(11, 4.5))
    for ax, mu, color in zip(axes, (0.05, 0.24), ("C0", "C3")):
        P = OscillatorParams(mu=mu)
        T = P.period
        t0 = time.perf_counter()
        t, x, v = simulate(P, 0.45, 0.1, t_end=periods * T, dt=T / steps)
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
    path = os.path.join(out, "phase_portrait_poincare.png")
    fig.savefig(path, dpi=120)
    print(f"wrote {path}")


def _fast(pol):
    """``pol`` with its SB3 network (if any) run by [`agents.rollout.numpy_policy`][agents.rollout]: an SB3
    model, or an OGY lock whose approach policy is one."""
    if isinstance(pol, OGYLock) and hasattr(getattr(pol.policy, "__wrapped__", None), "policy"):
        return OGYLock(fast_policy(pol.policy.__wrapped__), pol.locks)
    if hasattr(pol, "predict") and hasattr(pol, "policy"):
        return fast_policy(pol)
    return pol


def agent_comparison(out: str, n: int = 32, periods: float = 500, seed: int = 1000):
    kw = evaluation_kwargs(pretrained.env_kwargs("suppress"))
    entries = build_policies(["pretrained", "pretrained:suppress_dr", "pretrained:suppress_noninvasive",
                              "zero", "cancellation", "pyragas", "ogy"],
                             "suppress", kw)
    mu = entries[0][2].get("mu", 0.24)
    results = []
    for name, pol, ekw in entries:
        t0 = time.perf_counter()
        results.append(evaluate(_fast(pol), "suppress", env_kwargs=ekw, name=name, n=n, periods=periods,
                                seed=seed))
        print(f"  evaluated {name} in {time.perf_counter() - t0:.1f} s")
    table = format_table(results)
    print(f"\nsuppress at mu = {mu}: {n} initial conditions, {periods:g} forcing periods "
          f"(mean [95% CI]; 'regular' = lambda1 < 0 and K < 0.1)")
    print(table)
    with open(os.path.join(out, "evaluation.txt"), "w") as f:
        f.write(table + "\n")
    path = plot_comparison(results, os.path.join(out, "comparison.png"))
    print(f"wrote {out}/evaluation.txt and {path}")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", default="demo_out", help="output folder (default demo_out)")
    ap.add_argument("--periods", type=int, default=1000, help="forcing periods for the phase portraits")
    ap.add_argument("--n", type=int, default=32, help="initial conditions for the evaluation")
    args = ap.parse_args(argv)
    os.makedirs(args.out, exist_ok=True)
    t0 = time.perf_counter()
    phase_portraits(args.out, args.periods)
    agent_comparison(args.out, n=args.n)
    print(f"demo done in {time.perf_counter() - t0:.0f} s")


if __name__ == "__main__":
    main()
