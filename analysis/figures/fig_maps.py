"""Parameter-plane chaos maps: lambda_1 and the 0-1 test over (mu, omega) and over (p, q).

* ``fig_maps_mu_omega.png``: the paper's case (alpha = 0.1, p = 0.5, q = gamma = 2.5,
  delta = -2) on mu in [0, 0.5] x omega in [0.4, 2.0]: (a) lambda_1, (b) K of the 0-1 test on the
  stroboscopic x(kT), both with the Melnikov curve mu_c(omega) over them (chaos needs
  mu > mu_c to first order: the homoclinic tangle).
* ``fig_maps_p_q.png``: p in [0.1, 2] x q in [2.1, 4] with gamma = q (the paper's family) at
  mu = 0.24, omega = 1.1: (a) lambda_1, (b) K, with the Melnikov contour mu = mu_c(p, q) and the
  paper's point (p, q) = (0.5, 2.5) marked.

Every point starts from (x0, v0) = (0.45, 0.1) at t0 = 0; RK4 with 200 steps per period; 100
transient + 300 averaged periods (``--quick``: 50 + 100). Resolutions: 120 x 120 (mu, omega)
and 64 x 64 (p, q) (``--quick``: 30 x 30 and 16 x 16). The (p, q) map is the slow one: with p
and q varying from point to point every power is a ``pow`` call (about 10x the sqrt/integer
fast paths), so the (p, q) map takes several times the (mu, omega) one; ``--quick`` runs coarse
grids (the script prints its timings). The data are saved beside the PNGs as netCDF
(``fig_maps_mu_omega.nc``, ``fig_maps_p_q.nc``: every measure on the grid, settings in the attrs).

    python -m analysis.figures.fig_maps --out figures [--quick] [--scheduler tcp://host:8786]
    python -m analysis.figures.fig_maps --out figures --replot      # redraw from the .nc files
"""

from __future__ import annotations

import argparse
import pathlib
import time

import numpy as np

from analysis.map_plot import plot_map
from analysis.map_store import cf_labelled
from analysis.sweep import chaos_map
from dwo_env.params import OscillatorParams

from .._mpl import subplots

PARAMS = OscillatorParams(alpha=0.1, p=0.5, q=2.5, delta=-2.0, gamma=2.5, mu=0.24, omega=1.1)
MEASURES = ("lyapunov", "zero_one", "melnikov_ratio", "well_occupancy", "x_min", "x_max")
FULL = dict(n_mu_omega=120, n_p_q=64, transient=100, periods=300)
QUICK = dict(n_mu_omega=30, n_p_q=16, transient=50, periods=100)
LAM_CHAOS = 0.01   # lambda_1 above this counts as chaotic in the printed summary


def compute(settings: dict, client=None, progress: bool = True):
    """The two maps as xarray Datasets ``(mu_omega, p_q)``, with their wall times."""
    n1, n2 = settings["n_mu_omega"], settings["n_p_q"]
    kw = dict(transient_periods=settings["transient"], periods=settings["periods"],
              steps_per_period=200, x0=0.45, v0=0.1, client=client, progress=progress)
    t = time.perf_counter()
    a = chaos_map(PARAMS, {"mu": np.linspace(0.0, 0.5, n1), "omega": np.linspace(0.4, 2.0, n1)},
                  MEASURES, **kw)
    ta = time.perf_counter() - t
    t = time.perf_counter()
    b = chaos_map(PARAMS, {"p": np.linspace(0.1, 2.0, n2), "q": np.linspace(2.1, 4.0, n2)},
                  MEASURES, gamma_equals_q=True, **kw)
    tb = time.perf_counter() - t
    return a, b, ta, tb


def summary(ds, name: str) -> str:
    lam = ds.lyapunov.values
    r = ds.melnikov_ratio.values
    K = ds.zero_one.values
    chaos = lam > LAM_CHAOS
    above = r > 1
    lines = [f"{name}: {lam.size} points, lambda_1 in [{np.nanmin(lam):.3f}, {np.nanmax(lam):.3f}]"]
    lines.append(f"  lambda_1 > {LAM_CHAOS}: {chaos.mean():.1%} of all points; "
                 f"{chaos[above].mean() if above.any() else np.nan:.1%} of those with mu > mu_c, "
                 f"{chaos[~above].mean() if (~above).any() else np.nan:.1%} of those with mu < mu_c")
    agree = np.mean((K > 0.5) == chaos)
    lines.append(f"  0-1 test K > 0.5 agrees with lambda_1 > {LAM_CHAOS} at {agree:.1%} of the points")
    nan = int(np.isnan(lam).sum())
    if nan:
        lines.append(f"  {nan} points escaped (NaN)")
    return "\n".join(lines)


def plot(a, b, out: pathlib.Path) -> list[pathlib.Path]:
    files = []
    fig, axs = subplots(1, 2, figsize=(12.5, 5))
    # colours saturate below -0.5: the strongly contracting points at mu ~ 0 (finite-time
    # convergence to rest, p < 1) would otherwise squeeze the scale
    plot_map(a, "lyapunov", ax=axs[0], vmin=max(-0.5, float(a.lyapunov.min())))
    axs[0].set_title(r"(a) $\lambda_1$ (per unit time; blue saturates at -0.5)")
    plot_map(a, "zero_one", ax=axs[1], vmin=0, vmax=1)
    axs[1].set_title("(b) 0-1 test K on x(kT)")
    for ax in axs:
        ax.plot([1.1], [0.24], "k*", ms=9, mfc="w", label="paper's case")
        ax.legend(fontsize=8, loc="upper left")
    fig.suptitle(rf"$\alpha=0.1$, $p=0.5$, $q=\gamma=2.5$, $\delta=-2$, $(x_0,v_0)=(0.45,0.1)$; "
                 rf"{a.attrs['transient_periods']} + {a.attrs['periods']} periods, "
                 rf"{a.sizes['mu']}x{a.sizes['omega']} points", fontsize=10)
    fig.tight_layout()
    f = out / "fig_maps_mu_omega.png"
    fig.savefig(f, dpi=130)
    files.append(f)

    fig, axs = subplots(1, 2, figsize=(12.5, 5))
    plot_map(b, "lyapunov", ax=axs[0])
    axs[0].set_title(r"(a) $\lambda_1$ (per unit time)")
    plot_map(b, "zero_one", ax=axs[1], vmin=0, vmax=1)
    axs[1].set_title("(b) 0-1 test K on x(kT)")
    for ax in axs:
        # plot_map puts the second dim (q) horizontal and p vertical
        ax.plot([2.5], [0.5], "k*", ms=9, mfc="w", label="paper's case")
        ax.legend(fontsize=8, loc="upper right")
    fig.suptitle(rf"$\mu=0.24$, $\omega=1.1$, $\alpha=0.1$, $\delta=-2$, $\gamma=q$; "
                 rf"{b.attrs['transient_periods']} + {b.attrs['periods']} periods, "
                 rf"{b.sizes['p']}x{b.sizes['q']} points; black: Melnikov $\mu=\mu_c(p,q)$",
                 fontsize=10)
    fig.tight_layout()
    f = out / "fig_maps_p_q.png"
    fig.savefig(f, dpi=130)
    files.append(f)
    return files


def save(ds, path: pathlib.Path) -> pathlib.Path:
    """Write the map as netCDF with its CF attributes (long_name, units, Conventions)."""
    out = cf_labelled(ds)
    out.assign(done=out.done.astype("i1")).to_netcdf(path)
    return path


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", default="figures")
    ap.add_argument("--quick", action="store_true", help="coarse grids, short horizon")
    ap.add_argument("--scheduler", default=None, help="Dask scheduler address (default: here)")
    ap.add_argument("--no-progress", action="store_true")
    ap.add_argument("--replot", action="store_true", help="redraw from the saved .nc files in --out")
    args = ap.parse_args(argv)
    out = pathlib.Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    if args.replot:
        import xarray as xr  # lazy: an optional extra, needed only here

        a = xr.load_dataset(out / "fig_maps_mu_omega.nc")
        b = xr.load_dataset(out / "fig_maps_p_q.nc")
        files = []
    else:
        settings = QUICK if args.quick else FULL
        a, b, ta, tb = compute(settings, client=args.scheduler, progress=not args.no_progress)
        print(f"(mu, omega) map: {a.sizes['mu']}x{a.sizes['omega']} in {ta:.1f} s; "
              f"(p, q) map: {b.sizes['p']}x{b.sizes['q']} in {tb:.1f} s")
        files = [save(a, out / "fig_maps_mu_omega.nc"), save(b, out / "fig_maps_p_q.nc")]
    print(summary(a, "(mu, omega)"))
    print(summary(b, "(p, q)"))
    files = plot(a, b, out) + files
    for f in files:
        print(f"wrote {f}")


if __name__ == "__main__":
    main()
