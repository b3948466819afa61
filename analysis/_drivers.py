"""Python drivers of the chaos diagnostics (private). The public functions (lyapunov.py,
poincare.py, bifurcation.py, basins.py, sweep.py) validate their arguments with
`analysis._checks` and run one of two drivers: `run_open` (lanes, no policy, all in
numba) or `run_closed` (a Python loop over control steps: one batched policy call, then one
numba call that integrates the interval for all lanes). Both return an
`analysis._results.Run` and show a progress bar on long runs.
"""

from __future__ import annotations

import dataclasses
import math
import warnings

import numpy as np

from dwo_env.params import OscillatorParams

from ._checks import DEFAULT_DIR
from ._lanes import LanePhase, LaneSchedule, LaneStep, lanes_kernel
from ._results import LaneParams, Run, n_logs

#: Lanes per block (24 KiB of lane data at 96 B per lane: fits L1).
DEFAULT_BLOCK = 256
#: Serial RK4 cost per lane-step used to size progress-bar chunks (seconds, measured ~7 ns).
_STEP_COST = 8e-9
#: Show a progress bar (progress=None) when a run is estimated to take longer than this.
PROGRESS_AFTER_S = 3.0
#: Auto-parallel (parallel=None) from this many lanes on (smaller batches stay serial).
PARALLEL_MIN_LANES = 128


def _progress_bar(progress, est_s: float, total: int, desc: str):
    show = est_s > PROGRESS_AFTER_S if progress is None else bool(progress)
    if not show:
        return None
    from tqdm.auto import tqdm

    return tqdm(total=total, desc=desc, unit="period", leave=False)


def warn_non_finite(x: np.ndarray, what: str) -> None:
    bad = ~np.isfinite(x)
    if np.any(bad):
        warnings.warn(f"{int(bad.sum())} of {bad.size} {what} became non-finite (the trajectory "
                      "escaped); their results are NaN", RuntimeWarning, stacklevel=3)


def run_open(lp: LaneParams, x0: np.ndarray, v0: np.ndarray, *, transient: int, periods: int,
             spp: int, lyap: bool, d0: float = 1e-8, R: int | None = None, dirc=None, dirs=None,
             n_strobe: int = 0, nsec: int = 0, frac: float = 0.0, anchor: float = 0.0,
             progress=None, parallel=None, desc: str = "integrating",
             block: int | None = None) -> Run:
    """Open-loop lanes (u = 0): integrate, record sections, two-trajectory logs; all in numba."""
    L = lp.n
    R = spp if R is None else R
    x = x0.copy()
    v = v0.copy()
    if lyap:
        dc = np.full(L, DEFAULT_DIR) if dirc is None else dirc
        ds = np.full(L, DEFAULT_DIR) if dirs is None else dirs
        xp = x + d0 * dc
        vp = v + d0 * ds
    else:
        xp = np.empty(0)
        vp = np.empty(0)
    own = lp.own_phase
    T = 2.0 * math.pi / lp.omega
    h = T / spp
    chv = np.cos(0.5 * lp.omega * h)
    shv = np.sin(0.5 * lp.omega * h)
    dhv = frac * h
    dchv = np.cos(0.5 * lp.omega * dhv)
    dshv = np.sin(0.5 * lp.omega * dhv)
    if own:
        step = LaneStep(h, chv, shv, dhv, dchv, dshv)
    else:
        step = LaneStep(float(h[0]), float(chv[0]), float(shv[0]), float(dhv[0]),
                        float(dchv[0]), float(dshv[0]))
    navg = periods * spp
    ktot = (transient + periods) * spp
    logs = np.zeros((n_logs(navg, R) if lyap else 0, L))
    sx = np.zeros((n_strobe, L))
    sv = np.zeros((n_strobe, L))
    xmin = np.full(L, math.inf)
    xmax = np.full(L, -math.inf)
    if parallel is None:
        from numba import get_num_threads

        parallel = L >= PARALLEL_MIN_LANES and get_num_threads() > 1
    if block is None:
        if parallel:
            from numba import get_num_threads

            block = max(32, min(DEFAULT_BLOCK, -(-L // get_num_threads())))
        else:
            block = DEFAULT_BLOCK
    kern = lanes_kernel(lp.pm, lp.qm, bool(lyap), own, bool(parallel))
    total = transient + periods
    per_period = L * spp * (2 if lyap else 1) * _STEP_COST
    est = per_period * total
    chunk = max(1, min(total, int(0.25 / max(per_period, 1e-12)))) if est > PROGRESS_AFTER_S else total
    bar = _progress_bar(progress, est, total, desc)
    if bar is not None:
        chunk = max(1, min(chunk, total // 20 or 1))
    phase = LanePhase(math.cos(anchor), math.sin(anchor), float(d0), DEFAULT_DIR, DEFAULT_DIR)
    try:
        k = 0
        while k < total:
            nper = min(chunk, total - k)
            schedule = LaneSchedule(g0=k * spp, periods=nper, spp=spp, renorm_every=R,
                                    transient=transient, total_steps=ktot, section_step=nsec)
            kern(x, v, xp, vp, lp.alpha, lp.p, lp.q, lp.delta, lp.gamma, lp.mu, step, phase,
                 schedule, logs, sx, sv, xmin, xmax, block)
            k += nper
            if bar is not None:
                bar.update(nper)
    finally:
        if bar is not None:
            bar.close()
    return Run(logs=logs, sx=sx, sv=sv, x_min=xmin, x_max=xmax, h=np.asarray(h, dtype=np.float64),
               n_avg_steps=navg, renorm_every=R, x=x, v=v)


def _actions(policy, obs: np.ndarray) -> np.ndarray:
    """The policy's normalized actions for the rows of ``obs``, as float64 (rows,)."""
    n = obs.shape[0]
    a = np.asarray(policy(obs.copy()), dtype=np.float64)  # a copy: the buffer is reused
    if a.shape == (n, 1):
        a = a[:, 0]
    elif a.shape != (n,):
        raise ValueError(f"policy returned an array of shape {a.shape} for {n} observations; "
                         f"expected ({n}, 1) (one normalized action per row)")
    if not np.all(np.isfinite(a)):
        raise ValueError("policy returned a non-finite action; allowed: finite numbers (clipped to "
                         "[-1, 1] as in the env)")
    return a


def _diagnostic_task(params: OscillatorParams, control, h: float | None, nsub: int) -> np.ndarray:
    """The env's task record for the diagnostics' closed loop: the env settings ``control``
    (control grid, force bound, task, reward defaults) with the run's physics ``params``, the
    diagnostics' RK4 grid (``h = T/steps_per_period``, ``nsub`` substeps per control step; ``h``
    None: the env's own substep ``dt/nsub``), no termination and no truncation."""
    from dwo_env import core

    st = dataclasses.replace(control, params=params, substeps=nsub)
    task = core.task_record(st, terminate=False)
    if h is not None:
        # T/steps_per_period, as the open-loop lanes (the env's dt/substeps may differ in the
        # last bit, and a closed loop with u = 0 is bitwise the open loop)
        task["h"] = h
    task["max_steps"] = np.iinfo(np.int64).max
    return task


def run_closed(params: OscillatorParams, x0: np.ndarray, v0: np.ndarray, *, transient: int,
               periods: int, spp: int, policy, control, lyap: bool, target_well: float = 1.0,
               d0: float = 1e-4, R: int | None = None, dirc=None, dirs=None, n_strobe: int = 0,
               nsec: int = 0, frac: float = 0.0, record: bool = False, progress=None,
               desc: str = "closed loop", follow_env: bool = False, on_step=None) -> Run:
    """Closed loop with zero-order hold: the env's step kernel on the references and their
    companions, one Python iteration per control step.

    ``policy`` (normalized actions, or None for u = 0) is called once per control step on the
    float32 observations of all reference lanes and (if ``lyap``) their companions (``2N``
    rows); then one call of the probed kernel (`analysis._probe.probed_kernel`: the env's step
    parts, ``terminate = 0``) holds ``u = u_max*clip(a, -1, 1)`` over the
    ``spp/control_steps_per_period`` RK4 steps of the interval, recording sections,
    trajectory and renormalisations. The force statistics read the kernel's clipped actions
    and forces. ``control`` is the env's settings
    ([`dwo_env.settings.EnvSettings`][dwo_env.settings.EnvSettings], from
    [`analysis.control.closed_loop_settings`][analysis.control.closed_loop_settings]; its
    ``params`` and ``substeps`` are replaced by the run's) and ``target_well`` the first
    commanded well (jump: +1 or -1, the env's reset option; or one per reference).

    ``follow_env``: the references follow the env's own trajectory bitwise (what
    `agents.evaluate` reads): the env's RK4 substep ``dt/substeps`` (``spp`` must then be
    ``control_steps_per_period * substeps``), the forcing phase rotated on at period ends
    instead of re-anchored, and the policy called on the references and on the companions
    separately (``N`` rows each, as an ``N``-env vector env calls it). ``on_step(kc, rows)``:
    called after every control step ``kc`` with the kernel's result rows of the references
    (`dwo_env.core.RESULT_FIELDS`; a view, valid during the call).
    """
    from dwo_env import core

    from ._probe import new_probe, probed_kernel

    m = control.control_steps_per_period
    if spp % m:
        raise ValueError(f"steps_per_period={spp} must be a multiple of control_steps_per_period={m} "
                         "(each control interval is integrated by a whole number of RK4 steps)")
    nsub = spp // m
    R = spp if R is None else R
    N = x0.shape[0]
    T = params.period
    h = T / spp
    rows = 2 * N if lyap else N
    physics = core.physics_record(params)
    if follow_env and spp != m * int(control.substeps):
        raise ValueError(f"follow_env: steps_per_period={spp} must be control_steps_per_period * "
                         f"substeps = {m * int(control.substeps)} (the env's RK4 grid)")
    task = _diagnostic_task(params, control, None if follow_env else h, nsub)
    h = float(task["h"][0])
    state = core.new_state(rows, m)
    xs0, vs0 = x0, v0
    if lyap:
        dc = np.full(N, DEFAULT_DIR) if dirc is None else dirc
        ds = np.full(N, DEFAULT_DIR) if dirs is None else dirs
        xs0 = np.concatenate([x0, x0 + d0 * dc])
        vs0 = np.concatenate([v0, v0 + d0 * ds])
    tw = np.asarray(target_well, dtype=np.float64)
    if tw.ndim:  # one first command per reference, the same for its companion
        tw = np.concatenate([tw, tw]) if lyap else tw
    core.reset_rows(state, np.arange(rows), xs0, vs0, 0.0, tw if tw.ndim else float(tw),
                    params.omega)
    handle = core.state_handle(state)
    out = core.new_output(rows, control.task)
    core.observe(task, state, out.obs, False)
    navg = periods * spp
    probe = new_probe(N, lyap=lyap, transient=transient, periods=periods, steps_per_period=spp,
                      substeps=nsub, renorm_every=R, n_logs=n_logs(navg, R), d0=d0,
                      dirc=DEFAULT_DIR, dirs=DEFAULT_DIR, n_strobe=n_strobe, section_step=nsec,
                      dh=frac * h, omega=params.omega, record=record, reanchor=not follow_env)
    kern = probed_kernel(int(physics["p_mode"][0]), int(physics["q_mode"][0]))
    u_traj = np.zeros_like(probe.traj_x) if record else None
    actions = np.zeros(rows)
    force = np.zeros(N)
    sum_u2 = np.zeros(N)
    n_lim = np.zeros(N)
    n_clip = np.zeros(N)
    u_abs_max = np.zeros(N)
    n_ctrl = 0
    total = transient + periods
    est = total * m * (2e-5 + rows * nsub * _STEP_COST)
    bar = _progress_bar(progress, est, total, desc)
    try:
        for kc in range(total * m):
            k, kin = divmod(kc, m)
            avg = k >= transient
            if policy is not None:
                if follow_env and lyap:
                    actions = np.ascontiguousarray(np.concatenate(
                        [_actions(policy, out.obs[:N]), _actions(policy, out.obs[N:])]))
                else:
                    actions = np.ascontiguousarray(_actions(policy, out.obs))
            kern(actions, physics, task, handle, out.rows, out.obs, probe)
            if on_step is not None:
                on_step(kc, out.rows[:N])
            if policy is not None:
                # the kernel's held forces and clip flags (it clips, once); |clip(a)| = 1
                # exactly when |a| >= 1
                force = out.rows["u"][:N].copy()
                if avg:
                    n_ctrl += 1
                    sum_u2 += force * force
                    n_lim += np.abs(actions[:N]) >= 1.0
                    n_clip += out.rows["saturated"][:N]
                    np.maximum(u_abs_max, np.abs(force), out=u_abs_max)
            if record and avg:
                lo = (k - transient) * spp + kin * nsub
                u_traj[lo:lo + nsub] = force
            if bar is not None and kin == m - 1:
                bar.update(1)
    finally:
        if bar is not None:
            bar.close()
    x, v = state.x[:N].copy(), state.v[:N].copy()
    traj = None
    if record:
        probe.traj_x[-1] = x
        probe.traj_v[-1] = v
        u_traj[-1] = force
        traj = np.stack([probe.traj_x, probe.traj_v])
    run = Run(logs=probe.logs, sx=probe.strobe_x, sv=probe.strobe_v, x_min=probe.x_min,
              x_max=probe.x_max, h=np.full(N, h), n_avg_steps=navg, renorm_every=R, x=x, v=v,
              traj=traj, u_traj=u_traj)
    if policy is not None and n_ctrl:
        run.u_rms = np.sqrt(sum_u2 / n_ctrl)
        run.at_limit = n_lim / n_ctrl
        run.clipped = n_clip / n_ctrl
        run.u_abs_max = u_abs_max
    else:
        z = np.zeros(N)
        run.u_rms, run.at_limit, run.clipped, run.u_abs_max = z, z.copy(), z.copy(), z.copy()
    return run
