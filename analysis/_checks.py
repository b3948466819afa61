"""Argument checks of the chaos diagnostics (private): the public functions (lyapunov.py,
poincare.py, bifurcation.py, basins.py, zero_one.py, sweep.py) validate their arguments with these
helpers before they run a driver of `analysis._drivers`. Each raises ``ValueError`` naming the
argument and its allowed range.
"""

from __future__ import annotations

import math

import numpy as np

from dwo_env import validation
from dwo_env.params import OscillatorParams, check_stability as _check

#: Default direction (both components) of the initial perturbation and of a collapsed companion's
#: restart: (1, 1)/sqrt(2).
DEFAULT_DIR = math.sqrt(0.5)

# Size bounds of the diagnostics' arguments (documented in docs/diagnostics.md and the functions):
#: RK4 steps per forcing period.
MAX_STEPS_PER_PERIOD = 10**6
#: Forcing periods (transient or averaged).
MAX_PERIODS = 10**9
#: RK4 steps of one trajectory, ``(transient_periods + periods)*steps_per_period`` (~15 min at
#: the kernels' ~8 ns per step).
MAX_STEPS = 10**11
#: Elements of any array a diagnostic records (sections, histories, trajectories): 800 MB of float64.
MAX_SAMPLES = 10**8


def check_params(params) -> OscillatorParams:
    if not isinstance(params, OscillatorParams):
        raise ValueError(f"params must be an OscillatorParams, got {type(params).__name__}")
    return params


def check_int(name: str, value, minimum: int, maximum: float = math.inf) -> int:
    """An integer in ``[minimum, maximum]`` (an integral float too); ``ValueError`` otherwise
    (lenient [`dwo_env.validation.check_int`][dwo_env.validation.check_int])."""
    return validation.check_int(name, value, low=minimum, high=maximum, lenient=True)


def check_float(name: str, value, *, positive: bool = False) -> float:
    """A finite real (``> 0`` with ``positive``); ``ValueError`` otherwise (lenient
    [`dwo_env.validation.check_float`][dwo_env.validation.check_float])."""
    return validation.check_float(name, value, low=0.0 if positive else -math.inf,
                                  low_open=positive, lenient=True)


def check_states(x0, v0) -> tuple[np.ndarray, np.ndarray, bool]:
    """``(x0s, v0s, scalar)``: 1-D float64 copies, broadcast together, finite."""
    scalar = np.ndim(x0) == 0 and np.ndim(v0) == 0
    try:
        xa = np.atleast_1d(np.asarray(x0, dtype=np.float64))
        va = np.atleast_1d(np.asarray(v0, dtype=np.float64))
    except (TypeError, ValueError):
        raise ValueError(f"x0, v0 must be real numbers or 1-D arrays, got {x0!r}, {v0!r}") from None
    if xa.ndim != 1 or va.ndim != 1:
        raise ValueError(f"x0 and v0 must be scalars or 1-D arrays, got shapes {xa.shape}, {va.shape}")
    try:
        xa, va = np.broadcast_arrays(xa, va)
    except ValueError:
        raise ValueError(f"x0 (shape {xa.shape}) and v0 (shape {va.shape}) do not broadcast") from None
    if xa.size == 0:
        raise ValueError("x0 and v0 are empty: give at least one initial condition")
    for name, a in (("x0", xa), ("v0", va)):
        if not np.all(np.isfinite(a)):
            raise ValueError(f"{name} must be finite, got {a[~np.isfinite(a)][:3]}")
    return np.ascontiguousarray(xa, dtype=np.float64).copy(), \
        np.ascontiguousarray(va, dtype=np.float64).copy(), scalar


def check_schedule(transient_periods, periods, steps_per_period, renorm_every=None):
    """Validated ``(transient, periods, spp, R)``; ``R`` defaults to one forcing period."""
    tr = check_int("transient_periods", transient_periods, 0, MAX_PERIODS)
    n = check_int("periods", periods, 1, MAX_PERIODS)
    spp = check_int("steps_per_period", steps_per_period, 4, MAX_STEPS_PER_PERIOD)
    if (tr + n) * spp > MAX_STEPS:
        raise ValueError(f"transient_periods={tr}, periods={n}, steps_per_period={spp}: "
                         f"{(tr + n) * spp:.3g} RK4 steps per trajectory; allowed (transient_periods "
                         f"+ periods)*steps_per_period <= {MAX_STEPS:.0e}")
    R = spp if renorm_every is None else check_int("renorm_every", renorm_every, 1, n * spp)
    return tr, n, spp, R


def check_samples(count: int, what: str, names: str) -> None:
    """Refuse a recorded array of more than [`MAX_SAMPLES`][analysis.sweep.MAX_SAMPLES] elements (``names``: the
    arguments that size it)."""
    if count > MAX_SAMPLES:
        raise ValueError(f"{names}: {what} would hold {count:.3g} values; allowed at most "
                         f"{MAX_SAMPLES:.0e} (lower them, or split the run)")


def check_stability(params: OscillatorParams, spp: int, x0=0.45, v0=0.1, *, u_max: float = 0.0,
                    how: str | None = None) -> None:
    """The env's stability check ([`dwo_env.params.check_stability`][dwo_env.params.check_stability]) for a diagnostic run
    of ``spp`` RK4 steps per period from the initial states ``x0, v0`` (arrays or scalars), the
    largest force ``mu + u_max`` (``u_max`` of the closed loop; 0 open loop) and at most
    [`MAX_STEPS_PER_PERIOD`][analysis.periodic_orbits.MAX_STEPS_PER_PERIOD] steps per period."""
    xa = np.abs(np.atleast_1d(np.asarray(x0, dtype=np.float64))).ravel()
    va = np.abs(np.atleast_1d(np.asarray(v0, dtype=np.float64))).ravel()
    if xa.size and va.size:
        xa, va = np.broadcast_arrays(xa, va)
        with np.errstate(all="ignore"):
            e = 0.5 * va * va + params.potential(xa)
        e = np.where(np.isnan(e), np.inf, e)
        i = int(np.argmax(e))
        starts = ((xa[i], va[i]), (float(xa.max()), 0.0), (0.0, float(va.max())))
    else:
        starts = ((0.0, 0.0),)
    _check(params, spp, how or f"T/steps_per_period = T/{spp}", max_steps=MAX_STEPS_PER_PERIOD,
           starts=starts, force=params.mu + u_max,
           force_name=f"u_max={u_max!r}" if u_max >= params.mu else None)


def check_d0(d0, default: float) -> float:
    if d0 is None:
        return default
    d0 = check_float("d0", d0, positive=True)
    if d0 >= 1e-2:
        raise ValueError(f"d0={d0!r} is out of range: allowed 0 < d0 < 1e-2 (the perturbation must "
                         "stay small against the attractor)")
    return d0


def section_offset(phase, spp: int) -> tuple[int, float]:
    """``(nsec, frac)``: the section ``t = phase/omega + kT`` lies ``nsec + frac`` steps into a period."""
    phase = check_float("phase", phase)
    if phase == 0.0:
        phase = 0.0  # -0.0 is the section 0
    if not 0.0 <= phase < 2.0 * math.pi:
        raise ValueError(f"phase={phase!r} is out of range: allowed 0 <= phase < 2*pi (radians of "
                         "the forcing, omega*t mod 2*pi)")
    pos = phase / (2.0 * math.pi) * spp
    nsec = int(math.floor(pos))
    frac = pos - nsec
    if frac < 1e-9:
        frac = 0.0
    elif frac > 1.0 - 1e-9:
        nsec, frac = nsec + 1, 0.0
    if nsec >= spp:
        nsec = spp - 1
        frac = 1.0
    return nsec, frac


def directions(n: int, seed) -> tuple[np.ndarray, np.ndarray]:
    """Unit initial perturbation directions: (1, 1)/sqrt(2) for seed None, else random angles."""
    if seed is None:
        return np.full(n, DEFAULT_DIR), np.full(n, DEFAULT_DIR)
    th = np.random.default_rng(seed).uniform(0.0, 2.0 * math.pi, n)
    return np.cos(th), np.sin(th)
