"""Comparison plots for evaluations: phase portraits with Poincare sections, x(t) and u(t)."""

from __future__ import annotations


def plot_comparison(results, path, periods_shown: float = 30.0):
    """One column per policy: phase portrait + stroboscopic points (top), x(t) and u(t) below.

    Uses the first recorded trajectory of each result (``EvalResult.traces``).
    """
    from analysis._mpl import subplots
    import numpy as np

    n = len(results)
    fig, axes = subplots(3, n, figsize=(3.6 * n, 8.5), squeeze=False)
    for j, r in enumerate(results):
        tr = r.traces
        t, x, v, u = tr["t"][:, 0], tr["x"][:, 0], tr["v"][:, 0], tr["u"][:, 0]
        dt = t[1] - t[0]
        cps = int(round(1.0 / (dt / (t[-1] / r.periods)))) if r.periods else 20
        late = t > 0.2 * t[-1]
        ax = axes[0, j]
        ax.plot(x[late], v[late], lw=0.2, color="0.6")
        ax.plot(x[late][::cps], v[late][::cps], ".", ms=2, color="C3")
        ax.set(title=r.name, xlabel="x", ylabel="v")
        shown = t < periods_shown * (t[-1] / r.periods)
        axes[1, j].plot(t[shown], x[shown], lw=0.8)
        axes[1, j].set(xlabel="t", ylabel="x")
        axes[2, j].plot(t[shown], u[shown], lw=0.8, color="C2")
        rms = float(np.sqrt(np.mean(u ** 2)))
        axes[2, j].set(xlabel="t", ylabel="u", title=f"RMS |u| = {rms:.4f} (whole horizon)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    return path
