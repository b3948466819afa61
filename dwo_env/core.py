"""The stepping core: named records and the one closed-loop step kernel of every env.

One control step of the controlled oscillator, for ``N`` rows at once, is
[`closed_loop_kernel`][dwo_env.core.closed_loop_kernel]'s kernel::

    closed_loop_step(actions, physics, task, state, rows, obs)

in four steps, each written once: [`_hold`][dwo_env.core] clips the normalized actions to [-1, 1] and
holds the force ``u = u_max*a``; step 2, written in the kernel factory, takes ``task.substeps``
RK4 steps under that zero-order hold (the RK4 loop of [`dwo_env.dynamics`][dwo_env.dynamics], rows innermost
so LLVM vectorises it); [`_energies`][dwo_env.core] computes H(x, v); [`_finish`][dwo_env.core] updates the delay ring
buffer and writes, for every row, the observation ([`_observation_row`][dwo_env.core], the one place an
observation is written), reward, energy, safety cost and termination status
([`dwo_env.tasks.reward_cost_status`][dwo_env.tasks.reward_cost_status]).

* [`dwo_env.env.DoubleWellEnv`][dwo_env.env.DoubleWellEnv] calls it with N = 1,
* [`dwo_env.vector_env.DoubleWellVectorEnv`][dwo_env.vector_env.DoubleWellVectorEnv] with N = ``num_envs``,
* the closed-loop diagnostics (`analysis._drivers.run_closed`) with 2N rows (references
  and Lyapunov companions), ``task.terminate = 0`` and the probed variant of step 2
  ([`dwo_env.probe`][dwo_env.probe]: section samples, trajectory, renormalisation between substeps),

so the three share one step's code. The two envs agree bitwise; the diagnostics follow the
env's trajectory to rounding only (their RK4 step is ``T/steps_per_period`` and they re-anchor
the forcing phase at every period end, see [`dwo_env.probe`][dwo_env.probe]: ~1e-15 per
period; tested). With ``task.terminate = 0`` a row that leaves the box or
overflows keeps integrating (no termination, no penalty), the setting for diagnostics.

Records
-------
``physics``: a structured array of [`PHYSICS_DTYPE`][dwo_env.core] (the oscillator constants and the
power modes of p and q - 1, see [`dwo_env.dynamics.power_mode`][dwo_env.dynamics.power_mode]), one row shared by all
rows of the state, or one row per state row (domain randomization: ``per_row`` kernels).
``task``: a structured array of [`TASK_DTYPE`][dwo_env.core] (task code, control grid, reward weights,
scales and bounds), with the same row convention as ``physics``.
``state``: [`BatchState`][dwo_env.core.BatchState], a named tuple of arrays, one entry per row (structure of
arrays, the layout the SIMD loop needs), plus the ring buffers of the last period.
``out``: [`StepOutput`][dwo_env.core.StepOutput], the arrays the kernel fills.

Structured arrays cost one argument each at numba's dispatch, named tuples one per field;
the envs call the compiled entry point directly ([`entry_point`][dwo_env.core.entry_point]), which skips numba's
per-call typing of the arguments (their types are fixed when the env is built).
"""

from __future__ import annotations

import functools
import math
from typing import NamedTuple

import numpy as np
from numba import njit, types
from numba.experimental import structref

from .dynamics import _batch_loop, _batch_loop_shared_phase, _rk4
from .probe import integrate_probed
from .tasks import OBS_DIM, TASKS, _energy, _energy_checked, reward_cost_status

__all__ = [
    "PHYSICS_DTYPE",
    "TASK_DTYPE",
    "BatchState",
    "StepOutput",
    "physics_record",
    "task_record",
    "new_state",
    "state_handle",
    "STEP_DTYPE",
    "new_output",
    "closed_loop_kernel",
    "entry_point",
    "observe",
    "energy",
    "reset_rows",
]

#: One row of oscillator constants; ``p_mode``/``q_mode`` select the power fast paths of
#: ``sgn(v)|v|^p`` and ``sgn(x)|x|^(q-1)`` (:func:`dwo_env.dynamics.power_mode`).
PHYSICS_DTYPE = np.dtype([
    ("alpha", "f8"), ("p", "f8"), ("q", "f8"), ("delta", "f8"), ("gamma", "f8"), ("mu", "f8"),
    ("omega", "f8"), ("p_mode", "i8"), ("q_mode", "i8"),
])

#: One row of task settings (see :class:`dwo_env.env.DoubleWellEnv` for their meaning).
TASK_DTYPE = np.dtype([
    ("task", "i8"),                 # TASKS code: 0 suppress, 1 jump
    ("terminate", "i8"),            # 1: stop rows out of the box / non-finite (envs); 0: never
    ("u_max", "f8"),                # force of a = 1
    ("h", "f8"),                    # RK4 step
    ("substeps", "i8"),             # RK4 steps per control step
    ("dt", "f8"),                   # control interval substeps*h
    ("command_steps", "i8"),        # jump: control steps between command flips
    ("max_steps", "i8"),            # truncation after this many control steps
    ("x_scale", "f8"),              # suppress: length scale of the reward (x_max or 1)
    ("well_bottom", "f8"),          # jump: |x| of the well bottom (or 1)
    ("effort_weight", "f8"),
    ("hold_effort_weight", "f8"),   # jump: effort weight of a step ending captured
    ("guide_weight", "f8"),         # jump: positional guide
    ("x_bound", "f8"),
    ("v_bound", "f8"),
    ("termination_penalty", "f8"),
    ("well_energy", "f8"),          # H at the well bottom (< 0; 0 without a double well)
    ("x_max", "f8"),                # homoclinic excursion (inf without a double well)
    ("safety", "i8"),               # 1: report the safety cost (double well only)
    ("shaping_weight", "f8"),       # 0: no shaping
    ("shaping_gamma", "f8"),
])


class BatchState(NamedTuple):
    """State of ``N`` rows (structure of arrays), advanced in place by the step kernel."""

    x: np.ndarray         #: (N,) float64 displacement
    v: np.ndarray         #: (N,) float64 velocity
    c: np.ndarray         #: (N,) float64 forcing phase cos(omega*t), advanced by rotation
    s: np.ndarray         #: (N,) float64 forcing phase sin(omega*t)
    k: np.ndarray         #: (N,) int64 control steps since the row's reset
    t0: np.ndarray        #: (N,) float64 time of the row's reset
    target: np.ndarray    #: (N,) float64 commanded well now (jump), +1 or -1
    since_flip: np.ndarray  #: (N,) int64 control steps since the command last flipped, k % command_steps
    ring: np.ndarray      #: (N,) int64 ring-buffer slot of the current state, k % m
    buf_x: np.ndarray     #: (m, N) float64 ring buffer of x over the last period (m steps)
    buf_v: np.ndarray     #: (m, N) float64 ring buffer of v


@structref.register
class BatchStateType(types.StructRef):
    """Numba type of [`BatchStateHandle`][dwo_env.core.BatchStateHandle] (fields as [`BatchState`][dwo_env.core.BatchState])."""

    def preprocess_fields(self, fields):
        return tuple((name, types.unliteral(typ)) for name, typ in fields)


class BatchStateHandle(structref.StructRefProxy):
    """The kernel's handle of a [`BatchState`][dwo_env.core.BatchState]: one object holding the same arrays.

    Numba unboxes it as one pointer (a named tuple costs one unboxing per array: ~9 per call);
    the arrays are shared, so Python reads and resets the state through the
    [`BatchState`][dwo_env.core.BatchState] and the kernel sees the change.
    """


#: Work space of the step kernel, held by the handle next to the state (allocated once: four
#: allocations per call cost more than the whole step of a single env): the held force, the
#: state before the step and the energies before their NaN check.
WORK_FIELDS = ("work_u", "work_x_prev", "work_v_prev", "work_energy")

structref.define_proxy(BatchStateHandle, BatchStateType, list(BatchState._fields) + list(WORK_FIELDS))


def state_handle(state: BatchState) -> BatchStateHandle:
    """The kernel handle of ``state`` (same arrays; see [`BatchStateHandle`][dwo_env.core.BatchStateHandle]) with the
    kernel's work space ([`WORK_FIELDS`][dwo_env.core])."""
    n = state.x.shape[0]
    return BatchStateHandle(*state, *(np.empty(n) for _ in WORK_FIELDS))


#: One row of step results, filled by the step kernel (the observation is a separate float32
#: array of shape (N, OBS_DIM[task]), clipped to the observation box).
STEP_DTYPE = np.dtype([
    ("reward", "f8"),
    ("energy", "f8"),      # unperturbed energy H(x, v) after the step
    ("cost", "f8"),        # safety cost
    ("u", "f8"),           # force held over the step, u_max*clip(a, -1, 1)
    ("saturated", "?"),    # the action was outside [-1, 1]
    ("status", "i8"),      # 0 running, 1 out of bounds, 2 non-finite (TERMINATION_REASONS)
    ("target", "f8"),      # commanded well after the step (jump)
    ("x", "f8"),           # state after the step
    ("v", "f8"),
    ("t", "f8"),           # time after the step, t0 + k*dt
    ("well", "i8"),        # sgn(x) after the step
    ("in_well", "?"),      # H < 0 (below the barrier top)
    ("terminated", "?"),   # status != 0
    ("truncated", "?"),    # k >= max_steps
])


class StepOutput(NamedTuple):
    """What the step kernel fills: ``rows`` (N,) [`STEP_DTYPE`][dwo_env.core] and ``obs`` (N, obs_dim)."""

    rows: np.ndarray
    obs: np.ndarray


# ----------------------------------------------------------------------------- records
def physics_record(params, rows: int = 1) -> np.ndarray:
    """A [`PHYSICS_DTYPE`][dwo_env.core] array of ``rows`` copies of ``params`` (OscillatorParams)."""
    from .dynamics import power_mode

    rec = np.zeros(rows, dtype=PHYSICS_DTYPE)
    set_physics_row(rec, slice(None), params)
    rec["p_mode"] = power_mode(float(params.p))
    rec["q_mode"] = power_mode(float(params.q) - 1.0)
    return rec


def set_physics_row(rec: np.ndarray, i, params) -> None:
    """Write ``params`` into row(s) ``i`` of a physics record (modes included)."""
    from .dynamics import power_mode

    for name in ("alpha", "p", "q", "delta", "gamma", "mu", "omega"):
        rec[name][i] = float(getattr(params, name))
    rec["p_mode"][i] = power_mode(float(params.p))
    rec["q_mode"][i] = power_mode(float(params.q) - 1.0)


def task_record(settings, rows: int = 1, *, terminate: bool = True) -> np.ndarray:
    """A [`TASK_DTYPE`][dwo_env.core] array of ``rows`` copies for validated env settings."""
    rec = np.zeros(rows, dtype=TASK_DTYPE)
    set_task_row(rec, slice(None), settings, terminate=terminate)
    return rec


def set_task_row(rec: np.ndarray, i, settings, *, terminate: bool = True) -> None:
    """Write the task settings of ``settings`` (its ``params`` give the scales) into row(s) ``i``."""
    st = settings
    P = st.params
    dw = P.is_double_well
    vals = {
        "task": TASKS[st.task], "terminate": 1 if terminate else 0, "u_max": st.u_max, "h": st.h,
        "substeps": st.substeps, "dt": st.dt, "command_steps": st.command_steps,
        "max_steps": st.max_steps,
        "x_scale": st.x_scale, "well_bottom": st.x_b, "effort_weight": st.effort,
        "hold_effort_weight": st.hold_effort, "guide_weight": st.guide_weight,
        "x_bound": st.x_bound, "v_bound": st.v_bound,
        "termination_penalty": st.termination_penalty,
        "well_energy": float(P.potential(P.well_bottom)) if dw else 0.0,
        "x_max": P.x_max if dw else np.inf, "safety": 1 if dw else 0,
        "shaping_weight": st.shaping_weight if st.shaping else 0.0,
        "shaping_gamma": st.shaping_gamma,
    }
    for name in TASK_DTYPE.names:
        rec[name][i] = vals[name]


def new_state(rows: int, ring: int) -> BatchState:
    """Zeroed state of ``rows`` rows with a ring buffer of ``ring`` control steps (phase t = 0)."""
    i8 = np.int64
    return BatchState(np.zeros(rows), np.zeros(rows), np.ones(rows), np.zeros(rows),
                      np.zeros(rows, dtype=i8), np.zeros(rows), np.ones(rows),
                      np.zeros(rows, dtype=i8), np.zeros(rows, dtype=i8),
                      np.zeros((ring, rows)), np.zeros((ring, rows)))


def new_output(rows: int, task: str) -> StepOutput:
    """Uninitialised output arrays for ``rows`` rows of ``task``."""
    return StepOutput(np.empty(rows, dtype=STEP_DTYPE),
                      np.empty((rows, OBS_DIM[task]), dtype=np.float32))


def reset_rows(state: BatchState, idx, x0, v0, t0, target0, omega: float) -> None:
    """Put rows ``idx`` at ``(x0, v0)`` at time ``t0`` with command ``target0``, in place."""
    state.x[idx] = x0
    state.v[idx] = v0
    # math.cos/sin of the Python float product (NumPy's cos/sin may round differently in the
    # last bit): the single and the vector env start bitwise alike
    idx = np.atleast_1d(np.asarray(idx))
    ts = np.broadcast_to(np.asarray(t0, dtype=np.float64), idx.shape)
    state.c[idx] = [math.cos(omega * float(t)) for t in ts]
    state.s[idx] = [math.sin(omega * float(t)) for t in ts]
    state.k[idx] = 0
    state.t0[idx] = t0
    state.target[idx] = target0
    state.since_flip[idx] = 0
    state.ring[idx] = 0
    state.buf_x[:, idx] = x0
    state.buf_v[:, idx] = v0


# ----------------------------------------------------------------------------- kernels
@njit(cache=True, inline="always")
def _clip(y, hi):
    return min(max(y, -hi), hi)


@njit(cache=True, inline="always")
def _observation_row(obs, i, task, x, v, c, s, x_delayed, v_delayed, target, x_bound, v_bound):
    """Row ``i`` of the float32 observation, clipped to the observation box: suppress
    ``(x, v, cos, sin, x(t-T), v(t-T))``, jump ``(x, v, cos, sin, target)``."""
    obs[i, 0] = _clip(x, x_bound)
    obs[i, 1] = _clip(v, v_bound)
    obs[i, 2] = _clip(c, 1.0)
    obs[i, 3] = _clip(s, 1.0)
    if task == 0:
        obs[i, 4] = _clip(x_delayed, x_bound)
        obs[i, 5] = _clip(v_delayed, v_bound)
    else:
        obs[i, 4] = target


@njit(cache=True)
def _hold(actions, u_max, state, rows):
    """Steps 0-1 of the closed-loop step: count the non-finite actions (when there is one,
    nothing moves and the count is returned), else hold ``u = u_max*clip(a, -1, 1)`` in the
    work space, record it and whether ``a`` was clipped, and keep the state before the step."""
    n_rows = state.x.shape[0]
    bad = 0
    for i in range(n_rows):
        if not math.isfinite(actions[i]):
            bad += 1
    if bad:
        return bad
    x, v = state.x, state.v
    u = state.work_u
    x_prev = state.work_x_prev
    v_prev = state.work_v_prev
    for i in range(n_rows):
        x_prev[i] = x[i]
        v_prev[i] = v[i]
        a = actions[i]
        rows[i].saturated = a > 1.0 or a < -1.0
        u[i] = u_max * min(max(a, -1.0), 1.0)
        rows[i].u = u[i]
    return 0


@njit(cache=True, inline="always")
def _energies(physics, state, p_mode, q_mode, per_row):
    """Step 3: ``H(x, v)`` of every row into ``state.work_energy``, in a pass of its own: with
    the modes compiled in it vectorises (sqrt and the division by q are the costliest
    operations of the task part)."""
    x, v = state.x, state.v
    H_raw = state.work_energy
    if per_row or p_mode < 0:
        for i in range(x.shape[0]):
            ph = physics[i if per_row else 0]
            H_raw[i] = _energy(x[i], v[i], ph.delta, ph.gamma, ph.q, ph.q_mode)
    else:
        ph = physics[0]
        delta, gamma, q = ph.delta, ph.gamma, ph.q
        for i in range(x.shape[0]):
            H_raw[i] = _energy(x[i], v[i], delta, gamma, q, q_mode)


@njit(cache=True)
def _finish(actions, physics, task, state, rows, obs, q_mode, per_row):
    """Step 4: ring buffer, reward, cost, status and observation of every row; returns the
    kernel's result ``(0, n_done, reward, energy, cost, status, target, x, v)``: the number of
    rows that terminated or were truncated, then row 0's results."""
    tk = task[0]
    command_steps = tk.command_steps
    code = tk.task
    x, v, c, s = state.x, state.v, state.c, state.s
    x_prev, v_prev, H_raw = state.work_x_prev, state.work_v_prev, state.work_energy
    # the state's arrays as locals (one field read each, not one per row)
    k_arr, ring, target_arr, since_flip = state.k, state.ring, state.target, state.since_flip
    buf_x, buf_v, t0 = state.buf_x, state.buf_v, state.t0
    m = buf_x.shape[0]
    n_done = 0
    for i in range(x.shape[0]):
        r = i if per_row else 0
        ph = physics[r]
        tr = task[r]
        qm = q_mode if q_mode >= 0 else ph.q_mode
        k = k_arr[i]
        # the slot after the current one holds the state one period ago (counters instead
        # of k % m and k // command_steps: an integer division per row costs as much as
        # the rest of this loop)
        j = ring[i] + 1
        if j == m:
            j = 0
        ring[i] = j
        x_delayed = buf_x[j, i]
        v_delayed = buf_v[j, i]
        tg = target_arr[i]
        tg_new = tg
        since = since_flip[i] + 1
        if since == command_steps:
            since = 0
            tg_new = -tg
        since_flip[i] = since
        target_arr[i] = tg_new
        xn, vn, H, rew, cost, status = reward_cost_status(
            tr, x_prev[i], v_prev[i], x[i], v[i], H_raw[i], x_delayed, v_delayed, tg, tg_new,
            min(max(actions[i], -1.0), 1.0), ph.delta, ph.gamma, ph.q, qm)
        x[i] = xn
        v[i] = vn
        buf_x[j, i] = xn
        buf_v[j, i] = vn
        k_arr[i] = k + 1
        row = rows[i]
        row.x = xn
        row.v = vn
        row.energy = H
        row.reward = rew
        row.cost = cost
        row.status = status
        row.target = tg_new
        row.t = t0[i] + (k + 1) * tk.dt
        row.well = (xn > 0.0) - (xn < 0.0)
        row.in_well = H < 0.0
        row.terminated = status != 0
        row.truncated = k + 1 >= tk.max_steps
        if row.terminated or row.truncated:
            n_done += 1
        _observation_row(obs, i, code, xn, vn, c[i], s[i], x_delayed, v_delayed, tg_new,
                         tr.x_bound, tr.v_bound)
    r0 = rows[0]
    return 0, n_done, r0.reward, r0.energy, r0.cost, r0.status, r0.target, r0.x, r0.v


def _make_closed_loop(p_mode, q_mode, per_row, probed):
    # Closure over ints and bools only: numba compiles them as constants (the power branches
    # fold away and the shared-physics RK4 loop vectorises) and keys its on-disk cache on them.
    # p_mode = q_mode = -1: the modes are read from the physics record at run time.
    # Steps 1, 3 and 4 are the helpers above (3 inlined: the modes must be constants there for
    # SIMD; 1 and 4 plain calls, compiled once for every mode pair); the probed kernel differs
    # in step 2 only.
    if probed:
        def closed_loop_probed_step(actions, physics, task, state, rows, obs, probe):
            tk = task[0]
            bad = _hold(actions, tk.u_max, state, rows)
            if bad:
                return bad, 0, 0.0, 0.0, 0.0, 0, 0.0, 0.0, 0.0
            ph = physics[0]
            if p_mode >= 0:
                integrate_probed(state, probe, ph, tk.h, tk.substeps, p_mode, q_mode)
            else:
                integrate_probed(state, probe, ph, tk.h, tk.substeps, ph.p_mode, ph.q_mode)
            _energies(physics, state, p_mode, q_mode, False)
            return _finish(actions, physics, task, state, rows, obs, q_mode, False)
        return closed_loop_probed_step

    def closed_loop_step(actions, physics, task, state, rows, obs):
        tk = task[0]
        bad = _hold(actions, tk.u_max, state, rows)
        if bad:
            return bad, 0, 0.0, 0.0, 0.0, 0, 0.0, 0.0, 0.0
        # 2. RK4 substeps under zero-order hold, written here: the branches are on the closure's
        # constants, which numba prunes before it inlines the RK4 loops (an inline helper
        # holding all three forms doubled the cold compile time)
        h = tk.h
        substeps = tk.substeps
        x, v, c, s, u = state.x, state.v, state.c, state.s, state.work_u
        n_rows = x.shape[0]
        if per_row:
            for i in range(n_rows):
                ph = physics[i]
                w = ph.omega
                ch = math.cos(0.5 * w * h)
                sh = math.sin(0.5 * w * h)
                xi, vi, ci, si = x[i], v[i], c[i], s[i]
                for _ in range(substeps):
                    xi, vi, ci, si = _rk4(xi, vi, ci, si, u[i], h, ch, sh, ph.alpha, ph.p,
                                          ph.q - 1.0, ph.delta, ph.gamma, ph.mu, ph.p_mode,
                                          ph.q_mode)
                x[i] = xi
                v[i] = vi
                c[i] = ci
                s[i] = si
        elif p_mode < 0:  # one physics row, modes read at run time (generic kernel)
            ph = physics[0]
            ch = math.cos(0.5 * ph.omega * h)
            sh = math.sin(0.5 * ph.omega * h)
            _batch_loop(x, v, c, s, u, h, substeps, ch, sh, ph.alpha, ph.p, ph.q - 1.0,
                        ph.delta, ph.gamma, ph.mu, ph.p_mode, ph.q_mode, 0, n_rows)
        else:
            ph = physics[0]
            ch = math.cos(0.5 * ph.omega * h)
            sh = math.sin(0.5 * ph.omega * h)
            # rows in lockstep (one forcing phase: reset together, never since) share the
            # phase rotation, bitwise the same as rotating each row's copy
            c0 = c[0]
            s0 = s[0]
            shared = True
            for i in range(n_rows):
                if c[i] != c0 or s[i] != s0:
                    shared = False
                    break
            if shared:
                c1, s1 = _batch_loop_shared_phase(x, v, u, c0, s0, h, substeps, ch, sh,
                                                  ph.alpha, ph.p, ph.q - 1.0, ph.delta,
                                                  ph.gamma, ph.mu, p_mode, q_mode)
                for i in range(n_rows):
                    c[i] = c1
                    s[i] = s1
            else:
                _batch_loop(x, v, c, s, u, h, substeps, ch, sh, ph.alpha, ph.p, ph.q - 1.0,
                            ph.delta, ph.gamma, ph.mu, p_mode, q_mode, 0, n_rows)
        _energies(physics, state, p_mode, q_mode, per_row)
        return _finish(actions, physics, task, state, rows, obs, q_mode, per_row)
    return closed_loop_step


def closed_loop_kernel(p_mode: int, q_mode: int, per_row: bool = False, probed: bool = False):
    """The compiled ``closed_loop_step(actions, physics, task, state, rows, obs)`` kernel.

    ``p_mode, q_mode`` ([`dwo_env.dynamics.power_mode`][dwo_env.dynamics.power_mode] of p and q - 1) are compiled in as
    constants: the RK4 loop over the rows then has no power branches and vectorises (SIMD).
    ``per_row``: ``physics`` and ``task`` have one row per state row (domain randomization;
    the modes are read per row and the loop is not vectorised); otherwise their row 0 serves
    every state row. Every row gets exactly the floating point operations of the same step
    on its own, so a row of a batch and a single env agree bitwise.

    Arguments, all in place: ``actions`` (N,) float64 normalized actions (finite; clipped
    here), ``physics`` [`PHYSICS_DTYPE`][dwo_env.core], ``task`` [`TASK_DTYPE`][dwo_env.core], ``state`` the
    [`BatchState`][dwo_env.core.BatchState]'s kernel handle ([`state_handle`][dwo_env.core.state_handle]; advanced), ``rows`` (N,)
    [`STEP_DTYPE`][dwo_env.core] and ``obs`` (N, obs_dim) float32 (filled). Returns ``(n_bad, n_done,
    reward, energy, cost, status, target, x, v)``: the number of non-finite actions (when it
    is not 0 nothing was changed; the envs raise), of rows that terminated or were truncated,
    and row 0's results (the single env reads them from the return value: one tuple instead
    of a read of the structured row, which costs more per step).

    ``probed``: the closed-loop diagnostics' kernel, ``closed_loop_probed_step(actions, physics,
    task, state, rows, obs, probe)`` with a [`dwo_env.probe.Probe`][dwo_env.probe.Probe]: the same steps with
    the probe's records between the RK4 substeps (section, trajectory, x extremes, Lyapunov
    renormalisation) and the phase re-anchored at period ends; rows in lockstep, one
    physics row (see [`dwo_env.probe`][dwo_env.probe]).

    Mode pairs outside [`dwo_env.dynamics.SPECIALISED_MODES`][dwo_env.dynamics] (and every ``per_row``
    kernel) share one generic kernel that reads the modes from ``physics`` at run time.
    """
    from .dynamics import SPECIALISED_MODES

    if per_row and probed:
        raise ValueError("a probed kernel takes one physics row (per_row=False)")
    if per_row or (int(p_mode), int(q_mode)) not in SPECIALISED_MODES:
        return _compiled_closed_loop(-1, -1, bool(per_row), bool(probed))
    return _compiled_closed_loop(int(p_mode), int(q_mode), False, bool(probed))


@functools.lru_cache(maxsize=None)
def _compiled_closed_loop(p_mode: int, q_mode: int, per_row: bool, probed: bool):
    return njit(cache=True)(_make_closed_loop(p_mode, q_mode, per_row, probed))


def entry_point(kernel, *args):
    """``kernel`` compiled for the types of ``args``, as a callable that skips numba's dispatch.

    Numba's dispatcher types every argument at every call (a named tuple of arrays costs one
    unboxing per field); the compiled overload's entry point does not. The caller must pass arguments of
    exactly these types afterwards (the envs allocate them once).
    """
    kernel.compile(tuple(_typeof(a) for a in args))
    sig = kernel.signatures[-1]
    try:
        return kernel.overloads[sig].entry_point
    except (AttributeError, KeyError):  # pragma: no cover - numba internals moved
        return kernel


def _typeof(a):
    from numba import typeof

    return typeof(a)


@njit(cache=True)
def observe(task, state, obs, per_row):
    """Observations of rows just reset (their delayed state, the ring buffer's current slot,
    is the initial state)."""
    for i in range(state.x.shape[0]):
        tr = task[i] if per_row else task[0]
        j = state.ring[i]
        _observation_row(obs, i, tr.task, state.x[i], state.v[i], state.c[i], state.s[i],
                         state.buf_x[j, i], state.buf_v[j, i], state.target[i], tr.x_bound,
                         tr.v_bound)


@njit(cache=True)
def energy(physics, x, v, per_row):
    """``H(x_i, v_i)`` (the step kernel's operations; never NaN for a finite state)."""
    out = np.empty(x.shape[0])
    for i in range(x.shape[0]):
        ph = physics[i] if per_row else physics[0]
        out[i] = _energy_checked(x[i], v[i], ph.delta, ph.gamma, ph.q, ph.q_mode)
    return out
