"""The stepping core: named records and the one closed-loop step kernel of every env.

One control step of the controlled oscillator, for ``N`` rows at once, is
[`closed_loop_kernel`][dwo_env.core.closed_loop_kernel]'s kernel::

    closed_loop_step(actions, physics, task, state, rows, obs)

in four steps, each written once and public: [`hold`][dwo_env.core.hold] clips the normalized
actions to [-1, 1] (the one place an action is clipped) and holds the force ``u = u_max*a``;
[`dwo_env.dynamics.advance`][dwo_env.dynamics.advance], the one substep loop, takes
``task.substeps`` RK4 steps under that zero-order hold (rows innermost so LLVM vectorises it);
[`energies`][dwo_env.core.energies] computes H(x, v); [`finish`][dwo_env.core.finish] updates the
delay ring buffer and writes, for every row, the observation (`_observation_row`, the one place
an observation is written), reward, energy, safety cost, termination status
([`dwo_env.tasks.reward_cost_status`][dwo_env.tasks.reward_cost_status]), time, well and
truncation into the output row.

* [`dwo_env.env.DoubleWellEnv`][dwo_env.env.DoubleWellEnv] calls it with N = 1 and reads its
  results from row 0 (the kernel's return value),
* [`dwo_env.vector_env.DoubleWellVectorEnv`][dwo_env.vector_env.DoubleWellVectorEnv] with
  N = ``num_envs``, reading the output rows.

The closed-loop diagnostics (`analysis._probe`, driven by `analysis._drivers.run_closed`) build
their own kernel from the same public steps, with ``task.terminate = 0`` (a row that leaves the
box or overflows keeps integrating: no termination, no penalty) and their records between the
RK4 substeps; they re-anchor the forcing phase at every period end (the open-loop lanes'
convention), so they agree with the env up to that rounding of the phase (~1e-15 per period),
not bitwise.

Records
-------
``physics``: a structured array of [`PHYSICS_DTYPE`][dwo_env.dynamics] (the oscillator constants and the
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

from .dynamics import PHYSICS_DTYPE, RUN_TIME, advance, kernel_modes, physics_record, set_physics_row
from .tasks import OBS_DIM, TASKS, _energy, _energy_checked, reward_cost_status

__all__ = [
    "PHYSICS_DTYPE",
    "TASK_DTYPE",
    "BatchState",
    "StepOutput",
    "physics_record",
    "set_physics_row",
    "task_record",
    "set_task_row",
    "new_state",
    "state_handle",
    "STEP_DTYPE",
    "new_output",
    "closed_loop_kernel",
    "RESULT_FIELDS",
    "hold",
    "energies",
    "finish",
    "refused",
    "entry_point",
    "observe",
    "energy",
    "reset_rows",
]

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
#: allocations per call cost more than the whole step of a single env): the clipped action and
#: the force held (written by [`hold`][dwo_env.core.hold], the one place an action is clipped),
#: the state before the step and the energies before their NaN check.
WORK_FIELDS = ("work_a", "work_u", "work_x_prev", "work_v_prev", "work_energy")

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


#: Row 0's results as the step kernel returns them: ``(n_bad, n_done)`` and then these fields of
#: the output row, in this order (the single env reads them from the return value: one tuple
#: instead of a read of the structured row).
RESULT_FIELDS = ("reward", "energy", "cost", "u", "saturated", "status", "target", "x", "v", "t",
                 "well", "in_well", "terminated", "truncated")


@njit(cache=True)
def hold(actions, u_max, state, rows):
    """Steps 0-1 of the closed-loop step, the one place an action is clipped: count the
    non-finite actions (when there is one, nothing moves and the count is returned), else clip
    ``a`` to [-1, 1] into ``state.work_a``, hold ``u = u_max*a`` in ``state.work_u``, record ``u``
    and whether ``a`` was clipped in ``rows``, and keep the state before the step. Returns 0."""
    n_rows = state.x.shape[0]
    bad = 0
    for i in range(n_rows):
        if not math.isfinite(actions[i]):
            bad += 1
    if bad:
        return bad
    x, v = state.x, state.v
    a_c = state.work_a
    u = state.work_u
    x_prev = state.work_x_prev
    v_prev = state.work_v_prev
    for i in range(n_rows):
        x_prev[i] = x[i]
        v_prev[i] = v[i]
        a = actions[i]
        rows[i].saturated = a > 1.0 or a < -1.0
        a_c[i] = min(max(a, -1.0), 1.0)
        u[i] = u_max * a_c[i]
        rows[i].u = u[i]
    return 0


@njit(cache=True, inline="always")
def energies(physics, state, p_mode, q_mode, per_row):
    """Step 3: ``H(x, v)`` of every row into ``state.work_energy``, in a pass of its own: with
    the modes compiled in it vectorises (sqrt and the division by q are the costliest
    operations of the task part). ``p_mode, q_mode``: mode codes or ``RUN_TIME``
    ([`dwo_env.dynamics`][dwo_env.dynamics]'s convention)."""
    x, v = state.x, state.v
    H_raw = state.work_energy
    if per_row or p_mode == RUN_TIME:
        for i in range(x.shape[0]):
            ph = physics[i if per_row else 0]
            H_raw[i] = _energy(x[i], v[i], ph.delta, ph.gamma, ph.q, ph.q_mode)
    else:
        ph = physics[0]
        delta, gamma, q = ph.delta, ph.gamma, ph.q
        for i in range(x.shape[0]):
            H_raw[i] = _energy(x[i], v[i], delta, gamma, q, q_mode)


@njit(cache=True)
def finish(physics, task, state, rows, obs, q_mode, per_row):
    """Step 4: ring buffer, reward, cost, status and observation of every row (the clipped
    actions are [`hold`][dwo_env.core.hold]'s, ``state.work_a``); returns the kernel's result
    ``(0, n_done, *row 0)``: the number of rows that terminated or were truncated, then row 0's
    [`RESULT_FIELDS`][dwo_env.core]."""
    tk = task[0]
    command_steps = tk.command_steps
    code = tk.task
    x, v, c, s = state.x, state.v, state.c, state.s
    x_prev, v_prev, H_raw = state.work_x_prev, state.work_v_prev, state.work_energy
    a_c = state.work_a
    # the state's arrays as locals (one field read each, not one per row)
    k_arr, ring, target_arr, since_flip = state.k, state.ring, state.target, state.since_flip
    buf_x, buf_v, t0 = state.buf_x, state.buf_v, state.t0
    m = buf_x.shape[0]
    n_done = 0
    for i in range(x.shape[0]):
        r = i if per_row else 0
        ph = physics[r]
        tr = task[r]
        qm = q_mode if q_mode != RUN_TIME else ph.q_mode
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
            a_c[i], ph.delta, ph.gamma, ph.q, qm)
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
    return (0, n_done, r0.reward, r0.energy, r0.cost, r0.u, r0.saturated, r0.status, r0.target,
            r0.x, r0.v, r0.t, r0.well, r0.in_well, r0.terminated, r0.truncated)


@njit(cache=True, inline="always")
def refused(bad):
    """The step kernel's result when ``bad`` actions were not finite (nothing moved)."""
    return (bad, 0, 0.0, 0.0, 0.0, 0.0, False, 0, 0.0, 0.0, 0.0, 0.0, 0, False, False, False)


def _make_closed_loop(p_mode, q_mode, per_row):
    # Closure over ints and bools only: numba compiles them as constants (the power branches
    # fold away and the shared-physics RK4 loop vectorises) and keys its on-disk cache on them.
    # p_mode = q_mode = RUN_TIME: the modes are read from the physics record at run time.
    # Steps 1, 3 and 4 are the helpers above (3 inlined: the modes must be constants there for
    # SIMD; 1 and 4 plain calls, compiled once for every mode pair: the constants they and
    # dynamics.advance get are passed as np.int64 / np.bool_, not as numba Literal types, which
    # would compile them again for each pair).
    def closed_loop_step(actions, physics, task, state, rows, obs):
        tk = task[0]
        bad = hold(actions, tk.u_max, state, rows)
        if bad:
            return refused(bad)
        # 2. the RK4 substeps under zero-order hold: dynamics.advance, the one substep loop
        h = tk.h
        substeps = tk.substeps
        x, v, c, s, u = state.x, state.v, state.c, state.s, state.work_u
        n_rows = x.shape[0]
        if per_row:  # each row its own physics, modes read at run time
            for i in range(n_rows):
                ph = physics[i]
                ch = math.cos(0.5 * ph.omega * h)
                sh = math.sin(0.5 * ph.omega * h)
                advance(x, v, c, s, u, h, substeps, ch, sh, ph, ph.p_mode, ph.q_mode, i, i + 1,
                        np.bool_(False))
        elif p_mode == RUN_TIME:  # one physics row, modes read at run time (generic kernel)
            ph = physics[0]
            ch = math.cos(0.5 * ph.omega * h)
            sh = math.sin(0.5 * ph.omega * h)
            advance(x, v, c, s, u, h, substeps, ch, sh, ph, ph.p_mode, ph.q_mode, np.int64(0),
                    n_rows, np.bool_(False))
        else:
            ph = physics[0]
            ch = math.cos(0.5 * ph.omega * h)
            sh = math.sin(0.5 * ph.omega * h)
            # rows in lockstep (one forcing phase: reset together, never since) share the
            # phase rotation, bitwise the same as rotating each row's copy
            shared = True
            for i in range(n_rows):
                if c[i] != c[0] or s[i] != s[0]:
                    shared = False
                    break
            advance(x, v, c, s, u, h, substeps, ch, sh, ph, np.int64(p_mode), np.int64(q_mode),
                    np.int64(0), n_rows, shared)
        energies(physics, state, p_mode, q_mode, per_row)
        return finish(physics, task, state, rows, obs, np.int64(q_mode), np.bool_(per_row))
    return closed_loop_step


def closed_loop_kernel(p_mode: int, q_mode: int, per_row: bool = False):
    """The compiled ``closed_loop_step(actions, physics, task, state, rows, obs)`` kernel.

    ``p_mode, q_mode`` ([`dwo_env.dynamics.power_mode`][dwo_env.dynamics.power_mode] of p and
    q - 1) are compiled in as constants when [`dwo_env.dynamics.kernel_modes`][dwo_env.dynamics.kernel_modes]
    specialises them: the RK4 loop over the rows then has no power branches and vectorises
    (SIMD); other pairs (and every ``per_row`` kernel) share one generic kernel that reads the
    modes from ``physics`` at run time. ``per_row``: ``physics`` and ``task`` have one row per
    state row (domain randomization; the loop is not vectorised); otherwise their row 0 serves
    every state row. Every row gets exactly the floating point operations of the same step on
    its own, so a row of a batch and a single env agree bitwise.

    Arguments, all in place: ``actions`` (N,) float64 normalized actions (finite; clipped
    here, by [`hold`][dwo_env.core.hold]), ``physics`` [`PHYSICS_DTYPE`][dwo_env.dynamics],
    ``task`` [`TASK_DTYPE`][dwo_env.core], ``state`` the [`BatchState`][dwo_env.core.BatchState]'s
    kernel handle ([`state_handle`][dwo_env.core.state_handle]; advanced), ``rows`` (N,)
    [`STEP_DTYPE`][dwo_env.core] and ``obs`` (N, obs_dim) float32 (filled). Returns ``(n_bad,
    n_done, *row 0)``: the number of non-finite actions (when it is not 0 nothing was changed;
    the envs raise), of rows that terminated or were truncated, and row 0's
    [`RESULT_FIELDS`][dwo_env.core] (the single env reads its results from there).

    The step is [`hold`][dwo_env.core.hold], [`dwo_env.dynamics.advance`][dwo_env.dynamics.advance]
    over the ``task.substeps`` RK4 steps, [`energies`][dwo_env.core.energies] and
    [`finish`][dwo_env.core.finish]: public so that a kernel with other records between the
    substeps (the closed-loop diagnostics' probed kernel, `analysis._probe`) is built from the
    same steps. (A hook passed into this factory would be a numba dispatcher in the closure or
    the arguments, and either makes numba miss its on-disk cache in every new process.)
    """
    if per_row:
        return _compiled_closed_loop(RUN_TIME, RUN_TIME, True)
    return _compiled_closed_loop(*kernel_modes(p_mode, q_mode), False)


@functools.lru_cache(maxsize=None)
def _compiled_closed_loop(p_mode: int, q_mode: int, per_row: bool):
    return njit(cache=True)(_make_closed_loop(p_mode, q_mode, per_row))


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
