"""Matplotlib figures for library code without pyplot: a `Figure` on
its own Agg canvas never switches (or needs) the pyplot backend, so calling a plotting function
from a notebook leaves its backend alone."""

from __future__ import annotations


def subplots(*args, figsize=None, dpi=None, **kwargs):
    """``(fig, axes)`` as ``plt.subplots`` but on a pyplot-free Agg-backed Figure."""
    # lazy: plotting only (no matplotlib at import)
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure  # lazy: plotting only (no matplotlib at import)

    fig = Figure(figsize=figsize, dpi=dpi)
    FigureCanvasAgg(fig)
    return fig, fig.subplots(*args, **kwargs)


def axes(ax=None, figsize=(6.0, 4.5)):
    """``ax``, or the axes of a new pyplot-free figure when ``ax`` is None."""
    if ax is not None:
        return ax
    return subplots(figsize=figsize)[1]
