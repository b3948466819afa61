"""Comparison plots for evaluations: phase portraits with Poincare sections, x(t) and u(t)."""

from __future__ import annotations

import textwrap

import numpy as np

from analysis._mpl import subplots
from dwo_env.dynamics import physics_record, rk4_step
from dwo_env.settings import make_settings

__all__ = ["plot_comparison", "fine_trajectory"]

#: RK4 substeps drawn per control step when the env arguments give none (the env's default).
_SUBSTEPS = 10


def fine_trajectory(t, x, v, u, settings, lo: int = 0, hi: int | None = None):
    """The trajectory between recorded control steps, at the env's own RK4 step.

    Re-integrates each control interval ``k -> k + 1`` (``lo <= k < hi``) from the recorded state
    ``(x[k], v[k])`` with the force ``u[k + 1]`` held over it (the record's convention: ``u[k]``
    is the force applied during the step that ends at row ``k``), in ``settings.substeps`` RK4
    steps of ``settings.h``, as the env does: the drawn curve is the integrated trajectory,
    ``control_steps_per_period * substeps`` points per forcing period (200 by default), not
    straight lines between the control steps.

    Returns
    -------
    t, x, v : ndarray
        ``(hi - lo) * substeps + 1`` samples from row ``lo`` to row ``hi``.
    """
    hi = len(t) - 1 if hi is None else hi
    phys = physics_record(settings.params)
    m, h = settings.substeps, settings.h
    n = (hi - lo) * m
    ts, xs, vs = np.empty(n + 1), np.empty(n + 1), np.empty(n + 1)
    ts[0], xs[0], vs[0] = t[lo], x[lo], v[lo]
    j = 0
    for k in range(lo, hi):
        xk, vk, tk, uk = float(x[k]), float(v[k]), float(t[k]), float(u[k + 1])
        for i in range(m):
            xk, vk = rk4_step(tk + i * h, xk, vk, uk, h, phys)
            j += 1
            ts[j], xs[j], vs[j] = tk + (i + 1) * h, xk, vk
    return ts, xs, vs


def plot_comparison(results, path, periods_shown: float = 30.0):
    """One column per policy: phase portrait + stroboscopic points (top), x(t) and u(t) below.

    Uses the first recorded trajectory of each result (``EvalResult.traces``, the start of env 0,
    seeded ``seed``). The rows cover different windows, each named in its title: the portrait
    the evaluation's measured window (periods ``transient`` to the horizon: where lambda1 and K
    are measured), x(t) and u(t) the first ``periods_shown`` periods, with the capture time of
    that start marked when it falls inside. The figure's title gives the task, the physical
    parameters and the start. Curves are drawn at the env's RK4 step ([`fine_trajectory`][agents.plots.fine_trajectory]).
    """
    n = len(results)
    fig, axes = subplots(3, n, figsize=(3.8 * n, 9.0), squeeze=False)
    titles = []
    for j, r in enumerate(results):
        tr = r.traces
        t, x, v, u = tr["t"][:, 0], tr["x"][:, 0], tr["v"][:, 0], tr["u"][:, 0]
        st = make_settings(**{**r.env_kwargs, "task": r.task}) if r.env_kwargs else \
            make_settings(task=r.task)
        T = st.params.period
        cps = st.control_steps_per_period
        n_rows = len(t) - 1
        # portrait: the measured window (after the transient), at the RK4 step
        lo = min(int(r.transient) * cps, n_rows - 1)
        ft, fx, fv = fine_trajectory(t, x, v, u, st, lo, n_rows)
        ax = axes[0, j]
        ax.plot(fx, fv, lw=0.25, color="0.55")
        strobe = slice(lo, None, cps)
        ax.plot(x[strobe], v[strobe], ".", ms=2.5, color="C3")
        ax.set(xlabel="x", ylabel="v",
               title=f"{r.name}\nphase portrait, periods {r.transient}-{r.periods:g}\n"
                     "(red: x, v at t = kT)")
        # time series: the first periods_shown periods
        hi = min(int(round(periods_shown * cps)), n_rows)
        st_t, st_x, _ = fine_trajectory(t, x, v, u, st, 0, hi)
        axes[1, j].plot(st_t / T, st_x, lw=0.7)
        axes[1, j].set(xlabel="t / T (forcing periods)", ylabel="x",
                       title=f"x(t), periods 0-{hi / cps:g}\n(not captured)")
        cap = np.asarray(r.per_ic.get("capture_time", [np.inf]))[0] if r.per_ic else np.inf
        if np.isfinite(cap):
            for row in (1, 2):
                if cap <= hi / cps:
                    axes[row, j].axvline(cap, color="k", ls=":", lw=0.8)
            axes[1, j].set_title(f"x(t), periods 0-{hi / cps:g}\n(captured at period {cap:g}"
                                 + (": dotted)" if cap <= hi / cps else ")"))
        # u is held over each control step: a step plot of the recorded forces
        axes[2, j].step(t[:hi + 1] / T, u[:hi + 1], where="pre", lw=0.7, color="C2")
        rms = float(np.sqrt(np.mean(u[1:] ** 2)))
        axes[2, j].set(xlabel="t / T (forcing periods)", ylabel="u",
                       title=f"u(t), periods 0-{hi / cps:g}\n(RMS |u| = {rms:.4f} over all "
                             f"{r.periods:g} periods)")
        P = st.params
        titles.append((r.name, {**{f: getattr(P, f) for f in ("mu", "omega", "alpha", "p", "q", "delta",
                                                               "gamma")},
                                "u_max": st.u_max, "x0": round(float(x[0]), 4), "v0": round(float(v[0]), 4),
                                "seed": r.seed}))
    first = titles[0][1]
    head = ", ".join(f"{k} = {v:g}" for k, v in first.items() if k not in ("x0", "v0", "seed"))
    notes = []
    for name, vals in titles[1:]:
        diff = {k: v for k, v in vals.items() if v != first[k]}
        if diff:
            notes.append(f"{name}: " + ", ".join(f"{k} = {v:g}" for k, v in diff.items()))

    title = (f"{results[0].task}: {head}; start x0 = {first['x0']:.4f}, v0 = {first['v0']:.4f} "
             f"(env 0 of seed {first['seed']})")
    width = max(60, int(14 * 3.8 * n))  # ~14 characters per inch at this font size
    lines = textwrap.wrap(title, width) + (textwrap.wrap("except " + "; ".join(notes), width) if notes else [])
    fig.suptitle("\n".join(lines), fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    return path
