"""Fig. 4 of Litak, Borowiec, Syta: Melnikov critical amplitude mu_c/alpha.

* Fig. 4a-d: ``mu_c/alpha`` vs omega in [0.01, 3] for p in {0.1, 0.5, 1, 2}, one panel per
  q in {2.5, 3, 3.5, 4} (delta = -2, gamma = q; log y axis).
* Fig. 4e: ``ln(mu_c/alpha)`` vs p in [0, 2] for omega in {0.5, 1, 1.5}, q = 2.5 and 3.5, with
  the least-squares straight lines.
* Fig. 4f: the slope ``kappa = d ln(mu_c/alpha)/dp`` (least-squares over p in [0, 2]) vs q in
  (2, 6] at omega = 1, next to the paper's trial curves ``1/(q/1.3 - 1)`` (text) and
  ``1/(q/1.3 + 1)`` (caption). kappa is negative here (mu_c falls with p: |v*| < 1 on the orbit),
  so ``-kappa`` is plotted against the trials.

Writes ``fig4.png`` (all six panels), ``fig4_ad.png``, ``fig4_e.png``, ``fig4_f.png`` and the
numbers ``fig4_ad.csv``, ``fig4_e.csv``, ``fig4_f.csv`` into ``--out`` (default ``figures/``), and
prints a summary (linearity in p, omega-independence of kappa, trial-curve errors).

    python -m analysis.figures.fig4 --out figures/
"""

from __future__ import annotations

import argparse
import math
import pathlib
import sys

import numpy as np

from dwo_env.melnikov import critical_amplitude, log_critical_amplitude
from dwo_env.params import OscillatorParams

from .._mpl import subplots

DELTA = -2.0
Q_AD = (2.5, 3.0, 3.5, 4.0)
P_AD = (0.1, 0.5, 1.0, 2.0)
OMEGA_AD = np.linspace(0.01, 3.0, 500)
Q_E = (2.5, 3.5)
OMEGA_E = (0.5, 1.0, 1.5)
P_E = np.linspace(0.0, 2.0, 201)
Q_F = np.round(np.arange(2.05, 6.0 + 1e-9, 0.01), 10)
OMEGA_F = 1.0


def params(q: float, p: float, omega: float = 1.0) -> OscillatorParams:
    """The paper's family: alpha = 1 (so mu_c = mu_c/alpha), delta = -2, gamma = q."""
    return OscillatorParams(alpha=1.0, p=p, q=q, delta=DELTA, gamma=q, omega=omega)


def fig4ad_data() -> np.ndarray:
    """``mu_c/alpha`` on the Fig. 4a-d grid, shape ``(len(Q_AD), len(P_AD), len(OMEGA_AD))``."""
    return np.array([[critical_amplitude(params(q, p), OMEGA_AD) for p in P_AD] for q in Q_AD])


def ln_mu_vs_p(q: float, omega: float, ps=P_E) -> np.ndarray:
    """``ln(mu_c/alpha)`` at the exponents ``ps``."""
    return np.array([log_critical_amplitude(params(q, p, omega)) for p in ps])


def kappa_fit(q: float, omega: float = OMEGA_F, ps=P_E) -> tuple[float, float]:
    """Least-squares slope of ``ln(mu_c/alpha)`` vs p over ``ps`` and the max |residual|."""
    y = ln_mu_vs_p(q, omega, ps)
    slope, icpt = np.polyfit(ps, y, 1)
    return float(slope), float(np.max(np.abs(y - (slope * ps + icpt))))


def kappa_local(q: float, p, delta: float = DELTA, gamma: float | None = None):
    """Exact ``d ln(mu_c/alpha)/dp`` (omega-independent: I1 does not depend on p).

    ``ln I2 = p ln sqrt(-delta) + (p+1) ln A + ln nu + ln B((p+2)/2, (p+1) nu/2)`` gives
    ``1/2 ln(-delta) + ln A + psi(a)/2 + nu psi(b)/2 - (1+nu) psi(a+b)/2``,
    ``a = (p+2)/2``, ``b = (p+1) nu/2``: not constant in p, so ln(mu_c) is not exactly linear.
    """
    from scipy.special import digamma  # lazy: scipy loads on first use

    gamma = q if gamma is None else gamma
    nu = 2.0 / (q - 2.0)
    ln_a = math.log(-delta * q / (2.0 * gamma)) / (q - 2.0)
    p = np.asarray(p, dtype=float)
    a, b = 0.5 * (p + 2.0), 0.5 * (p + 1.0) * nu
    return 0.5 * math.log(-delta) + ln_a + 0.5 * digamma(a) + 0.5 * nu * digamma(b) - 0.5 * (1.0 + nu) * digamma(a + b)


def trial_minus(q):
    """The text's trial curve ``1/(q/1.3 - 1)``."""
    return 1.0 / (np.asarray(q) / 1.3 - 1.0)


def trial_plus(q):
    """The caption's trial curve ``1/(q/1.3 + 1)``."""
    return 1.0 / (np.asarray(q) / 1.3 + 1.0)


def compute() -> dict:
    """All numbers of Fig. 4 and the summary statistics."""
    ad = fig4ad_data()
    e = {(q, w): ln_mu_vs_p(q, w) for q in Q_E for w in OMEGA_E}
    fits = np.array([kappa_fit(q) for q in Q_F])
    kap, resid = fits[:, 0], fits[:, 1]
    loc = np.array([kappa_local(q, [0.0, 1.0, 2.0]) for q in Q_F])
    # omega-independence of kappa
    kw = np.array([[kappa_fit(q, w)[0] for w in (0.05, 0.5, 1.0, 1.5, 3.0)] for q in (2.2, 2.5, 3.5, 5.0)])
    # best one-parameter fit -kappa = 1/(q/c - 1)
    cs = np.linspace(1.0, 2.0, 10001)
    err = [np.sqrt(np.mean((1.0 / (Q_F / c - 1.0) + kap) ** 2)) for c in cs]
    c_best = float(cs[int(np.argmin(err))])
    return dict(ad=ad, e=e, kappa=kap, resid=resid, kappa_local=loc, kappa_omega=kw, c_best=c_best)


def summary(d: dict) -> str:
    kap = d["kappa"]
    lines = []
    lines.append("Fig. 4e/f (delta = -2, gamma = q, p in [0, 2]):")
    for q in (2.5, 3.0, 3.5, 4.0, 6.0):
        i = int(np.argmin(np.abs(Q_F - q)))
        k0, k1, k2 = d["kappa_local"][i]
        lines.append(
            f"  q={q:3.1f}: kappa_fit={kap[i]:+.4f}  d/dp at p=0,1,2: {k0:+.4f} {k1:+.4f} {k2:+.4f}  "
            f"max|ln residual|={d['resid'][i]:.4f}  trial 1/(q/1.3-1)={trial_minus(q):.4f}  1/(q/1.3+1)={trial_plus(q):.4f}"
        )
    spread = np.max(np.ptp(d["kappa_omega"], axis=1))
    lines.append(f"  kappa spread over omega in {{0.05, 0.5, 1, 1.5, 3}}: {spread:.2e} (exactly omega-independent)")
    for name, tr in (("1/(q/1.3 - 1)", trial_minus(Q_F)), ("1/(q/1.3 + 1)", trial_plus(Q_F))):
        ab = np.abs(tr + kap)
        rel = ab / np.abs(kap)
        lines.append(f"  -kappa vs {name}: max abs err {ab.max():.3f}, max rel err {rel.max():.1%}, rms rel {np.sqrt(np.mean(rel**2)):.1%}")
    c = d["c_best"]
    ab = np.abs(1.0 / (Q_F / c - 1.0) + kap)
    lines.append(f"  best c in -kappa = 1/(q/c - 1) on q in (2, 6]: c = {c:.4f}, max rel err {np.max(ab / np.abs(kap)):.1%}")
    lines.append(f"  max |ln residual| from straight lines over q in (2, 6]: {d['resid'].max():.4f}")
    return "\n".join(lines)


# ------------------------------------------------------------------ drawing
def _draw_ad(axes, ad):
    for ax, q, block in zip(axes, Q_AD, ad):
        for p, y in zip(P_AD, block):
            ax.semilogy(OMEGA_AD, y, label=f"p = {p:g}")
        ax.set_title(f"q = {q:g}")
        ax.set_xlabel(r"$\omega$")
        ax.set_ylabel(r"$\mu_c/\alpha$")
        ax.set_xlim(0, 3)
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=8)


def _draw_e(ax, e):
    styles = {0.5: "-", 1.0: "--", 1.5: ":"}
    colors = {2.5: "C0", 3.5: "C3"}
    for (q, w), y in e.items():
        ax.plot(P_E, y, styles[w], color=colors[q], label=rf"q={q:g}, $\omega$={w:g}")
        s, c = np.polyfit(P_E, y, 1)
        ax.plot(P_E, s * P_E + c, color="0.5", lw=0.6)
    ax.set_xlabel("p")
    ax.set_ylabel(r"$\ln(\mu_c/\alpha)$")
    ax.set_title(r"$\ln(\mu_c/\alpha)$ vs p (thin grey: least-squares lines)")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7, ncol=2)


def _draw_f(ax, d):
    ax.plot(Q_F, -d["kappa"], "k-", label=r"1: $-\kappa$ (LSQ slope, p in [0,2], $\omega$=1)")
    ax.plot(Q_F, -d["kappa_local"][:, 1], "k:", lw=0.8, label=r"$-d\ln\mu_c/dp$ at p = 1")
    ax.plot(Q_F, trial_minus(Q_F), "C1--", label="2: 1/(q/1.3 - 1) (text, closer)")
    ax.plot(Q_F, trial_plus(Q_F), "C2-.", lw=0.8, label="1/(q/1.3 + 1) (caption)")
    ax.set_xlabel("q")
    ax.set_ylabel(r"$-\kappa$")
    ax.set_xlim(2, 6)
    ax.set_ylim(0, 2.6)
    ax.set_title(r"slope $\kappa$ vs q (plotted: $-\kappa > 0$)")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7)


def plot(d: dict, out: pathlib.Path) -> list[pathlib.Path]:
    files = []
    fig, axs = subplots(3, 2, figsize=(11, 13))
    _draw_ad(axs[:2].ravel(), d["ad"])
    _draw_e(axs[2, 0], d["e"])
    _draw_f(axs[2, 1], d)
    for ax, tag in zip(axs.ravel(), "abcdef"):
        ax.text(0.02, 0.95, f"({tag})", transform=ax.transAxes, fontweight="bold", va="top")
    fig.suptitle(r"Fig. 4: Melnikov critical amplitude ($\delta=-2$, $\gamma=q$)")
    fig.tight_layout()
    files.append(out / "fig4.png")
    fig.savefig(files[-1], dpi=110)

    fig, axs = subplots(2, 2, figsize=(11, 8.5))
    _draw_ad(axs.ravel(), d["ad"])
    fig.tight_layout()
    files.append(out / "fig4_ad.png")
    fig.savefig(files[-1], dpi=110)
    for name, draw in (("fig4_e.png", lambda ax: _draw_e(ax, d["e"])), ("fig4_f.png", lambda ax: _draw_f(ax, d))):
        fig, ax = subplots(figsize=(6.5, 4.8))
        draw(ax)
        fig.tight_layout()
        files.append(out / name)
        fig.savefig(files[-1], dpi=110)
    return files


def save_csv(d: dict, out: pathlib.Path) -> list[pathlib.Path]:
    files = [out / "fig4_ad.csv", out / "fig4_e.csv", out / "fig4_f.csv"]
    qq, pp, ww = np.meshgrid(Q_AD, P_AD, OMEGA_AD, indexing="ij")
    np.savetxt(files[0], np.column_stack([qq.ravel(), pp.ravel(), ww.ravel(), d["ad"].ravel()]),
               delimiter=",", header="q,p,omega,mu_c_over_alpha", comments="", fmt="%.17g")
    rows = [(q, w, p, y) for (q, w), ys in d["e"].items() for p, y in zip(P_E, ys)]
    np.savetxt(files[1], np.array(rows), delimiter=",", header="q,omega,p,ln_mu_c_over_alpha", comments="", fmt="%.17g")
    np.savetxt(
        files[2],
        np.column_stack([Q_F, d["kappa"], d["resid"], d["kappa_local"], trial_minus(Q_F), trial_plus(Q_F)]),
        delimiter=",",
        header="q,kappa_lsq,max_abs_ln_residual,dlnmu_dp_p0,dlnmu_dp_p1,dlnmu_dp_p2,trial_1_over_q_1.3_minus_1,trial_1_over_q_1.3_plus_1",
        comments="",
        fmt="%.17g",
    )
    return files


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m analysis.figures.fig4", description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="figures", help="output directory (default: figures/)")
    args = ap.parse_args(argv)
    out = pathlib.Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    d = compute()
    files = save_csv(d, out) + plot(d, out)
    print(summary(d))
    for f in files:
        print("wrote", f)
    return 0


if __name__ == "__main__":
    sys.exit(main())
