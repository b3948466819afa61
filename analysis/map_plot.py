"""Plot a chaos map (a Dataset of [`analysis.sweep.chaos_map`][analysis.sweep.chaos_map] or [`load_map`][analysis.map_store.load_map]).

    ax = plot_map(ds, "lyapunov")      # 2-D: an image with the Melnikov curve mu_c(omega) over it

matplotlib is imported when a plot is drawn; the backend is left as it is.
"""

from __future__ import annotations

import numpy as np

from dwo_env.melnikov import critical_amplitude

from .map_store import params_of

__all__ = ["plot_map"]


def plot_map(ds, measure: str, ax=None, *, melnikov: bool = True, cmap=None, vmin=None,
             vmax=None, colorbar: bool = True):
    """Draw ``ds[measure]`` (a 2-D map as an image, a 1-D map as a line); returns the axes.

    2-D: the second dim is horizontal, the first vertical, except that mu is always vertical
    when the other axis is omega (the paper's mu-omega plane). With ``melnikov=True`` the
    Melnikov curve is drawn over the map: ``mu_c(omega)`` (``critical_amplitude`` at the fixed
    params) when the axes are (mu, omega) in either order; otherwise the contour
    ``melnikov_ratio = 1`` when that measure is in ``ds``. lambda_1 uses a diverging map centred
    at 0.
    """
    import matplotlib.pyplot as plt  # lazy: plotting only (no matplotlib at import)
    from matplotlib.colors import TwoSlopeNorm  # lazy: plotting only (no matplotlib at import)

    if measure not in ds.data_vars or measure == "done":
        raise ValueError(f"measure {measure!r} is not in the dataset: allowed "
                         f"{[m for m in ds.data_vars if m != 'done']}")
    if ax is None:
        _, ax = plt.subplots(figsize=(6, 4.5))
    da = ds[measure]
    dims = list(da.dims)
    labels = {"mu": r"$\mu$", "omega": r"$\omega$", "alpha": r"$\alpha$", "p": r"$p$",
              "q": r"$q$", "delta": r"$\delta$", "gamma": r"$\gamma$"}
    title = {"lyapunov": r"$\lambda_1$", "zero_one": "0-1 test K", "well_occupancy":
             "well occupancy (x>0)", "melnikov_ratio": r"$\mu/\mu_c$"}.get(measure, measure)
    if len(dims) == 1:
        d = dims[0]
        ax.plot(ds[d].values, da.values, ".-", ms=3, lw=0.8)
        ax.set_xlabel(labels.get(d, d))
        ax.set_ylabel(title)
        if measure == "lyapunov":
            ax.axhline(0.0, color="0.4", lw=0.8)
        if melnikov and d == "mu":
            w = float(ds["omega"]) if "omega" in ds.coords and ds["omega"].ndim == 0 else None
            muc = _mu_c_curve(ds, w)
            if muc is not None:
                ax.axvline(float(muc), color="k", ls="--", lw=1.0, label=r"$\mu_c$")
                ax.legend(fontsize=8)
        return ax
    ydim, xdim = dims
    if set(dims) == {"mu", "omega"}:
        ydim, xdim = "mu", "omega"
    z = da.transpose(ydim, xdim).values
    xs, ys = ds[xdim].values, ds[ydim].values
    norm = None
    if measure == "lyapunov":
        fin = z[np.isfinite(z)]
        lo = float(np.min(fin)) if vmin is None and fin.size else (vmin if vmin is not None else -1.0)
        hi = float(np.max(fin)) if vmax is None and fin.size else (vmax if vmax is not None else 1.0)
        lo, hi = min(lo, -1e-6), max(hi, 1e-6)
        norm = TwoSlopeNorm(vcenter=0.0, vmin=lo, vmax=hi)
        cmap = cmap or "RdBu_r"
        kw = {"norm": norm}
    else:
        kw = {"vmin": vmin, "vmax": vmax}
        cmap = cmap or "viridis"
    im = ax.pcolormesh(xs, ys, z, shading="nearest", cmap=cmap, rasterized=True, **kw)
    if colorbar:
        ax.figure.colorbar(im, ax=ax, label=title)
    if melnikov:
        if xdim == "omega" and ydim == "mu":
            w = np.linspace(float(xs.min()), float(xs.max()), 400)
            muc = _mu_c_curve(ds, w)
            if muc is not None:
                ax.plot(w, muc, "k-", lw=1.6, label=r"Melnikov $\mu_c(\omega)$")
                ax.set_ylim(float(ys.min()), float(ys.max()))
                ax.legend(fontsize=8, loc="upper left")
        elif "melnikov_ratio" in ds.data_vars:
            r = ds["melnikov_ratio"].transpose(ydim, xdim).values
            if np.any(np.isfinite(r)) and np.nanmin(r) < 1 < np.nanmax(r):
                ax.contour(xs, ys, r, levels=[1.0], colors="k", linewidths=1.6)
                ax.contourf(xs, ys, np.where(np.isfinite(r), r, 0.0), levels=[-np.inf, 1.0],
                            colors="none", hatches=["//"])
                ax.plot([], [], "k-", lw=1.6, label=r"Melnikov $\mu=\mu_c$ (hatched: $\mu<\mu_c$)")
                ax.legend(fontsize=8, loc="upper left")
    ax.set_xlabel(labels.get(xdim, xdim))
    ax.set_ylabel(labels.get(ydim, ydim))
    ax.set_title(title)
    return ax


def _mu_c_curve(ds, omega):
    try:
        return critical_amplitude(params_of(ds), omega=omega)
    except ValueError:
        return None
