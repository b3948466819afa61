"""Python drivers of the chaos diagnostics (private). The public functions (lyapunov.py,
poincare.py, bifurcation.py, basins.py, sweep.py) validate their arguments with
:mod:`analysis._checks` and run one of two drivers: :func:`run_open` (lanes, no policy, all in
numba) or :func:`run_closed` (a Python loop over control steps: one batched policy call, then one
numba call that integrates the interval for all lanes). Both return an
:class:`analysis._results.Run` and show a progress bar on long runs.
"""

from __future__ import annotations

import math
import warnings

import numpy as np

from dwo_env.params import OscillatorParams

from ._checks import DEFAULT_DIR
from ._lanes import control_kernel, lanes_kernel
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
        step_consts = (h, chv, shv, dhv, dchv, dshv)
    else:
        step_consts = (float(h[0]), float(chv[0]), float(shv[0]), float(dhv[0]), float(dchv[0]),
               float(dshv[0]))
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
    float_args = (math.cos(anchor), math.sin(anchor), float(d0), DEFAULT_DIR, DEFAULT_DIR)
    qe = lp.q - 1.0
    try:
        k = 0
        while k < total:
            nper = min(chunk, total - k)
            int_args = (k * spp, nper, spp, R, transient, ktot, nsec)
            kern(x, v, xp, vp, lp.alpha, lp.p, qe, lp.delta, lp.gamma, lp.mu, step_consts,
                 float_args, int_args, logs, sx, sv, xmin, xmax, block)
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


def run_closed(params: OscillatorParams, x0: np.ndarray, v0: np.ndarray, *, transient: int,
               periods: int, spp: int, policy, control, lyap: bool, d0: float = 1e-4,
               R: int | None = None, dirc=None, dirs=None, n_strobe: int = 0, nsec: int = 0,
               frac: float = 0.0, record: bool = False, progress=None,
               desc: str = "closed loop") -> Run:
    """Closed loop with zero-order hold, as the env: a Python loop over control steps.

    ``policy`` (normalized actions, or None for u = 0) is called once per control step on the
    float32 observations of all reference lanes and (if ``lyap``) their companions; the force
    ``u = u_max*clip(a, -1, 1)`` is held over the ``spp/control_steps_per_period`` RK4 steps of
    the interval. ``control`` is a :class:`analysis.policies.ControlSettings`.
    """
    from dwo_env import core, tasks
    from dwo_env.dynamics import modes

    m = control.control_steps_per_period
    if spp % m:
        raise ValueError(f"steps_per_period={spp} must be a multiple of control_steps_per_period={m} "
                         "(each control interval is integrated by a whole number of RK4 steps)")
    nsub = spp // m
    R = spp if R is None else R
    N = x0.shape[0]
    P = params.as_array()
    pm, qm = modes(P)
    T = params.period
    h = T / spp
    w = params.omega
    states = np.zeros((4, N))  # x, v, xp, vp
    states[0] = x0
    states[1] = v0
    if lyap:
        dc = np.full(N, DEFAULT_DIR) if dirc is None else dirc
        ds = np.full(N, DEFAULT_DIR) if dirs is None else dirs
        states[2] = x0 + d0 * dc
        states[3] = v0 + d0 * ds
    forces = np.zeros((2, N))  # reference, companion
    delay_buf = np.empty((4, m, N))
    for r in range(4):
        delay_buf[r] = states[r]
    task_code = tasks.TASKS[control.task]
    rows = 2 * N if lyap else N
    obs = np.empty((rows, tasks.OBS_DIM[control.task]), dtype=np.float32)
    target0 = float(control.target_well)
    cs = control.command_steps

    def target_at(k):  # the env's command schedule
        return tasks.target_at(target0, k, cs)

    xs0 = np.concatenate([states[0], states[2]]) if lyap else states[0].copy()
    vs0 = np.concatenate([states[1], states[3]]) if lyap else states[1].copy()
    core.write_observations(task_code, xs0, vs0, np.ones(rows), np.zeros(rows), xs0, vs0,
                    np.full(rows, target_at(0)), control.x_bound, control.v_bound, obs)
    dh = frac * h
    # the kernel's constant scalars, in its argument order (see control_kernel)
    consts = (float(P[0]), float(P[1]), float(P[2]) - 1.0, float(P[3]), float(P[4]), float(P[5]),
              float(h), math.cos(0.5 * w * h), math.sin(0.5 * w * h),
              float(dh), math.cos(0.5 * w * dh), math.sin(0.5 * w * dh),
              float(d0), DEFAULT_DIR, DEFAULT_DIR, 1.0, 0.0,
              float(control.x_bound), float(control.v_bound))
    schedule = (int(R), transient * spp, (transient + periods) * spp, nsub, int(task_code))
    navg = periods * spp
    logs = np.zeros((n_logs(navg, R) if lyap else 0, N))
    strobe = np.zeros((2, n_strobe, N))
    x_range = np.empty((2, N))  # running min, max of x
    x_range[0] = math.inf
    x_range[1] = -math.inf
    n_rec = navg + 1 if record else 0
    traj = np.zeros((2, n_rec, N))
    u_traj = np.zeros((n_rec, N)) if record else None
    kern = control_kernel(pm, qm, bool(lyap))
    u_max = float(control.u_max)
    sum_u2 = np.zeros(N)
    n_lim = np.zeros(N)
    n_clip = np.zeros(N)
    u_abs_max = np.zeros(N)
    n_ctrl = 0
    sec_interval, jsec = divmod(nsec, nsub)
    total = transient + periods
    est = total * m * (2e-5 + (2 * N if lyap else N) * nsub * _STEP_COST)
    bar = _progress_bar(progress, est, total, desc)
    try:
        for kc in range(total * m):
            k, kin = divmod(kc, m)
            if kin == 0:
                c, s = 1.0, 0.0
            if kc == transient * m:
                x_range[0] = math.inf
                x_range[1] = -math.inf
            avg = k >= transient
            if policy is not None:
                a = _actions(policy, obs)
                ac = np.clip(a, -1.0, 1.0)
                forces[0] = u_max * ac[:N]
                if lyap:
                    forces[1] = u_max * ac[N:]
                if avg:
                    n_ctrl += 1
                    sum_u2 += forces[0] * forces[0]
                    n_lim += np.abs(ac[:N]) >= 1.0
                    n_clip += np.abs(a[:N]) > 1.0
                    np.maximum(u_abs_max, np.abs(forces[0]), out=u_abs_max)
            row = k - transient
            if kin == sec_interval and 0 <= row < n_strobe:
                sec_step, sec_row = jsec, row
            else:
                sec_step, sec_row = -1, 0
            if record and avg:
                trow = row * spp + kin * nsub
                u_traj[row * spp + kin * nsub: row * spp + (kin + 1) * nsub] = forces[0]
            else:
                trow = -1
            period_end = 1 if kin == m - 1 else 0
            c, s = kern(states, forces, delay_buf, logs, strobe, x_range, traj, obs, *consts,
                        c, s, target_at(kc + 1), kc * nsub, kc, sec_step, sec_row, trow,
                        period_end, *schedule)
            if bar is not None and kin == m - 1:
                bar.update(1)
    finally:
        if bar is not None:
            bar.close()
    if record:
        traj[0, -1] = states[0]
        traj[1, -1] = states[1]
        u_traj[-1] = forces[0]
    run = Run(logs=logs, sx=strobe[0], sv=strobe[1], x_min=x_range[0], x_max=x_range[1],
              h=np.full(N, h), n_avg_steps=navg, renorm_every=R, x=states[0].copy(),
              v=states[1].copy(),
              traj=traj if record else None, u_traj=u_traj)
    if policy is not None and n_ctrl:
        run.u_rms = np.sqrt(sum_u2 / n_ctrl)
        run.at_limit = n_lim / n_ctrl
        run.clipped = n_clip / n_ctrl
        run.u_abs_max = u_abs_max
    else:
        z = np.zeros(N)
        run.u_rms, run.at_limit, run.clipped, run.u_abs_max = z, z.copy(), z.copy(), z.copy()
    return run
