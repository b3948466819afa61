"""Fig. 6 of Litak, Borowiec, Syta: the Melnikov curve and the two trial points mu = 0.05, 0.24.

* Fig. 6a: the Melnikov critical amplitude ``mu_c/alpha`` versus omega (alpha = 0.1, p = 0.5,
  q = gamma = 2.5, delta = -2) with the dashed line omega = 1.1 and the trial points
  ``mu/alpha = 0.5`` (mu = 0.05, below the curve: regular) and ``2.4`` (mu = 0.24, above it:
  the homoclinic tangle exists and the motion is chaotic). Needs ``dwo_env.melnikov``; drawn
  only when it is importable.
* Fig. 6b, 6c: phase portraits (the last 20 forcing periods of the orbit from (0.45, 0.1)
  after 300 transient periods) with the stroboscopic Poincare map (omega*t = 0 mod 2*pi, 3000
  periods) at mu = 0.05 (a single loop and a single point: period-1, synchronised) and
  mu = 0.24 (a strange attractor). Fig. 6d: the mu = 0.24 Poincare map alone (20000 periods).

Writes ``fig6.png`` and the numbers ``fig6a_melnikov.csv`` (omega, mu_c/alpha),
``fig6_orbits.csv`` (mu, t, x, v of the portraits), ``fig6_poincare.csv`` (mu, x, v of the
maps) and ``fig6_points.csv`` (the trial points with lambda_1 and the 0-1 test K) into ``--out``
(default ``figures/``).

    python -m analysis.figures.fig6 --out figures/
"""

from __future__ import annotations

import argparse
import pathlib
import sys

import numpy as np

from analysis.lyapunov import max_lyapunov
from analysis.poincare import orbit, poincare_section
from analysis.zero_one import zero_one_test
from dwo_env.melnikov import critical_amplitude
from dwo_env.params import OscillatorParams

from .._mpl import subplots

PARAMS = OscillatorParams(alpha=0.1, p=0.5, q=2.5, delta=-2.0, gamma=2.5, omega=1.1)
X0, V0 = 0.45, 0.1
TRIAL_MU = (0.05, 0.24)
OMEGA = np.linspace(0.05, 3.0, 600)
TRANSIENT = 300
PORTRAIT_PERIODS = 20
MAP_PERIODS = 3000
MAP_PERIODS_D = 20000


def melnikov_curve(omega=OMEGA):
    """``mu_c/alpha`` on ``omega``."""
    return np.asarray(critical_amplitude(PARAMS, omega=omega)) / PARAMS.alpha


def compute(map_periods=MAP_PERIODS, map_periods_d=MAP_PERIODS_D, portrait_periods=PORTRAIT_PERIODS):
    d = {"melnikov": melnikov_curve(), "mu_c_11": None, "trial": {}}
    if d["melnikov"] is not None:
        d["mu_c_11"] = float(critical_amplitude(PARAMS))
    for mu in TRIAL_MU:
        P = PARAMS.replace(mu=mu)
        o = orbit(P, X0, V0, TRANSIENT, portrait_periods)
        xs, vs = poincare_section(P, X0, V0, TRANSIENT, map_periods)
        lam = max_lyapunov(P, X0, V0, TRANSIENT, 1500)
        k01 = zero_one_test(xs)
        d["trial"][mu] = dict(orbit=o, x=xs, v=vs, lam=lam, K=k01)
    P = PARAMS.replace(mu=TRIAL_MU[1])
    d["map_d"] = poincare_section(P, X0, V0, TRANSIENT, map_periods_d)
    return d


def summary(d) -> str:
    lines = ["Fig. 6 (alpha=0.1, omega=1.1, p=0.5, q=gamma=2.5, delta=-2; (x0, v0) = (0.45, 0.1)):"]
    if d["mu_c_11"] is None:
        lines.append("  (a) skipped: dwo_env.melnikov is not available")
    else:
        mc = d["mu_c_11"]
        lines.append(f"  mu_c(omega=1.1) = {mc:.6f}  (mu_c/alpha = {mc / PARAMS.alpha:.4f})")
    for mu, t in d["trial"].items():
        xs = t["x"]
        spread = float(np.ptp(xs))
        side = "above" if d["mu_c_11"] is not None and mu > d["mu_c_11"] else "below"
        where = f", {side} mu_c" if d["mu_c_11"] is not None else ""
        lines.append(f"  mu = {mu}{where}: lambda_1 = {t['lam']:+.4f}, 0-1 test K = {t['K']:.3f}, "
                     f"Poincare spread (ptp x) = {spread:.3g}")
    return "\n".join(lines)


def plot(d, out: pathlib.Path) -> list[pathlib.Path]:
    fig, axs = subplots(2, 2, figsize=(11, 9.5))
    ax = axs[0, 0]
    if d["melnikov"] is not None:
        ax.semilogy(OMEGA, d["melnikov"], "-", color="C0", label=r"$\mu_c/\alpha$ (Melnikov)")
        ax.axvline(PARAMS.omega, ls="--", color="0.3", lw=1.0)
        for mu, mk, col in zip(TRIAL_MU, ("o", "s"), ("C2", "C3")):
            ax.plot([PARAMS.omega], [mu / PARAMS.alpha], mk, color=col, ms=7,
                    label=rf"$\mu={mu}$ ($\mu/\alpha={mu / PARAMS.alpha:g}$)")
        ax.set_xlabel(r"$\omega$")
        ax.set_ylabel(r"$\mu_c/\alpha$")
        ax.set_xlim(0, 3)
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=8)
        ax.set_title(r"(a) Melnikov curve, $\omega = 1.1$ dashed", fontsize=10)
    else:
        ax.text(0.5, 0.5, "dwo_env.melnikov not available", ha="center", va="center",
                transform=ax.transAxes)
        ax.set_axis_off()
    for ax, mu, tag in ((axs[0, 1], TRIAL_MU[0], "b"), (axs[1, 0], TRIAL_MU[1], "c")):
        t = d["trial"][mu]
        o = t["orbit"]
        ax.plot(o.x, o.v, "-", color="0.6", lw=0.5, label="phase portrait")
        ax.plot(t["x"], t["v"], ".", color="k" if mu > 0.1 else "C3", ms=1.5 if mu > 0.1 else 8,
                label="Poincare map")
        ax.set_xlabel("x")
        ax.set_ylabel("v")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8, loc="upper right")
        ax.set_title(rf"({tag}) $\mu={mu}$: $\lambda_1={t['lam']:+.3f}$, K={t['K']:.2f}", fontsize=10)
    ax = axs[1, 1]
    xs, vs = d["map_d"]
    ax.plot(xs, vs, ",", color="k")
    ax.set_xlabel("x")
    ax.set_ylabel("v")
    ax.grid(True, alpha=0.3)
    ax.set_title(rf"(d) Poincare map, $\mu={TRIAL_MU[1]}$, {xs.size} periods", fontsize=10)
    fig.suptitle(r"Fig. 6: $\alpha=0.1$, $\omega=1.1$, $p=0.5$, $q=\gamma=2.5$, $\delta=-2$", fontsize=11)
    fig.tight_layout()
    f = out / "fig6.png"
    fig.savefig(f, dpi=120)
    return [f]


def save_csv(d, out: pathlib.Path) -> list[pathlib.Path]:
    files = []
    if d["melnikov"] is not None:
        files.append(out / "fig6a_melnikov.csv")
        np.savetxt(files[-1], np.column_stack([OMEGA, d["melnikov"]]), delimiter=",",
                   header="omega,mu_c_over_alpha", comments="", fmt="%.17g")
    rows_o, rows_p = [], []
    for mu, t in d["trial"].items():
        o = t["orbit"]
        rows_o.append(np.column_stack([np.full(o.t.size, mu), o.t, o.x, o.v]))
        rows_p.append(np.column_stack([np.full(t["x"].size, mu), t["x"], t["v"]]))
    files.append(out / "fig6_orbits.csv")
    np.savetxt(files[-1], np.vstack(rows_o), delimiter=",", header="mu,t,x,v", comments="", fmt="%.10g")
    files.append(out / "fig6_poincare.csv")
    np.savetxt(files[-1], np.vstack(rows_p), delimiter=",", header="mu,x,v", comments="", fmt="%.10g")
    files.append(out / "fig6_points.csv")
    with open(files[-1], "w") as fh:
        fh.write("mu,mu_over_alpha,mu_c,lambda1,K_01\n")
        for mu, t in d["trial"].items():
            mc = "" if d["mu_c_11"] is None else f"{d['mu_c_11']:.10g}"
            fh.write(f"{mu},{mu / PARAMS.alpha:g},{mc},{t['lam']:.10g},{t['K']:.6g}\n")
    return files


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m analysis.figures.fig6", description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="figures", help="output directory (default: figures/)")
    ap.add_argument("--quick", action="store_true", help="fewer Poincare points (smoke test)")
    args = ap.parse_args(argv)
    out = pathlib.Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    d = compute(map_periods=300, map_periods_d=1000) if args.quick else compute()
    files = save_csv(d, out) + plot(d, out)
    print(summary(d))
    for f in files:
        print("wrote", f)
    return 0


if __name__ == "__main__":
    sys.exit(main())
