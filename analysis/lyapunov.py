"""Lyapunov exponents of the forced double-well oscillator, open and closed loop.

    x'' + alpha*sgn(v)|v|^p + delta*x + gamma*sgn(x)|x|^(q-1) = mu*cos(omega*t) + u(t)

* [`max_lyapunov`][analysis.lyapunov.max_lyapunov] / [`max_lyapunov_batch`][analysis.lyapunov.max_lyapunov_batch]: the maximal exponent lambda_1 by two-
  trajectory renormalisation (Benettin et al. 1980; Wolf et al. 1985). It needs no Jacobian,
  so it is valid for the non-smooth damping of p < 1 (the paper's p = 0.5) and for any policy.
* [`lyapunov_spectrum`][analysis.lyapunov.lyapunov_spectrum]: both exponents from the variational equations with Gram-Schmidt
  re-orthonormalisation, for the smooth vector fields only (p >= 1 and q >= 2 or gamma = 0). Its
  sum is the time average of the divergence ``-alpha*p*<|v|^(p-1)>`` (``-alpha`` at p = 1).

Numerics (all estimators)
-------------------------
Fixed-step RK4 with ``steps_per_period`` steps per forcing period ``T = 2*pi/omega``; time
starts at t0 = 0 from ``(x0, v0)``. The forcing phase is re-anchored exactly at every period
start (it never drifts). The first ``transient_periods`` periods are integrated with the
perturbation already running and renormalised (which aligns it with the most unstable direction)
but not recorded; the exponent averages the next ``periods`` periods. Exponents are per unit
time.

Two-trajectory method: the companion starts at ``(x0, v0) + d0*(cos th, sin th)``, ``th = pi/4``
(``seed=None``) or random from ``seed``; every ``renorm_every`` RK4 steps (default one forcing
period) the distance ``d`` in (x, v) is measured, ``ln(d/d0)`` accumulated and the companion
pulled back to distance ``d0`` along the same direction. The renormalisation interval must keep
the pair linear (``d0*exp(lambda_1*interval)`` small against the attractor) and resolvable
(``d0*exp(lambda*interval)`` well above the rounding ``~1e-16*|x|``): one period is fine for this
oscillator. A pair that collapses to exactly zero distance (finite-time convergence, possible
with p < 1 when the motion comes to rest) gives ``lambda_1 = -inf``.

Closed loop
-----------
With ``policy=...`` both trajectories of every pair are controlled as in ``DoubleWell-v0``: every
``T/control_steps_per_period`` the policy gets the float32 observations of all references and
companions in one batched call (``obs`` rows ``0..n-1`` references, ``n..2n-1`` companions),
the force ``u = u_max*clip(a, -1, 1)`` is held over the ``steps_per_period /
control_steps_per_period`` RK4 steps of the interval (zero-order hold), and the ``"suppress"``
observation carries the delayed state ``(x(t-T), v(t-T))`` from a ring buffer of the states at
the control instants, initialised with the initial state, exactly as the env does. The closed
loop with delayed feedback is a system with memory: a companion's ring buffer is part of its
state and is scaled together with ``(x, v)`` at each renormalisation (the distance is measured
in (x, v)). With a policy that ignores its input the closed loop reproduces the open loop
exactly (tested).

Why the closed-loop default ``d0`` is larger (1e-4 instead of 1e-8): the observations are float32
(relative resolution 6e-8), so a perturbation of 1e-8 is invisible to the policy most of the time
and a one-ulp flip of an observation is a kick six times larger than the perturbation. The
estimator would then measure a different, quantised feedback. With ``d0 = 1e-4`` the policy
resolves the perturbation to ~1e-3 and the pair stays linear (tested on a linear feedback whose
closed-loop exponent is known).

References
----------
G. Benettin, L. Galgani, A. Giorgilli, J.-M. Strelcyn, Meccanica 15 (1980) 9-30.
A. Wolf, J. B. Swift, H. L. Swinney, J. A. Vastano, Physica D 16 (1985) 285-317.
"""

from __future__ import annotations

import dataclasses
import warnings

import numpy as np

from dwo_env.defaults import CONTROL_STEPS_PER_PERIOD, STEPS_PER_PERIOD, U_MAX
from dwo_env.dynamics import physics_record
from dwo_env.params import OscillatorParams, check_params
from dwo_env.policies import as_policy

from ._checks import (check_d0, check_float, check_samples, check_schedule, check_stability,
                      check_states, directions)
from ._drivers import run_closed, run_open, warn_non_finite
from ._results import lane_params, n_logs
from ._tangent import tangent_run
from .control import closed_loop_settings

__all__ = [
    "max_lyapunov",
    "max_lyapunov_batch",
    "closed_loop_rollout",
    "lyapunov_spectrum",
    "LyapunovBatch",
    "DEFAULT_D0_OPEN",
    "DEFAULT_D0_CLOSED",
    "warn_collapsed",
]

#: Default initial separation of the two-trajectory method, open loop.
DEFAULT_D0_OPEN = 1e-8
#: Default initial separation with a policy (float32 observations; see the module docstring).
DEFAULT_D0_CLOSED = 1e-4


@dataclasses.dataclass
class LyapunovBatch:
    """lambda_1 for many initial conditions, with the control effort of the closed loop.

    Attributes
    ----------
    lam : ndarray (n,)
        lambda_1 per initial condition (per unit time). NaN for a trajectory that escaped,
        -inf for a pair that collapsed to zero distance (with a RuntimeWarning saying so).
    stderr : ndarray (n,)
        Batch-means standard error of ``lam`` (10 blocks of the averaging window; NaN if it
        has fewer than 20 renormalisations). On a chaotic attractor it matches the spread of
        independent estimates (tests/analysis/test_lyapunov.py).
    t_history, history : ndarray (n_renorm,), (n_renorm, n)
        Averaging time after each renormalisation and the running estimate there (convergence).
    u_rms : ndarray (n,)
        RMS force ``sqrt(<u^2>)`` of the reference trajectory over the averaging window (0 in
        open loop), in force units (``u = u_max*a``).
    u_abs_max : ndarray (n,)
        Largest ``|u|`` over the averaging window.
    saturation : ndarray (n,)
        Fraction of control steps of the averaging window at the actuator limit, ``|clip(a)| = 1``.
    clipped : ndarray (n,)
        Fraction of control steps whose raw action was outside [-1, 1] (the env's
        ``info["saturated"]``).
    x_min, x_max : ndarray (n,)
        Extremes of x over the averaging window (attractor size).
    d0, renorm_every, steps_per_period : float, int, int
        The settings used.
    closed_loop : bool
        Whether a policy acted.
    """

    lam: np.ndarray
    stderr: np.ndarray
    t_history: np.ndarray
    history: np.ndarray
    u_rms: np.ndarray
    u_abs_max: np.ndarray
    saturation: np.ndarray
    clipped: np.ndarray
    x_min: np.ndarray
    x_max: np.ndarray
    d0: float
    renorm_every: int
    steps_per_period: int
    closed_loop: bool

    @property
    def saturated(self) -> np.ndarray:
        """Per initial condition: did the actuator hit its limit at least once?"""
        return self.saturation > 0

    @property
    def fraction_negative(self) -> float:
        """Fraction of initial conditions with lambda_1 < 0 (regular closed-loop motion)."""
        return float(np.mean(self.lam < 0))


def warn_collapsed(lam: np.ndarray, what: str = "max_lyapunov") -> None:
    """Warn when some lambda_1 are -inf (a pair collapsed to exactly zero distance), saying why."""
    lam = np.asarray(lam)
    n = int(np.sum(lam == -np.inf))
    if n:
        warnings.warn(
            f"{what}: lambda_1 = -inf for {n} of {lam.size} initial condition(s)/value(s): the "
            "reference and the companion trajectory collapsed to exactly the same state (zero "
            "distance), so ln(d/d0) = -inf. This is finite-time convergence, possible with the "
            "non-smooth damping p < 1 when the motion comes to rest (e.g. a slow forcing); the "
            "exponent is then not defined by renormalisation (the motion is strongly contracting, "
            "lambda_1 < 0). A larger d0 or another initial condition gives a finite estimate.",
            RuntimeWarning, stacklevel=3)


def _validate(params, transient_periods, periods, steps_per_period, renorm_every, policy, d0,
              control_steps_per_period, u_max, task, task_options, x0s, v0s):
    check_params(params, "max_lyapunov")
    tr, n, spp, R = check_schedule(transient_periods, periods, steps_per_period, renorm_every)
    x0, v0, _ = check_states(x0s, v0s)
    check_samples(n_logs(n * spp, R) * x0.size, "the renormalisation history",
                  f"periods={n}, steps_per_period={spp}, renorm_every={R}, {x0.size} initial "
                  "condition(s)")
    pol = as_policy(policy)
    control, target = None, 1.0
    if pol is not None:
        control, target = closed_loop_settings(control_steps_per_period, u_max, task, task_options)
        if spp % control.control_steps_per_period:
            raise ValueError(f"steps_per_period={spp} must be a multiple of control_steps_per_period="
                             f"{control.control_steps_per_period} (whole RK4 steps per control interval)")
    check_stability(params, spp, x0, v0, u_max=control.u_max if control is not None else 0.0)
    d0 = check_d0(d0, DEFAULT_D0_OPEN if pol is None else DEFAULT_D0_CLOSED)
    return tr, n, spp, R, pol, control, target, d0, x0, v0


def max_lyapunov_batch(params: OscillatorParams, x0s, v0s, transient_periods: int, periods: int, *,
                       steps_per_period: int = STEPS_PER_PERIOD, d0: float | None = None,
                       renorm_every: int | None = None, policy=None, seed: int | None = None,
                       control_steps_per_period: int = CONTROL_STEPS_PER_PERIOD, u_max: float = U_MAX,
                       task: str = "suppress", task_options: dict | None = None,
                       progress: bool | None = None, parallel: bool | None = None) -> LyapunovBatch:
    """lambda_1 from many initial conditions at once (two-trajectory method, batched).

    Open loop: one SIMD numba kernel over all pairs. Closed loop: one policy call per control
    step for all references and companions (``2n`` rows), then one numba call for the interval.

    Parameters
    ----------
    params : OscillatorParams
        Physical constants.
    x0s, v0s : array_like (n,) or scalars
        Initial conditions at t0 = 0 (broadcast together).
    transient_periods : int
        Forcing periods discarded before averaging (>= 0).
    periods : int
        Forcing periods averaged (>= 1).
    steps_per_period : int
        RK4 steps per forcing period (default 200; with a policy a multiple of
        ``control_steps_per_period``: 200 = 20 control steps x 10 substeps, the env's default).
    d0 : float, optional
        Initial separation; default 1e-8 open loop, 1e-4 with a policy (module docstring).
    renorm_every : int, optional
        RK4 steps between renormalisations; default ``steps_per_period`` (one forcing period).
    policy : callable or SB3 model, optional
        ``policy(obs[n, obs_dim]) -> actions[n, 1]`` (see [`dwo_env.policies`][dwo_env.policies]); None is the
        uncontrolled oscillator.
    seed : int, optional
        Random initial perturbation directions (one per initial condition); None: (1, 1)/sqrt(2).
    control_steps_per_period, u_max, task, task_options
        Closed loop only, as the env's kwargs: control interval ``T/control_steps_per_period``,
        force ``u = u_max*clip(a, -1, 1)``, observation layout of ``task`` ("suppress" or "jump");
        ``task_options`` may hold ``target_well`` (+1/-1, jump), ``command_periods`` (jump),
        ``x_bound``, ``v_bound`` (observation clipping).
    progress : bool, optional
        tqdm progress bar; default: only for runs estimated to take more than a few seconds.
    parallel : bool, optional
        Open loop: numba ``prange`` over blocks of lanes (bitwise the same result); default on
        from 128 initial conditions when numba has more than one thread.

    Returns
    -------
    LyapunovBatch
    """
    tr, n, spp, R, pol, control, target, d0, x0, v0 = _validate(
        params, transient_periods, periods, steps_per_period, renorm_every, policy, d0,
        control_steps_per_period, u_max, task, task_options, x0s, v0s)
    dc, ds = directions(x0.size, seed)
    if pol is None:
        lp = lane_params(params, n=x0.size)
        run = run_open(lp, x0, v0, transient=tr, periods=n, spp=spp, lyap=True, d0=d0, R=R,
                         dirc=dc, dirs=ds, progress=progress, parallel=parallel,
                         desc="max_lyapunov")
    else:
        run = run_closed(params, x0, v0, transient=tr, periods=n, spp=spp, policy=pol,
                           control=control, lyap=True, target_well=target, d0=d0, R=R,
                           dirc=dc, dirs=ds, progress=progress, desc="max_lyapunov (closed loop)")
    lam = run.lam
    warn_non_finite(run.x + run.v, "trajectories")
    warn_collapsed(lam)
    t, hist = run.history()
    zeros = np.zeros(x0.size)
    closed = pol is not None
    return LyapunovBatch(lam=lam, stderr=run.stderr(), t_history=t[:, 0], history=hist,
                         u_rms=run.u_rms if closed else zeros,
                         u_abs_max=run.u_abs_max if closed else zeros.copy(),
                         saturation=run.at_limit if closed else zeros.copy(),
                         clipped=run.clipped if closed else zeros.copy(),
                         x_min=run.x_min, x_max=run.x_max, d0=d0, renorm_every=R,
                         steps_per_period=spp, closed_loop=closed)



#: The per-control-step records of [`closed_loop_rollout`][analysis.lyapunov.closed_loop_rollout]
#: (the kernel's result fields, as `agents.rollout.rollout` names them).
ROLLOUT_FIELDS = ("t", "x", "v", "u", "saturated", "reward", "energy", "well", "target")


def closed_loop_rollout(settings, x0s, v0s, policy, *, periods: int, transient: int = 0,
                        lyapunov: bool = True, target_well=1.0, d0: float | None = None,
                        seed: int | None = None, progress: bool | None = None) -> dict:
    """One closed-loop run of ``policy`` in the env's own step that yields both what an episode
    records and lambda_1: the trajectory, forces, rewards and energies of every start, bitwise
    those of a ``DoubleWellVectorEnv(len(x0s), **env_kwargs)`` rollout from the same starts
    (`agents.rollout.rollout`), and with ``lyapunov`` the closed-loop exponent of each start
    along that same trajectory (two-trajectory method, module docstring).

    The references run in the env's step kernel parts with the env's RK4 grid and phase
    convention (no re-anchoring) and the policy is called on the ``N`` references and on the
    ``N`` companions in two calls, so the references see exactly the env's observations and
    actions. Differences from an env rollout, by design: nothing terminates (a start that leaves
    the observation box keeps integrating, its observations clipped to the box, without the
    termination penalty; ``left_box`` flags it) and nothing is truncated or reset.

    Parameters
    ----------
    settings : EnvSettings
        The env's settings (`dwo_env.settings.make_settings` of the env's kwargs, fixed
        parameters): physics, control grid, force bound, task, reward.
    x0s, v0s : array_like (n,)
        The starts at t = 0.
    policy : callable or SB3 model
        Normalized actions ``a = policy(obs[n, d])`` of the task's observations (the env's
        float32 rows; actions are rounded to float32 as the env's action space does).
    periods : int
        Forcing periods of the whole run (transient included).
    transient : int
        Periods before the exponent's averaging window (``periods - transient >= 1``).
    lyapunov : bool
        Run the companions and return ``lambda1`` (else NaN, and ``N`` rows only).
    target_well : float or array_like (n,)
        Jump: the first commanded well of each start (the env's reset option).
    d0, seed : the two-trajectory method's separation (default `DEFAULT_D0_CLOSED`) and
        perturbation directions (as [`max_lyapunov_batch`][analysis.lyapunov.max_lyapunov_batch]).
    progress : bool, optional
        Progress bar (default: for runs estimated to take more than a few seconds).

    Returns
    -------
    dict
        ``ROLLOUT_FIELDS`` as arrays ``(steps + 1, n)`` (row 0: the starts, with u = 0, no
        reward, as the env's reset reports them), ``lambda1`` (n,), ``left_box``
        (n,) bool, ``dt``, ``period`` and ``u_max``.
    """
    from dwo_env import core
    from dwo_env.settings import EnvSettings, target_wells

    if not isinstance(settings, EnvSettings):
        raise TypeError(f"settings: allowed an EnvSettings (dwo_env.settings.make_settings), got "
                        f"{type(settings).__name__}")
    if settings.randomize:
        raise ValueError("settings: fixed parameters only (no 'randomize')")
    P = settings.params
    pol = as_policy(policy)
    if pol is None:
        raise ValueError("policy: allowed a policy (a callable or an SB3 model), got None")
    m, nsub = settings.control_steps_per_period, settings.substeps
    if not (isinstance(periods, (int, np.integer)) and isinstance(transient, (int, np.integer))):
        raise ValueError(f"periods={periods!r}, transient={transient!r}: allowed integers")
    tr, n, spp, R = check_schedule(transient, periods - transient, m * nsub, None)
    x0, v0, _ = check_states(x0s, v0s)
    N = x0.size
    if settings.task == "jump":  # the vector env's check of its reset option
        tw = target_wells(target_well, N, length="len(x0s)", where="")
    else:
        tw = np.broadcast_to(np.asarray(target_well, dtype=np.float64), (N,)).copy()
    check_stability(P, spp, x0, v0, u_max=settings.u_max)
    d0 = check_d0(d0, DEFAULT_D0_CLOSED)
    dc, ds = directions(N, seed)
    steps = (tr + n) * m
    rec = {k: np.empty((steps + 1, N)) for k in ROLLOUT_FIELDS}
    rec["saturated"] = np.zeros((steps + 1, N), bool)
    rec["t"][0], rec["x"][0], rec["v"][0] = 0.0, x0, v0
    rec["u"][0], rec["reward"][0], rec["target"][0] = 0.0, 0.0, tw
    rec["energy"][0] = core.energy(physics_record(P), x0, v0, False)  # the env's reset energy
    rec["well"][0] = np.sign(x0)

    def record(kc, rows):
        for k in ROLLOUT_FIELDS:
            rec[k][kc + 1] = rows[k]

    def env_actions(obs, _pol=pol):  # the env's float32 action space
        return np.asarray(_pol(obs), dtype=np.float32)

    run = run_closed(P, x0, v0, transient=tr, periods=n, spp=spp, policy=env_actions, control=settings,
                     lyap=bool(lyapunov), target_well=tw, d0=d0, R=R, dirc=dc, dirs=ds,
                     progress=progress, desc="closed-loop rollout", follow_env=True, on_step=record)
    warn_non_finite(run.x + run.v, "trajectories")
    if lyapunov:
        rec["lambda1"] = run.lam
        warn_collapsed(rec["lambda1"])
    else:
        rec["lambda1"] = np.full(N, np.nan)
    rec["left_box"] = ((np.abs(rec["x"]) > settings.x_bound) | (np.abs(rec["v"]) > settings.v_bound)
                       | ~np.isfinite(rec["x"] + rec["v"])).any(0)
    rec["dt"], rec["period"], rec["u_max"] = settings.dt, P.period, settings.u_max
    return rec


def max_lyapunov(params: OscillatorParams, x0: float, v0: float, transient_periods: int, periods: int,
                 *, steps_per_period: int = STEPS_PER_PERIOD, d0: float | None = None,
                 renorm_every: int | None = None, policy=None, seed: int | None = None,
                 return_history: bool = False, return_info: bool = False,
                 control_steps_per_period: int = CONTROL_STEPS_PER_PERIOD, u_max: float = U_MAX,
                 task: str = "suppress", task_options: dict | None = None, progress: bool | None = None):
    """Maximal Lyapunov exponent lambda_1 (per unit time) by two-trajectory renormalisation.

    Valid for the non-smooth damping p < 1 (no Jacobian is used), open or closed loop. See
    [`max_lyapunov_batch`][analysis.lyapunov.max_lyapunov_batch] for the parameters (here one initial condition ``(x0, v0)``).

    Returns
    -------
    lam : float
        lambda_1; negative for regular (periodic) motion, positive for chaos; -inf (with a
        RuntimeWarning explaining it) when the pair collapsed to zero distance.
    history : ndarray (n_renorm,), only with ``return_history``
        Running estimate after each renormalisation of the averaging window (convergence);
        ``history[-1] == lam``. The times are ``info["t_history"]``.
    info : dict, only with ``return_info``
        ``t_history``, ``stderr`` (batch-means standard error of lam), ``u_rms`` (RMS force over the averaging window, 0 open loop),
        ``u_abs_max``, ``saturation`` (fraction of control steps at the limit |a| = 1),
        ``saturated`` (bool), ``clipped`` (fraction of raw actions outside [-1, 1]),
        ``x_min``, ``x_max``, ``d0``, ``renorm_every``, ``steps_per_period``.

    Examples
    --------
    >>> from dwo_env import OscillatorParams
    >>> lam = max_lyapunov(OscillatorParams(mu=0.24), 0.45, 0.1, 300, 1500)  # doctest: +SKIP
    """
    if np.ndim(x0) != 0 or np.ndim(v0) != 0:
        raise ValueError("x0 and v0 must be scalars here; use max_lyapunov_batch for many")
    b = max_lyapunov_batch(params, x0, v0, transient_periods, periods, steps_per_period=steps_per_period,
                           d0=d0, renorm_every=renorm_every, policy=policy, seed=seed,
                           control_steps_per_period=control_steps_per_period, u_max=u_max, task=task,
                           task_options=task_options, progress=progress, parallel=False)
    lam = float(b.lam[0])
    out: list = [lam]
    if return_history:
        out.append(b.history[:, 0].copy())
    if return_info:
        out.append({"t_history": b.t_history, "stderr": float(b.stderr[0]),
                    "u_rms": float(b.u_rms[0]),
                    "u_abs_max": float(b.u_abs_max[0]), "saturation": float(b.saturation[0]),
                    "saturated": bool(b.saturated[0]), "clipped": float(b.clipped[0]),
                    "x_min": float(b.x_min[0]), "x_max": float(b.x_max[0]), "d0": b.d0,
                    "renorm_every": b.renorm_every, "steps_per_period": b.steps_per_period})
    return lam if len(out) == 1 else tuple(out)


def _require_smooth(params: OscillatorParams) -> None:
    if params.p == 0.0:
        raise ValueError(
            "p=0.0: lyapunov_spectrum needs a differentiable vector field, but dry friction "
            "alpha*sgn(v) jumps at v = 0 (its Jacobian misses the jump's contribution); use "
            "max_lyapunov (two-trajectory method, no Jacobian)")
    if params.p < 1.0:
        raise ValueError(
            f"p={params.p!r}: lyapunov_spectrum needs p >= 1: the Jacobian of the damping "
            f"sgn(v)|v|^p is p|v|^(p-1), which is infinite at v = 0 for p < 1 (the vector field is "
            "only Hoelder continuous there); use max_lyapunov (two-trajectory method, no Jacobian)")
    if params.gamma != 0.0 and params.q < 2.0:
        raise ValueError(
            f"q={params.q!r}: lyapunov_spectrum needs q >= 2 (or gamma = 0): the Jacobian of the "
            f"restoring term gamma*sgn(x)|x|^(q-1) is gamma*(q-1)|x|^(q-2), infinite or undefined "
            "at x = 0 for q < 2; use max_lyapunov")


def lyapunov_spectrum(params: OscillatorParams, x0: float, v0: float, transient_periods: int,
                      periods: int, *, steps_per_period: int = STEPS_PER_PERIOD, renorm_every: int | None = None,
                      seed: int | None = None, return_history: bool = False,
                      return_divergence: bool = False):
    """Both Lyapunov exponents from the variational equations (tangent space, open loop).

    The tangent vectors are integrated with the RK4 stages of the trajectory (they follow the
    exact derivative of the RK4 map) and re-orthonormalised by Gram-Schmidt (QR) every
    ``renorm_every`` RK4 steps (default one forcing period). Smooth vector fields only: p >= 1
    and q >= 2 (or gamma = 0); otherwise ValueError explaining why (use [`max_lyapunov`][analysis.lyapunov.max_lyapunov]).
    A policy is not supported: it would need the derivative of the policy.

    Parameters
    ----------
    params, x0, v0, transient_periods, periods, steps_per_period, renorm_every
        As [`max_lyapunov`][analysis.lyapunov.max_lyapunov].
    seed : int, optional
        Random initial orthonormal frame; None: the identity.
    return_history : bool
        Also return the running estimates, shape (n_renorm, 2).
    return_divergence : bool
        Also return the time average of the divergence ``-alpha*p*<|v|^(p-1)>`` over the
        averaging window (RK4-weighted quadrature), which the sum of the exponents equals.

    Returns
    -------
    spectrum : ndarray (2,)
        ``[lambda_1, lambda_2]`` per unit time, in Gram-Schmidt order (the first column carries
        the largest growth, so lambda_1 >= lambda_2 up to the finite-time error).
    history : ndarray (n_renorm, 2), only with ``return_history``
    divergence : float, only with ``return_divergence``
    """
    check_params(params, "lyapunov_spectrum")
    _require_smooth(params)
    tr, n, spp, R = check_schedule(transient_periods, periods, steps_per_period, renorm_every)
    x0 = check_float("x0", x0)
    v0 = check_float("v0", v0)
    check_stability(params, spp, x0, v0)
    check_samples(2 * n_logs(n * spp, R), "the renormalisation history",
                  f"periods={n}, steps_per_period={spp}, renorm_every={R}")
    h = params.period / spp
    if seed is None:
        Q = np.eye(2)
    else:
        Q, _ = np.linalg.qr(np.random.default_rng(seed).standard_normal((2, 2)))
        Q = np.ascontiguousarray(Q)
    z = np.array([x0, v0])
    navg = n * spp
    logs = np.zeros((n_logs(navg, R), 2))
    div = np.zeros(1)
    tangent_run(z, Q, physics_record(params), h, 1.0, 0.0, 0, tr + n, spp, R, tr, (tr + n) * spp, logs, div)
    if not np.all(np.isfinite(z)):
        warn_non_finite(z, "trajectories")
    t_avg = navg * h
    spectrum = logs.sum(axis=0) / t_avg
    out: list = [spectrum]
    if return_history:
        steps = np.minimum((np.arange(logs.shape[0]) + 1) * R, navg)
        out.append(np.cumsum(logs, axis=0) / (steps[:, None] * h))
    if return_divergence:
        out.append(float(div[0] / t_avg))
    return spectrum if len(out) == 1 else tuple(out)
