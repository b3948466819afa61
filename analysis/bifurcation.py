"""Parameter sweeps: bifurcation diagrams and lambda_1 versus one OscillatorParams field.

Every value of the swept field is one lane of a batched SIMD numba kernel (lanes = parameter
values, all sharing the forcing time; the forcing phase is computed once per RK4 stage for all
lanes unless ``omega`` itself is swept), and every lane restarts from the same initial condition
``(x0, v0)`` at t0 = 0, as in the paper (Litak, Borowiec, Syta: "we started calculations from the
same initial conditions (x0, v0) = (0.45, 0.1) for any new examined value of mu"). The periods
are run in chunks so a tqdm progress bar can follow sweeps that take more than a few seconds;
no Python runs per step.

Only the named field changes; in particular sweeping ``q`` keeps ``gamma`` fixed (the paper's
``gamma = q`` is a choice of the params you pass, not a rule). Sweeping ``p`` or ``q`` over
values that are not all equal uses the general power (``pow``) path, which is slower than the
specialised sqrt/integer powers.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from dwo_env.defaults import STEPS_PER_PERIOD
from dwo_env.params import FIELDS, OscillatorParams, check_params

from ._checks import (check_d0, check_samples, check_schedule, check_stability, check_states,
                      section_offset)
from ._drivers import run_open, warn_non_finite
from ._mpl import axes
from ._results import lane_params
from .lyapunov import warn_collapsed

__all__ = ["bifurcation_diagram", "lyapunov_sweep", "BifurcationDiagram"]


@dataclasses.dataclass
class BifurcationDiagram:
    """Stroboscopic samples and attractor size along a parameter sweep.

    Attributes
    ----------
    name : str
        The swept OscillatorParams field.
    values : ndarray (L,)
        Its values.
    x, v : ndarray (periods, L)
        The Poincare (stroboscopic) section ``t = phase/omega + kT`` for the ``periods`` periods
        after the transient, one column per value.
    x_min, x_max : ndarray (L,)
        Extremes of x over the averaging window (every RK4 step), the attractor's size.
    lam : ndarray (L,) or None
        lambda_1 per value when computed (``lyapunov=True``).
    lam_stderr : ndarray (L,) or None
        Its batch-means standard error (10 blocks of the averaging window).
    phase : float
        Section phase (radians of omega*t).
    """

    name: str
    values: np.ndarray
    x: np.ndarray
    v: np.ndarray
    x_min: np.ndarray
    x_max: np.ndarray
    lam: np.ndarray | None
    lam_stderr: np.ndarray | None
    phase: float

    def points(self, last: int | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Flattened ``(value, x)`` pairs of the last ``last`` samples of each value (a scatter)."""
        xs = self.x if last is None else self.x[-int(last):]
        return np.broadcast_to(self.values, xs.shape).ravel(), xs.ravel()

    def plot(self, ax=None, *, last: int | None = None, envelope: bool = True, **kwargs):
        """Draw the diagram: the section's x against the swept value (the paper's Fig. 5b).

        Parameters
        ----------
        ax : matplotlib Axes, optional
            Where to draw; by default a new figure that does not involve pyplot (so a
            notebook's backend is left alone: show it with ``ax.figure`` or save it with
            ``ax.figure.savefig``).
        last : int, optional
            Only the last ``last`` samples of each value (as [`points`][analysis.bifurcation.BifurcationDiagram.points]).
        envelope : bool
            Also draw ``x_min`` and ``x_max`` (the attractor's size) as lines.
        **kwargs
            Passed to ``ax.plot`` for the points (default black pixels, ``","``).

        Returns
        -------
        matplotlib.axes.Axes
        """
        ax = axes(ax)
        m, x = self.points(last)
        style = {"marker": ",", "linestyle": "none", "color": "k", "alpha": 0.6, **kwargs}
        ax.plot(m, x, **style)
        if envelope:
            ax.plot(self.values, self.x_max, "-", color="C3", lw=1.0, label="x_max")
            ax.plot(self.values, self.x_min, "-", color="C2", lw=1.0, label="x_min")
            ax.legend(fontsize=8, loc="upper left")
        ax.set_xlabel(self.name)
        ax.set_ylabel(f"x (section, omega*t = {self.phase:.3g} mod 2*pi)")
        if len(self.values) > 1:
            ax.set_xlim(float(np.min(self.values)), float(np.max(self.values)))
        return ax


def _sweep(params, name, values, x0, v0, transient_periods, periods, steps_per_period, *, phase,
           lyapunov, strobe, d0, renorm_every, progress, parallel, desc):
    check_params(params, desc.split()[0])
    if not isinstance(name, str):
        raise TypeError(f"name={name!r} must be the name of the swept OscillatorParams field "
                        f"(a string): allowed {FIELDS}")
    if name not in FIELDS:
        raise ValueError(f"name={name!r} is not an OscillatorParams field: allowed {FIELDS}")
    tr, n, spp, R = check_schedule(transient_periods, periods, steps_per_period, renorm_every)
    lp = lane_params(params, name=name, values=values)
    if np.ndim(x0) != 0 or np.ndim(v0) != 0:
        raise ValueError("x0 and v0 must be scalars: every value restarts from the same (x0, v0)")
    xa, va, _ = check_states(x0, v0)
    if strobe:
        check_samples(n * lp.n, "the diagram", f"periods={n}, {lp.n} values")
    if lyapunov:
        check_samples(-(-n * spp // R) * lp.n, "the renormalisation history",
                      f"periods={n}, steps_per_period={spp}, renorm_every={R}, {lp.n} values")
    for val in np.unique(getattr(lp, name)):  # the RK4 step must resolve every lane's well
        Pv = params.replace(**{name: float(val)})
        check_stability(Pv, spp, xa, va)
    xa = np.full(lp.n, xa[0])
    va = np.full(lp.n, va[0])
    nsec, frac = section_offset(phase, spp)
    d0 = check_d0(d0, 1e-8)
    run = run_open(lp, xa, va, transient=tr, periods=n, spp=spp, lyap=lyapunov, d0=d0, R=R,
                     n_strobe=n if strobe else 0, nsec=nsec, frac=frac, progress=progress,
                     parallel=parallel, desc=desc)
    warn_non_finite(run.x + run.v, f"lanes of the {name} sweep")
    if lyapunov:
        warn_collapsed(run.lam, desc)
    return lp, run


def bifurcation_diagram(params: OscillatorParams, name: str, values, *, x0: float, v0: float,
                        transient_periods: int, periods: int, steps_per_period: int = STEPS_PER_PERIOD,
                        phase: float = 0.0, lyapunov: bool = False, d0: float = 1e-8,
                        renorm_every: int | None = None, progress: bool | None = None,
                        parallel: bool | None = None) -> BifurcationDiagram:
    """Bifurcation diagram: the stroboscopic section and x_min/x_max for each value of ``name``.

    Parameters
    ----------
    params : OscillatorParams
        The other constants.
    name : str
        Field to sweep: one of alpha, p, q, delta, gamma, mu, omega.
    values : array_like (L,)
        Its values (each validated like the field).
    x0, v0 : float
        Initial condition at t0 = 0, the same for every value.
    transient_periods, periods : int
        Forcing periods discarded (>= 0) and sampled (>= 1).
    steps_per_period : int
        RK4 steps per forcing period (default 200).
    phase : float
        Section phase in [0, 2*pi): samples at ``t = phase/omega + kT``.
    lyapunov : bool
        Also compute lambda_1 per value in the same pass (two trajectories per lane).
    d0, renorm_every
        As [`analysis.lyapunov.max_lyapunov`][analysis.lyapunov.max_lyapunov] (with ``lyapunov=True``).
    progress : bool, optional
        tqdm bar; default only for sweeps estimated above a few seconds.
    parallel : bool, optional
        numba ``prange`` over blocks of values; default from 128 values on.

    Returns
    -------
    BifurcationDiagram
    """
    lp, run = _sweep(params, name, values, x0, v0, transient_periods, periods, steps_per_period,
                     phase=phase, lyapunov=bool(lyapunov), strobe=True, d0=d0,
                     renorm_every=renorm_every, progress=progress, parallel=parallel,
                     desc=f"bifurcation {name}")
    vals = getattr(lp, name).copy()
    return BifurcationDiagram(name=name, values=vals, x=run.sx, v=run.sv, x_min=run.x_min,
                              x_max=run.x_max, lam=run.lam if lyapunov else None,
                              lam_stderr=run.stderr() if lyapunov else None, phase=float(phase))


def lyapunov_sweep(params: OscillatorParams, name: str, values, *, x0: float, v0: float,
                   transient_periods: int, periods: int, steps_per_period: int = STEPS_PER_PERIOD,
                   d0: float = 1e-8, renorm_every: int | None = None,
                   progress: bool | None = None, parallel: bool | None = None) -> np.ndarray:
    """lambda_1 (per unit time) for each value of the field ``name``, all values batched.

    Two-trajectory method as [`analysis.lyapunov.max_lyapunov`][analysis.lyapunov.max_lyapunov] (same numbers lane by
    lane), every value restarted from ``(x0, v0)``. Parameters as [`bifurcation_diagram`][analysis.bifurcation.bifurcation_diagram].

    Returns
    -------
    ndarray (L,)
        lambda_1 per value.

    Examples
    --------
    >>> import numpy as np
    >>> from dwo_env import OscillatorParams
    >>> mus = np.arange(201) * 0.0025          # the paper's Fig. 5 sweep
    >>> lam = lyapunov_sweep(OscillatorParams(), "mu", mus, x0=0.45, v0=0.1,
    ...                      transient_periods=300, periods=1500)  # doctest: +SKIP
    """
    _, run = _sweep(params, name, values, x0, v0, transient_periods, periods, steps_per_period,
                    phase=0.0, lyapunov=True, strobe=False, d0=d0, renorm_every=renorm_every,
                    progress=progress, parallel=parallel, desc=f"lyapunov {name}")
    return run.lam
