"""Catalogue of the periodic orbits of the stroboscopic map at the paper's chaotic case.

mu = 0.24 (alpha = 0.1, p = 0.5, q = gamma = 2.5, delta = -2, omega = 1.1), section omega*t = 0
(mod 2*pi), the env's RK4 grid (200 steps per period). Periods 1 to 6 by
[`analysis.periodic_orbits.find_periodic_orbits`][analysis.periodic_orbits.find_periodic_orbits], drawn over the attractor's Poincare
section; the continuous period-1 and period-2 orbits in the phase plane.

Writes ``fig_orbits.png`` and ``fig_orbits.csv`` (period, kind, wells, points, multipliers,
partner) into ``--out``.

    python -m analysis.figures.fig_orbits --out figures/ [--max-period 6]
"""

from __future__ import annotations

import argparse
import csv
import pathlib


from analysis.periodic_orbits import find_periodic_orbits
from analysis.poincare import poincare_section
from dwo_env.params import OscillatorParams

PARAMS = OscillatorParams(mu=0.24)


def catalogue(max_period: int = 6, params: OscillatorParams = PARAMS, **kw):
    """The orbits (list of PeriodicOrbit) of periods 1..max_period."""
    return find_periodic_orbits(params, max_period, **kw)


def write_table(orbits, path):
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["index", "period", "kind", "wells", "partner", "x0", "v0", "m1_re", "m1_im",
                    "m2_re", "m2_im", "abs_m1", "points"])
        for i, o in enumerate(orbits):
            m1, m2 = o.multipliers
            w.writerow([i, o.period, o.kind, o.wells, o.partner, f"{o.points[0, 0]:.10f}",
                        f"{o.points[0, 1]:.10f}", f"{m1.real:.6g}", f"{m1.imag:.6g}", f"{m2.real:.6g}",
                        f"{m2.imag:.6g}", f"{abs(m1):.6g}",
                        " ".join(f"({x:.6f},{v:.6f})" for x, v in o.points)])


def _label(i, o) -> str:
    """A catalogue entry's legend label: index (as in fig_orbits.csv), period, kind, wells, |m1|."""
    wells = {"left": "left well", "right": "right well", "cross": "both wells"}.get(o.wells, o.wells)
    return f"#{i} P{o.period} {o.kind}, {wells}, |m1| = {abs(o.multipliers[0]):.3g}"


def plot(orbits, section, path):
    """Left: the section with every orbit's points (one legend entry per period and stability,
    with counts; the period-1 points numbered as in the CSV). Right: the period-1 and period-2
    orbits in the phase plane, one colour per orbit, labelled by index, kind and wells. Both
    legends sit below their axes, so no orbit is hidden."""
    # lazy: plotting only (no matplotlib at import)
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure  # lazy: plotting only (no matplotlib at import)
    from matplotlib.lines import Line2D  # lazy: plotting only (no matplotlib at import)

    fig = Figure(figsize=(14, 8.2))
    FigureCanvasAgg(fig)
    ax, ax2 = fig.subplots(1, 2)
    ax.plot(section[0], section[1], ",", color="0.6", alpha=0.6)
    cmap = {1: "C3", 2: "C0", 3: "C2", 4: "C1", 5: "C4", 6: "C5"}
    for o in sorted(orbits, key=lambda o: -o.period):  # period 1 drawn last, on top
        ms = 12 if o.stable else (9 if o.period == 1 else 5)
        ax.plot(o.points[:, 0], o.points[:, 1], "o" if not o.stable else "*", ms=ms,
                mew=1.5 if o.period == 1 else 1, mfc="none" if not o.stable else cmap.get(o.period, "k"),
                mec=cmap.get(o.period, "k"))
    for i, o in enumerate(orbits):
        if o.period == 1:
            ax.annotate(f"#{i}", o.points[0], textcoords="offset points", xytext=(7, 7), fontsize=9,
                        color=cmap[1], fontweight="bold",
                        bbox=dict(boxstyle="round,pad=0.15", fc="white", ec="none", alpha=0.85))
    handles = []
    for k in sorted({o.period for o in orbits}):
        for stable in (True, False):
            count = sum(o.period == k and o.stable == stable for o in orbits)
            if count:
                handles.append(Line2D([], [], ls="none", marker="*" if stable else "o",
                                      ms=10 if stable else 7, mfc=cmap.get(k, "k") if stable else "none",
                                      mec=cmap.get(k, "k"),
                                      label=f"period {k}, {'stable' if stable else 'unstable'} ({count})"))
    ax.legend(handles=handles, fontsize=8, loc="upper center", bbox_to_anchor=(0.5, -0.09), ncol=3,
              title="orbits (count); period-1 points numbered as in fig_orbits.csv", title_fontsize=8)
    ax.margins(0.08)  # room for the numbers of the outermost points
    ax.set_xlabel("x")
    ax.set_ylabel("v")
    ax.set_title(f"Stroboscopic section at mu = {PARAMS.mu}: attractor (grey) and periodic orbits\n"
                 "(open: unstable, star: stable)")
    low = [(i, o) for i, o in enumerate(orbits) if o.period <= 2]
    for c, (i, o) in enumerate(low):
        t, x, v = o.trajectory()
        col = f"C{c % 10}"
        ax2.plot(x, v, lw=1.6 if o.period == 1 else 0.9, color=col, ls="--" if o.stable else "-",
                 label=_label(i, o))
        ax2.plot(o.points[:, 0], o.points[:, 1], "o", ms=5, color=col, mec="k", mew=0.6)
    ax2.set_xlabel("x")
    ax2.set_ylabel("v")
    ax2.set_title("period-1 (thick) and period-2 (thin) orbits in the phase plane\n"
                  "(dashed: stable; dots: the section points)")
    ax2.legend(fontsize=7.5, loc="upper center", bbox_to_anchor=(0.5, -0.09), ncol=2)
    fig.tight_layout()
    fig.savefig(path, dpi=110)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", default="figures", help="output folder (default: figures)")
    ap.add_argument("--max-period", type=int, default=6, help="largest period searched (default: 6)")
    args = ap.parse_args(argv)
    out = pathlib.Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    orbits = catalogue(args.max_period)
    write_table(orbits, out / "fig_orbits.csv")
    section = poincare_section(PARAMS, 0.45, 0.1, 300, 20000)
    plot(orbits, section, out / "fig_orbits.png")
    counts = {k: sum(o.period == k for o in orbits) for k in range(1, args.max_period + 1)}
    print(f"orbits per period: {counts}")
    for o in orbits:
        if o.period <= 2:
            print(o)
    print(f"wrote {out / 'fig_orbits.png'}, {out / 'fig_orbits.csv'}")


if __name__ == "__main__":
    main()
