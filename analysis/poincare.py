"""Poincare (stroboscopic) sections and orbits, open or closed loop.

The forced oscillator is periodic in time with period T = 2*pi/omega, so the natural Poincare
map is stroboscopic: sample the state at ``t = phase/omega + kT``. A period-n orbit shows n
points, a chaotic attractor a fractal set (the paper's Fig. 6b-c).

Sampling: the trajectory is integrated on the fixed RK4 grid of ``steps_per_period`` steps per
period (the same trajectory as [`analysis.lyapunov.max_lyapunov`][analysis.lyapunov.max_lyapunov] computes); when
``phase/omega`` is not on the grid the sample is one extra RK4 sub-step from the grid point just
before it, which is not committed to the trajectory. Time starts at t0 = 0.
"""

from __future__ import annotations

import dataclasses
from typing import NamedTuple

import numpy as np

from dwo_env.defaults import CONTROL_STEPS_PER_PERIOD, STEPS_PER_PERIOD, U_MAX
from dwo_env.params import OscillatorParams
from dwo_env.policies import as_policy

from ._checks import (check_int, check_params, check_samples, check_schedule, check_stability,
                      check_states, section_offset)
from ._drivers import run_closed, run_open, warn_non_finite
from ._mpl import axes
from ._results import lane_params
from .control import closed_loop_settings

__all__ = ["poincare_section", "orbit", "Orbit", "PoincareSection"]


class PoincareSection(NamedTuple):
    """The samples of [`poincare_section`][analysis.poincare.poincare_section]: a pair ``(x, v)`` (it unpacks as one) with a
    [`plot`][analysis.poincare.PoincareSection.plot] method."""

    x: np.ndarray
    v: np.ndarray

    def plot(self, ax=None, **kwargs):
        """Scatter the section in the (x, v) plane (the paper's Fig. 6d).

        Parameters
        ----------
        ax : matplotlib Axes, optional
            Where to draw; by default a new figure that does not involve pyplot (a notebook's
            backend is left alone; ``ax.figure.savefig`` saves it).
        **kwargs
            Passed to ``ax.plot`` (default small black dots).

        Returns
        -------
        matplotlib.axes.Axes
        """
        ax = axes(ax, figsize=(5.5, 4.5))
        style = {"marker": ".", "markersize": 1.5, "linestyle": "none", "color": "k", **kwargs}
        ax.plot(np.ravel(self.x), np.ravel(self.v), **style)
        ax.set_xlabel("x")
        ax.set_ylabel("v")
        return ax


def poincare_section(params: OscillatorParams, x0, v0, transient_periods: int, periods: int, *,
                     phase: float = 0.0, steps_per_period: int = STEPS_PER_PERIOD, policy=None,
                     control_steps_per_period: int = CONTROL_STEPS_PER_PERIOD, u_max: float = U_MAX,
                     task: str = "suppress", task_options: dict | None = None,
                     progress: bool | None = None, parallel: bool | None = None):
    """Stroboscopic samples ``(x, v)`` at ``t = phase/omega + kT`` after a transient.

    Parameters
    ----------
    params : OscillatorParams
        Physical constants.
    x0, v0 : float or array_like (n,)
        Initial condition(s) at t0 = 0; arrays give one section per initial condition, batched.
    transient_periods : int
        Periods discarded (>= 0): the samples are those of ``k = transient_periods, ...,
        transient_periods + periods - 1``.
    periods : int
        Number of samples per initial condition (>= 1).
    phase : float
        Forcing phase of the section, ``omega*t mod 2*pi`` in [0, 2*pi).
    steps_per_period : int
        RK4 steps per forcing period (default 200).
    policy, control_steps_per_period, u_max, task, task_options
        Closed loop, as [`analysis.lyapunov.max_lyapunov_batch`][analysis.lyapunov.max_lyapunov_batch] (zero-order hold as the env).
    progress, parallel
        As [`analysis.lyapunov.max_lyapunov_batch`][analysis.lyapunov.max_lyapunov_batch] (``parallel``: open loop only).

    Returns
    -------
    PoincareSection
        The pair ``x, v`` (ndarrays of shape ``(periods,)`` for a scalar initial condition,
        ``(periods, n)`` for arrays) with a ``plot()`` method.
    """
    check_params(params)
    tr, n, spp, _ = check_schedule(transient_periods, periods, steps_per_period)
    xa, va, scalar = check_states(x0, v0)
    check_samples(2 * n * xa.size, "the section", f"periods={n}, {xa.size} initial condition(s)")
    nsec, frac = section_offset(phase, spp)
    pol = as_policy(policy)
    control, target = None, 1.0
    if pol is not None:
        control, target = closed_loop_settings(control_steps_per_period, u_max, task, task_options)
    check_stability(params, spp, xa, va, u_max=control.u_max if control is not None else 0.0)
    if pol is None:
        lp = lane_params(params, n=xa.size)
        run = run_open(lp, xa, va, transient=tr, periods=n, spp=spp, lyap=False, n_strobe=n,
                         nsec=nsec, frac=frac, progress=progress, parallel=parallel,
                         desc="poincare_section")
    else:
        run = run_closed(params, xa, va, transient=tr, periods=n, spp=spp, policy=pol,
                           control=control, lyap=False, target_well=target, n_strobe=n,
                           nsec=nsec, frac=frac, progress=progress,
                           desc="poincare_section (closed loop)")
    warn_non_finite(run.x + run.v, "trajectories")
    if scalar:
        return PoincareSection(run.sx[:, 0].copy(), run.sv[:, 0].copy())
    return PoincareSection(run.sx, run.sv)


@dataclasses.dataclass
class Orbit:
    """A trajectory on the RK4 grid after the transient.

    ``t, x, v`` (n_rec,): times and states; ``u`` (n_rec,): the force held over the step that
    starts at ``t`` (0 open loop; the last entry repeats the last force); ``period``: T.
    """

    t: np.ndarray
    x: np.ndarray
    v: np.ndarray
    u: np.ndarray
    period: float

    def plot(self, ax=None, **kwargs):
        """Draw the phase portrait (x, v) of the orbit (the paper's Fig. 6b-c).

        Parameters
        ----------
        ax : matplotlib Axes, optional
            Where to draw; by default a new pyplot-free figure (as [`PoincareSection.plot`][analysis.poincare.PoincareSection.plot]).
        **kwargs
            Passed to ``ax.plot`` (default a thin grey line).

        Returns
        -------
        matplotlib.axes.Axes
        """
        ax = axes(ax, figsize=(5.5, 4.5))
        ax.plot(self.x, self.v, **{"color": "0.4", "lw": 0.5, **kwargs})
        ax.set_xlabel("x")
        ax.set_ylabel("v")
        return ax


def orbit(params: OscillatorParams, x0: float, v0: float, transient_periods: int, periods: int, *,
          steps_per_period: int = STEPS_PER_PERIOD, every: int = 1, policy=None,
          control_steps_per_period: int = CONTROL_STEPS_PER_PERIOD, u_max: float = U_MAX,
          task: str = "suppress", task_options: dict | None = None) -> Orbit:
    """The trajectory from ``(x0, v0)`` at t0 = 0 over ``periods`` periods after a transient.

    The same RK4 trajectory as [`poincare_section`][analysis.poincare.poincare_section] and [`analysis.lyapunov.max_lyapunov`][analysis.lyapunov.max_lyapunov]
    (bitwise), recorded at every ``every``-th grid point from ``t = transient_periods*T`` to
    ``(transient_periods + periods)*T`` inclusive: phase portraits (Fig. 6b-c), or closed-loop
    trajectories at the control instants (``every = steps_per_period/control_steps_per_period``)
    to compare with the env. Parameters as [`poincare_section`][analysis.poincare.poincare_section].
    """
    check_params(params)
    tr, n, spp, _ = check_schedule(transient_periods, periods, steps_per_period)
    every = check_int("every", every, 1, n * spp)
    if np.ndim(x0) != 0 or np.ndim(v0) != 0:
        raise ValueError("x0 and v0 must be scalars (one orbit)")
    xa, va, _ = check_states(x0, v0)
    # the driver records every RK4 step: (x, v) and the force
    check_samples(3 * (n * spp + 1), "the recorded trajectory",
                  f"periods={n}, steps_per_period={spp}")
    pol = as_policy(policy)
    m = control_steps_per_period
    control, target = closed_loop_settings(m, u_max, task, task_options)
    check_stability(params, spp, xa, va, u_max=control.u_max if pol is not None else 0.0)
    if pol is None and spp % control.control_steps_per_period:
        control = dataclasses.replace(control, control_steps_per_period=1)
    run = run_closed(params, xa, va, transient=tr, periods=n, spp=spp, policy=pol, control=control,
                       lyap=False, target_well=target, record=True, desc="orbit")
    warn_non_finite(run.x + run.v, "trajectories")
    h = float(run.h[0])
    idx = np.arange(0, n * spp + 1, every)
    t = (tr * spp + idx) * h
    return Orbit(t=t, x=run.traj[0, idx, 0].copy(), v=run.traj[1, idx, 0].copy(),
                 u=run.u_traj[idx, 0].copy(), period=params.period)
