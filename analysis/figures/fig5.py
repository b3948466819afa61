"""Fig. 5 of Litak, Borowiec, Syta: lambda_1 and the bifurcation diagram versus mu at omega = 1.1.

The paper's case: alpha = 0.1, omega = 1.1, p = 0.5, q = 2.5, delta = -2, gamma = q, mu in
[0, 0.5] (step 0.0025, 201 values), every mu restarted from (x0, v0) = (0.45, 0.1) at t0 = 0;
RK4 with 200 steps per forcing period, 300 transient and 1500 averaged periods, lambda_1 by
two-trajectory renormalisation every period (Wolf's method, as the paper).

* Fig. 5a: lambda_1 vs mu (with its batch-means standard error); the paper's chaotic windows
  [0.23, 0.27] and [0.33, 0.38] are shaded for comparison.
* Fig. 5b: the bifurcation diagram (stroboscopic x at omega*t = 0 mod 2*pi, last 300 periods)
  with the attractor size x_min, x_max (extremes of x over the 1500 averaged periods).

Writes ``fig5.png`` and the numbers ``fig5.csv`` (mu, lambda_1, stderr, x_min, x_max),
``fig5_bifurcation.csv`` (mu, x, v of the plotted section points) and ``fig5_windows.csv`` (the
intervals of mu with lambda_1 > 0) into ``--out`` (default ``figures/``), and prints the windows.

    python -m analysis.figures.fig5 --out figures/
"""

from __future__ import annotations

import argparse
import pathlib
import sys
import time

import numpy as np

from analysis.bifurcation import bifurcation_diagram
from dwo_env.params import OscillatorParams

from .._mpl import subplots

PARAMS = OscillatorParams(alpha=0.1, p=0.5, q=2.5, delta=-2.0, gamma=2.5, omega=1.1)
X0, V0 = 0.45, 0.1
MU = np.round(np.arange(201) * 0.0025, 10)
TRANSIENT, PERIODS, SPP = 300, 1500, 200
N_PLOT = 300
PAPER_WINDOWS = ((0.23, 0.27), (0.33, 0.38))


def compute(mu=MU, transient=TRANSIENT, periods=PERIODS, spp=SPP, progress=None):
    """The sweep: a [`BifurcationDiagram`][analysis.bifurcation.BifurcationDiagram] with ``lam`` filled."""
    return bifurcation_diagram(PARAMS, "mu", mu, x0=X0, v0=V0, transient_periods=transient,
                               periods=periods, steps_per_period=spp, lyapunov=True,
                               progress=progress)


def windows(mu: np.ndarray, lam: np.ndarray) -> list[tuple[float, float, int]]:
    """Maximal runs of consecutive grid values with lambda_1 > 0: ``(first, last, count)``."""
    pos = lam > 0
    out = []
    i = 0
    while i < pos.size:
        if pos[i]:
            j = i
            while j + 1 < pos.size and pos[j + 1]:
                j += 1
            out.append((float(mu[i]), float(mu[j]), j - i + 1))
            i = j + 1
        else:
            i += 1
    return out


def merged_windows(mu, lam, gap: float = 0.0126):
    """Runs of lambda_1 > 0 merged across gaps (regular points) narrower than ``gap``."""
    runs = windows(mu, lam)
    out: list[list[float]] = []
    for a, b, _ in runs:
        if out and a - out[-1][1] < gap:
            out[-1][1] = b
        else:
            out.append([a, b])
    return [tuple(w) for w in out]


def summary(d) -> str:
    mu, lam = d.values, d.lam
    lines = ["Fig. 5 (alpha=0.1, omega=1.1, p=0.5, q=2.5, delta=-2, gamma=2.5; (x0, v0) = (0.45, 0.1)):"]
    for m in (0.05, 0.24):
        i = int(np.argmin(np.abs(mu - m)))
        if abs(mu[i] - m) < 1e-9:
            lines.append(f"  lambda_1(mu={m}) = {lam[i]:+.4f} +- {d.lam_stderr[i]:.4f}")
    lines.append("  runs of lambda_1 > 0 (first, last, number of grid values):")
    for a, b, n in windows(mu, lam):
        lines.append(f"    [{a:.4f}, {b:.4f}]  ({n})")
    mw = merged_windows(mu, lam)
    lines.append("  chaotic windows (runs merged across gaps < 0.0125): "
                 + ", ".join(f"[{a:.4f}, {b:.4f}]" for a, b in mw))
    lines.append("  paper: " + ", ".join(f"[{a}, {b}]" for a, b in PAPER_WINDOWS))
    return "\n".join(lines)


def plot(d, out: pathlib.Path, n_plot: int = N_PLOT) -> list[pathlib.Path]:
    mu, lam = d.values, d.lam
    fig, (ax1, ax2) = subplots(2, 1, figsize=(8, 8), sharex=True)
    for a, b in PAPER_WINDOWS:
        ax1.axvspan(a, b, color="C1", alpha=0.15, lw=0)
        ax2.axvspan(a, b, color="C1", alpha=0.10, lw=0)
    ax1.axhline(0.0, color="0.4", lw=0.8)
    ax1.plot(mu, lam, "-", color="C0", lw=1.0)
    ax1.plot(mu, lam, ".", color="C0", ms=3)
    if d.lam_stderr is not None:
        ax1.fill_between(mu, lam - 2 * d.lam_stderr, lam + 2 * d.lam_stderr, color="C0", alpha=0.2, lw=0)
    ax1.set_ylabel(r"$\lambda_1$")
    ax1.set_title(r"(a) maximal Lyapunov exponent (shaded orange: paper's $\lambda_1>0$ windows)",
                  fontsize=10)
    ax1.grid(True, alpha=0.3)
    m, x = d.points(last=n_plot)
    ax2.plot(m, x, ",", color="k", alpha=0.6)
    ax2.plot(mu, d.x_max, "-", color="C3", lw=1.0, label=r"$x_{max}$")
    ax2.plot(mu, d.x_min, "-", color="C2", lw=1.0, label=r"$x_{min}$")
    ax2.set_xlabel(r"$\mu$")
    ax2.set_ylabel(r"$x$ (stroboscopic, $\omega t = 0$ mod $2\pi$)")
    ax2.set_title(f"(b) bifurcation diagram (last {n_plot} periods) and attractor size", fontsize=10)
    ax2.set_xlim(float(mu[0]), float(mu[-1]))
    ax2.legend(fontsize=8, loc="upper left")
    ax2.grid(True, alpha=0.3)
    fig.suptitle(r"Fig. 5: $\alpha=0.1$, $\omega=1.1$, $p=0.5$, $q=\gamma=2.5$, $\delta=-2$, "
                 r"$(x_0, v_0)=(0.45, 0.1)$", fontsize=11)
    fig.tight_layout()
    f = out / "fig5.png"
    fig.savefig(f, dpi=120)
    return [f]


def save_csv(d, out: pathlib.Path, n_plot: int = N_PLOT) -> list[pathlib.Path]:
    files = [out / "fig5.csv", out / "fig5_bifurcation.csv", out / "fig5_windows.csv"]
    np.savetxt(files[0], np.column_stack([d.values, d.lam, d.lam_stderr, d.x_min, d.x_max]),
               delimiter=",", header="mu,lambda1,lambda1_stderr,x_min,x_max", comments="", fmt="%.17g")
    xs = d.x[-n_plot:]
    vs = d.v[-n_plot:]
    mm = np.broadcast_to(d.values, xs.shape)
    np.savetxt(files[1], np.column_stack([mm.T.ravel(), xs.T.ravel(), vs.T.ravel()]), delimiter=",",
               header="mu,x,v", comments="", fmt="%.10g")
    rows = [("run", a, b, n) for a, b, n in windows(d.values, d.lam)]
    rows += [("merged", a, b, 0) for a, b in merged_windows(d.values, d.lam)]
    rows += [("paper", a, b, 0) for a, b in PAPER_WINDOWS]
    with open(files[2], "w") as fh:
        fh.write("kind,mu_first,mu_last,n_values\n")
        for kind, a, b, n in rows:
            fh.write(f"{kind},{a:.4f},{b:.4f},{n}\n")
    return files


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m analysis.figures.fig5", description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="figures", help="output directory (default: figures/)")
    ap.add_argument("--quick", action="store_true",
                    help="a coarse, short sweep (smoke test: 21 values, 50 + 200 periods)")
    args = ap.parse_args(argv)
    out = pathlib.Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    t = time.perf_counter()
    if args.quick:
        d = compute(mu=MU[::10], transient=50, periods=200)
    else:
        d = compute()
    elapsed = time.perf_counter() - t
    n_plot = min(N_PLOT, d.x.shape[0])
    files = save_csv(d, out, n_plot) + plot(d, out, n_plot)
    print(summary(d))
    print(f"  sweep: {d.values.size} values x {d.x.shape[0]} periods in {elapsed:.2f} s")
    for f in files:
        print("wrote", f)
    return 0


if __name__ == "__main__":
    sys.exit(main())
