"""Tasks of DoubleWell-v0: observations, rewards, termination, shaping and safety cost.

Numba kernels shared by :class:`dwo_env.env.DoubleWellEnv` and
:class:`dwo_env.vector_env.DoubleWellVectorEnv`: the single env calls the scalar kernel
:func:`step_packed`, the vector env the batched RK4 kernel of :mod:`dwo_env.dynamics` followed by
:func:`post_step_batch`. The step kernels update the state, the delay buffer and their output
arrays in place; both evaluate the same inline function :func:`_post` (reward, cost,
termination: no side effects), so the two envs cannot drift apart (they agree bitwise; tested).

Tasks
-----
``suppress`` (code 0)
    Turn chaotic motion into regular (period-1) motion with little control. The observation
    carries the state one forcing period ago, ``(x(t-T), v(t-T))``, and the reward is

        r = -((x - x(t-T))^2 + (v - v(t-T))^2) / x_scale^2 - effort_weight * a^2

    where ``a = u/u_max`` is the normalized action and ``x_scale`` the homoclinic excursion
    ``x_max`` (1 when the system has no double well). Before one period has elapsed the delayed
    state is the initial state.
``jump`` (code 1)
    Drive the oscillator into the commanded well ``target`` in {-1, +1} (in the observation)
    and keep it there; the command flips every ``command_periods`` forcing periods. Reward

        r = 1[sgn(x) = target and H(x, v) < 0] - guide_weight * (x/x_b - target)^2 - w * a^2

    with ``x_b`` the well bottom (1 when the system has no double well) and ``H`` the
    unperturbed energy (the barrier top is H = 0): the first term pays for being captured in
    the target well, the second (off by default) is a positional guide toward it. The effort
    weight ``w`` is ``effort_weight``, or ``hold_effort_weight`` (default: the same) for a step
    that ends captured in the target well: holding can be priced apart from switching. The guide
    has a trap: with ``u_max`` below the largest static restoring force, leaning statically
    toward the barrier pays more than swinging (pumping energy); the energy-based shaping
    (``shaping=True``) rewards the swing instead.

Shaping (``shaping`` kwarg, off by default: a potential-based term built from the Melnikov scales)
and the safety cost (``info["cost"]``) live here too; their formulas are in
:class:`dwo_env.env.DoubleWellEnv`'s docstring. Termination (both tasks): ``|x| > x_bound``
or ``|v| > v_bound`` ("out_of_bounds") or a non-finite state ("non_finite"), with reward
``-termination_penalty``; a non-finite state is never reported (the last finite one is).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .dynamics import _rk4, sgnpow

__all__ = [
    "TASKS",
    "TASK_DEFAULTS",
    "OBS_DIM",
    "TERMINATION_REASONS",
    "step_packed",
    "pack_cfg",
    "post_step_batch",
    "reset_batch",
    "write_obs",
    "pre_step_batch",
    "draw_initial",
    "target_at",
    "energy_batch",
    "energy_rows",
]

TASKS = {"suppress": 0, "jump": 1}
#: Observation size per task: suppress (x, v, cos, sin, x(t-T), v(t-T)); jump (x, v, cos, sin, target).
OBS_DIM = {"suppress": 6, "jump": 5}
#: Default reward settings per task (env kwargs override them).
TASK_DEFAULTS = {
    "suppress": {"effort_weight": 0.5},
    "jump": {"effort_weight": 0.1},
}
#: Codes returned by the kernels in ``status``: 0 = running.
TERMINATION_REASONS = {1: "out_of_bounds", 2: "non_finite"}


@njit(cache=True, inline="always")
def target_at(target0, k, command_steps):
    """Commanded well after ``k`` control steps: ``target0`` flipped every ``command_steps``."""
    if (k // command_steps) % 2 == 0:
        return target0
    return -target0


@njit(cache=True, inline="always")
def _energy(x, v, delta, gamma, q, qm):
    # |x|^q = x * sgn(x)|x|^(q-1): the restoring force's fast power path (sqrt for q = 2.5)
    return 0.5 * v * v + 0.5 * delta * x * x + gamma * (x * sgnpow(x, q - 1.0, qm)) / q


@njit(cache=True)
def _energy_dominant(x, v, delta, gamma, q):
    """Signed infinity of the energy whose terms overflow with opposite signs (inf - inf).

    The term of largest magnitude (compared in logs) wins: ``v^2/2``, ``delta*x^2/2`` or
    ``gamma*|x|^q/q``. Only called where :func:`_energy` gave NaN for a finite state.
    """
    ax = abs(x)
    lx = math.log(ax) if ax > 0.0 else -math.inf
    best, sign = -math.inf, 1.0
    if v != 0.0:
        best = 2.0 * math.log(abs(v)) - math.log(2.0)
    if delta != 0.0 and lx > -math.inf:
        ld = math.log(0.5 * abs(delta)) + 2.0 * lx
        if ld > best:
            best, sign = ld, (1.0 if delta > 0.0 else -1.0)
    if gamma != 0.0 and lx > -math.inf:
        lg = math.log(abs(gamma) / q) + q * lx
        if lg > best:
            best, sign = lg, (1.0 if gamma > 0.0 else -1.0)
    return sign * math.inf


@njit(cache=True, inline="always")
def _energy_checked(x, v, delta, gamma, q, qm):
    """:func:`_energy`, never NaN for a finite state: ``inf - inf`` becomes the dominant term's
    signed infinity (the value itself is unchanged wherever it is not NaN)."""
    H = _energy(x, v, delta, gamma, q, qm)
    if H != H:
        H = _energy_dominant(x, v, delta, gamma, q)
    return H


@njit(cache=True, inline="always")
def _clip(y, hi):
    return min(max(y, -hi), hi)


#: Layout of the task-scale array ``sc`` shared by both kernels (see :func:`pack_scales`).
SC_FIELDS = ("x_scale", "x_b", "effort_w", "x_bound", "v_bound", "penalty", "V_b", "x_max",
             "safety", "shape_w", "shape_gamma", "guide_w", "hold_effort_w")


@njit(cache=True, inline="always")
def _potential_phi(task, x, v, H, target, sc):
    """Shaping potential Phi(s) (see module docstring); 0 when shaping is off."""
    w = sc[9]
    V_b = sc[6]
    if w == 0.0 or V_b >= 0.0:
        return 0.0
    depth = min(max((H - V_b) / (-V_b), 0.0), 1.0)  # 0 at the well bottom, 1 at the barrier top
    if task == 0:
        return -w * (1.0 - abs(H) / (-V_b)) if abs(H) < -V_b else 0.0
    if x * target > 0.0:
        return w * (2.0 - depth)
    return w * depth


@njit(cache=True, inline="always")
def _post(task, x_old, v_old, x, v, xd, vd, target, target_new, a, delta, gamma, q, qm, sc):
    """Reward, energy, safety cost and status after a step from (x_old, v_old) to (x, v).

    Returns ``(x, v, H, reward, cost, status)`` with a non-finite state replaced by the old one.
    """
    x_scale, x_b, effort_w, x_bound, v_bound, penalty = sc[0], sc[1], sc[2], sc[3], sc[4], sc[5]
    status = 0
    if not (math.isfinite(x) and math.isfinite(v)):
        status = 2
        x = x_old
        v = v_old
    elif abs(x) > x_bound or abs(v) > v_bound:
        status = 1
    H = _energy_checked(x, v, delta, gamma, q, qm)
    cost = 0.0
    if sc[8] != 0.0:
        if task == 0:
            # suppress: unsafe = out of the potential well (above the separatrix energy H = 0,
            # or beyond the homoclinic excursion)
            cost = 1.0 if (H >= 0.0 or abs(x) > sc[7]) else 0.0
        else:
            # jump: crossing the barrier is the job; unsafe = beyond the homoclinic excursion
            cost = 1.0 if abs(x) > sc[7] else 0.0
    if status != 0:
        return x, v, H, -penalty, 1.0 if sc[8] != 0.0 else 0.0, status
    if task == 0:
        dx = x - xd
        dv = v - vd
        r = -(dx * dx + dv * dv) / (x_scale * x_scale) - effort_w * a * a
    else:
        inside = 1.0 if (x * target > 0.0 and H < 0.0) else 0.0
        e = x / x_b - target
        w = sc[12] if inside == 1.0 else effort_w
        r = inside - sc[11] * e * e - w * a * a
    if sc[9] != 0.0:
        H_old = _energy_checked(x_old, v_old, delta, gamma, q, qm)
        r += sc[10] * _potential_phi(task, x, v, H, target_new, sc) - \
            _potential_phi(task, x_old, v_old, H_old, target, sc)
    return x, v, H, r, cost, status


# Layout of the packed arrays of the single-env kernel (one call per env step: few arguments
# keep numba's dispatch cheap).
#: cfg = [task, u_max, h, substeps, command_steps, pm, qm, alpha, p, q, delta, gamma, mu, omega,
#:        *sc] (sc: see SC_FIELDS)
CFG_LEN = 14 + len(SC_FIELDS)
#: state = [x, v, c, s, k, target0]
STATE_LEN = 6


def pack_cfg(settings, P, pm, qm) -> np.ndarray:
    """The ``cfg`` array of :func:`step_packed` for validated env settings."""
    st = settings
    head = [TASKS[st.task], st.u_max, st.h, st.substeps, st.command_steps, pm, qm]
    cfg = np.concatenate([np.array(head, dtype=np.float64), P, pack_scales(st)])
    assert cfg.shape == (CFG_LEN,)
    return cfg


def pack_scales(settings) -> np.ndarray:
    """The task-scale array ``sc`` (fields SC_FIELDS) for validated env settings."""
    st = settings
    P = st.params
    dw = P.is_double_well
    V_b = float(P.potential(P.well_bottom)) if dw else 0.0
    x_max = P.x_max if dw else np.inf
    vals = {"x_scale": st.x_scale, "x_b": st.x_b, "effort_w": st.effort, "x_bound": st.x_bound,
            "v_bound": st.v_bound, "penalty": st.termination_penalty, "V_b": V_b, "x_max": x_max,
            "safety": 1.0 if dw else 0.0, "shape_w": st.shaping_weight if st.shaping else 0.0,
            "shape_gamma": st.shaping_gamma, "guide_w": st.guide_weight,
            "hold_effort_w": st.hold_effort}
    return np.array([vals[k] for k in SC_FIELDS], dtype=np.float64)


@njit(cache=True)
def step_packed(a, state, cfg, buf):
    """One control step of one env (``n`` RK4 substeps with u = u_max*a held, then the task).

    ``state`` (see STATE_LEN) is advanced in place (the forcing phase by the RK4 kernel's
    rotations, as in the batched kernel). ``buf`` (shape (2, control steps per period)) holds the last period of
    states (x in row 0, v in row 1), updated in place.

    Returns ``(obs, x, v, reward, H, cost, status, target)`` with ``obs`` float32 (clipped to
    the space).
    """
    task = int(cfg[0])
    u_max, h, n = cfg[1], cfg[2], int(cfg[3])
    command_steps, pm, qm = int(cfg[4]), int(cfg[5]), int(cfg[6])
    alpha, p, q, delta, gamma, mu, w = cfg[7], cfg[8], cfg[9], cfg[10], cfg[11], cfg[12], cfg[13]
    sc = cfg[14:]
    x_bound, v_bound = sc[3], sc[4]
    x, v, c, s, k, target0 = state[0], state[1], state[2], state[3], int(state[4]), state[5]
    ch = math.cos(0.5 * w * h)
    sh = math.sin(0.5 * w * h)
    u = u_max * a
    xn, vn, cn, sn = x, v, c, s
    for _ in range(n):
        xn, vn, cn, sn = _rk4(xn, vn, cn, sn, u, h, ch, sh, alpha, p, q - 1.0, delta, gamma, mu, pm, qm)
    m = buf.shape[1]
    j = (k + 1) % m
    xd = buf[0, j]
    vd = buf[1, j]
    tg = target_at(target0, k, command_steps)
    tg_new = target_at(target0, k + 1, command_steps)
    xn, vn, H, r, cost, status = _post(task, x, v, xn, vn, xd, vd, tg, tg_new, a, delta, gamma, q, qm, sc)
    buf[0, j] = xn
    buf[1, j] = vn
    c2 = cn
    s2 = sn
    state[0] = xn
    state[1] = vn
    state[2] = c2
    state[3] = s2
    state[4] = k + 1
    tg = tg_new
    obs = np.empty(6 if task == 0 else 5, dtype=np.float32)
    obs[0] = _clip(xn, x_bound)
    obs[1] = _clip(vn, v_bound)
    obs[2] = _clip(c2, 1.0)
    obs[3] = _clip(s2, 1.0)
    if task == 0:
        obs[4] = _clip(xd, x_bound)
        obs[5] = _clip(vd, v_bound)
    else:
        obs[4] = tg
    return obs, xn, vn, r, H, cost, status, tg


@njit(cache=True)
def energy_rows(x, v, Pn, qmn):
    """``H(x_i, v_i)`` with per-env parameter rows ``Pn`` (N, 7) and modes ``qmn`` (N,)."""
    out = np.empty(x.shape[0])
    for i in range(x.shape[0]):
        out[i] = _energy_checked(x[i], v[i], Pn[i, 3], Pn[i, 4], Pn[i, 2], qmn[i])
    return out


@njit(cache=True)
def energy_batch(x, v, delta, gamma, q, qm):
    """``H(x_i, v_i)`` for arrays (same operations as the step kernels; ``qm`` the power mode of q - 1)."""
    out = np.empty(x.shape[0])
    for i in range(x.shape[0]):
        out[i] = _energy_checked(x[i], v[i], delta, gamma, q, qm)
    return out


@njit(cache=True)
def write_obs(task, x, v, c, s, xd, vd, target, x_bound, v_bound, out):
    """Fill the float32 observation rows ``out[i]`` (clipped to the observation space)."""
    for i in range(x.shape[0]):
        out[i, 0] = _clip(x[i], x_bound)
        out[i, 1] = _clip(v[i], v_bound)
        out[i, 2] = _clip(c[i], 1.0)
        out[i, 3] = _clip(s[i], 1.0)
        if task == 0:
            out[i, 4] = _clip(xd[i], x_bound)
            out[i, 5] = _clip(vd[i], v_bound)
        else:
            out[i, 4] = target[i]


@njit(cache=True)
def pre_step_batch(actions, u_max, x, v, x_old, v_old, a, u, sat):
    """Clip the ``(N, 1)`` actions into ``a``, ``u = u_max*a``, ``sat``; copy the state.

    Returns the number of non-finite actions (the caller raises if it is not 0).
    """
    bad = 0
    for i in range(x.shape[0]):
        ai = actions[i, 0]
        if not math.isfinite(ai):
            bad += 1
        s = ai > 1.0 or ai < -1.0
        ai = min(max(ai, -1.0), 1.0)
        a[i] = ai
        u[i] = u_max * ai
        sat[i] = s
        x_old[i] = x[i]
        v_old[i] = v[i]
    return bad


@njit(cache=True)
def post_step_batch(task, x_old, v_old, x, v, c, s, k, a, Pn, qmn, buf_x, buf_v, target0, t0, dt,
                    command_steps, scn, H_out, r_out, cost_out, status_out, target_out, obs_out,
                    t_out, well_out):
    """Task part of a vector-env step, after the batched RK4 kernel moved ``x, v, c, s`` in place.

    Per-env rows: ``Pn`` (N, 7) parameters, ``qmn`` (N,) power modes of q - 1, ``scn`` (N, len
    SC_FIELDS) task scales (rows differ only with domain randomization). ``k`` (control steps
    since reset) is incremented; ``buf_x, buf_v`` have shape ``(control_steps_per_period, N)``.
    Fills energy, reward, status, the new target, the observations (first OBS_DIM columns), the
    time and the well (sgn x).
    """
    m = buf_x.shape[0]
    for i in range(x.shape[0]):
        delta, gamma, q, qm = Pn[i, 3], Pn[i, 4], Pn[i, 2], qmn[i]
        sc = scn[i]
        x_bound, v_bound = sc[3], sc[4]
        ki = k[i]
        j = (ki + 1) % m
        xd = buf_x[j, i]
        vd = buf_v[j, i]
        tg = target_at(target0[i], ki, command_steps)
        tg_new = target_at(target0[i], ki + 1, command_steps)
        xn, vn, H, r, cost, st = _post(task, x_old[i], v_old[i], x[i], v[i], xd, vd, tg, tg_new,
                                       a[i], delta, gamma, q, qm, sc)
        x[i] = xn
        v[i] = vn
        buf_x[j, i] = xn
        buf_v[j, i] = vn
        k[i] = ki + 1
        tg = tg_new
        H_out[i] = H
        r_out[i] = r
        cost_out[i] = cost
        status_out[i] = st
        target_out[i] = tg
        t_out[i] = t0[i] + (ki + 1) * dt
        well_out[i] = (xn > 0.0) - (xn < 0.0)
        obs_out[i, 0] = _clip(xn, x_bound)
        obs_out[i, 1] = _clip(vn, v_bound)
        obs_out[i, 2] = _clip(c[i], 1.0)
        obs_out[i, 3] = _clip(s[i], 1.0)
        if task == 0:
            obs_out[i, 4] = _clip(xd, x_bound)
            obs_out[i, 5] = _clip(vd, v_bound)
        else:
            obs_out[i, 4] = tg


def draw_initial(rng: np.random.Generator, init_x: float, init_v: float):
    """Initial ``(x0, v0, target0)``: x0 ~ U(-init_x, init_x), v0 ~ U(-init_v, init_v), target ±1.

    One generator per env, always three draws in this order, so single and vector envs seeded
    alike start alike whatever the options override.
    """
    x0 = rng.uniform(-init_x, init_x)
    v0 = rng.uniform(-init_v, init_v)
    target0 = 1.0 if rng.random() < 0.5 else -1.0
    return float(x0), float(v0), target0


def reset_batch(idx, x0, v0, t0, omega, x, v, c, s, k, buf_x, buf_v):
    """Put envs ``idx`` at ``(x0, v0)`` at time ``t0`` (arrays over ``idx``), in place."""
    x[idx] = x0
    v[idx] = v0
    # math.cos/sin of the Python float product, as the single env (NumPy's own cos/sin may
    # round differently in the last bit)
    c[idx] = [math.cos(omega * float(t)) for t in np.atleast_1d(t0)]
    s[idx] = [math.sin(omega * float(t)) for t in np.atleast_1d(t0)]
    k[idx] = 0
    buf_x[:, idx] = x0
    buf_v[:, idx] = v0
