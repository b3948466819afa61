"""``DoubleWell-v0``: the forced generalized double-well oscillator as a Gymnasium env."""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from . import core, tasks
from .params import OscillatorParams
from .render import TRAIL_LENGTH, PhasePlaneRenderer
from .settings import (_RESET_OPTIONS, PHASE_LIMIT, SettingsAttributes, _finite_option,
                       as_real_array, make_settings, melnikov_info)

__all__ = ["DoubleWellEnv"]


class DoubleWellEnv(SettingsAttributes, gym.Env):
    r"""Forced generalized double-well oscillator with fractional damping and a control force.

    ## Description
    The state (x, v) follows (Litak, Borowiec and Syta, *Vibration of generalized double well
    oscillators*)

        x'' + alpha*sgn(v)|v|^p + delta*x + gamma*sgn(x)|x|^(q-1) = mu*cos(omega*t) + u(t)

    with a double well for delta < 0, gamma > 0, q > 2 (wells at ``x = ±(-delta/gamma)^(1/(q-2))``,
    saddle at 0). Above the Melnikov amplitude mu_c the forcing can make the motion chaotic
    (the paper's case mu = 0.24 is). The agent applies the force u.

    ## Transition Dynamics
    The env acts every ``dt = T/control_steps_per_period`` (``T = 2*pi/omega``). Each interval is
    integrated by ``substeps`` fixed RK4 steps with u held (zero-order hold) and the forcing
    evaluated at the RK4 stage times. State and time are float64; observations float32.

    ## Action Space
    ``Box(-1, 1, (1,), float32)``: the normalized force ``a``; the applied force is
    ``u = u_max * a`` (``info["u"]``). Actions outside [-1, 1] are clipped (Gymnasium's
    convention; ``info["saturated"]`` says so); a non-finite action or one of another shape
    than (1,) (or a scalar) raises ``ValueError``, one that is not real (a bool, complex,
    string or object array) ``TypeError``.

    ## Observation Space
    ``Box(float32)``; ``suppress``: shape (6,), ``jump``: shape (5,), plus one column per
    ``observe_params`` field (see Domain randomization)

    | Num | Observation                 | Min       | Max      | Unit          |
    |-----|-----------------------------|-----------|----------|---------------|
    | 0   | x                           | -x_bound  | x_bound  | length        |
    | 1   | v                           | -v_bound  | v_bound  | length/time   |
    | 2   | cos(omega*t)                | -1        | 1        |               |
    | 3   | sin(omega*t)                | -1        | 1        |               |
    | 4   | suppress: x(t-T); jump: target well (±1) | | |                   |
    | 5   | suppress: v(t-T)            | -v_bound  | v_bound  | length/time   |

    (x, v, phase) make the dynamics Markov; the delayed state makes the suppress reward Markov.

    ## Rewards
    See [`dwo_env.tasks`][dwo_env.tasks]. ``suppress``: ``-|state - state(t-T)|^2/x_max^2 - effort_weight*a^2``
    (period-1 motion costs nothing but the control). ``jump``: ``1[captured in the target well]
    - guide_weight*(x/x_b - target)^2 - effort_weight*a^2`` (guide_weight 0 by default;
    ``hold_effort_weight``, default effort_weight, replaces effort_weight on steps that end
    captured in the target well).
    ``-termination_penalty`` on termination.

    ## Starting State
    x0 ~ U(-init_x, init_x), v0 ~ U(-init_v, init_v), t0 = 0; for ``jump`` the first target is ±1
    with equal probability. ``reset(options={"x0": .., "v0": .., "t0": .., "target_well": ±1})``
    starts from an exact state (``|x0| <= x_bound``, ``|v0| <= v_bound``, ``|t0| <= 1e12/omega``:
    the forcing phase stays resolved; else ``ValueError``).

    ## Episode End
    Terminated when ``|x| > x_bound`` or ``|v| > v_bound`` or the state becomes non-finite
    (``info["termination"]`` gives the reason; the last finite state is reported). Truncated after
    ``max_periods`` forcing periods, i.e. ``max_periods*control_steps_per_period`` steps (2000 by
    default): the env truncates itself, and ``max_periods`` is the one source of truth for the
    episode length (the registrations ``DoubleWell-v0``, ``DoubleWellSuppress-v0`` and
    ``DoubleWellJump-v0`` set no ``max_episode_steps``, so ``gym.make("DoubleWell-v0",
    max_periods=500)`` runs 500 periods; an explicit ``gym.make(..., max_episode_steps=N)`` adds a
    TimeLimit that can only cut an episode shorter). The made env's ``env.spec.max_episode_steps``
    is that length all the same, so ``gymnasium.wrappers.TimeAwareObservation`` and sb3-contrib's
    ``TimeFeatureWrapper`` read the true episode length.

    With ``shaping=True`` a potential-based term ``shaping_gamma*Phi(s') - Phi(s)`` is added
    (Ng et al. 1999: optimal policies unchanged for shaping_gamma equal to the agent's discount).
    Phi uses the Melnikov scales (separatrix energy H = 0, well depth ``V_b = V(x_b)``):
    suppress ``Phi = -shaping_weight*(1 - |H|/|V_b|)`` within ``|H| < |V_b|`` (0 outside): the
    homoclinic tangle lives near the separatrix, so being near H = 0 costs; jump ``Phi =
    shaping_weight*d`` in the wrong well and ``shaping_weight*(2 - d)`` in the target well, with
    ``d = clip((H - V_b)/|V_b|, 0, 1)`` (0 at a well bottom, 1 at the barrier top): pumping,
    crossing and braking all climb Phi.

    ## Domain randomization
    ``randomize={"mu": (0.2, 0.36), "q": (2.3, 3.0), ...}`` draws the listed fields (alpha, p,
    q, delta, gamma, mu; not omega, which fixes the control interval) uniformly at every reset,
    from the env's ``np_random`` after the initial state (so seeding is reproducible and the
    vector env, which draws per env, agrees bitwise with single envs). When gamma is not given it
    follows a drawn q, as in [`OscillatorParams`][dwo_env.params.OscillatorParams]. Every corner of the box
    must be a valid oscillator of the base's kind (double well or not). ``env.params``,
    ``info["mu_c"]`` and ``info["mu_ratio"]`` are the episode's. ``observe_params=("mu", ...)``
    appends those fields' values (float32, in FIELDS order) to the observation, bounded by their
    ranges (gamma following a drawn q: q's range; fixed at their value when not randomized): a
    context for the policy, and the way
    to evaluate a randomized agent at one point (same layout, fixed values).

    ## Safety cost
    ``info["cost"]`` (safety-gymnasium convention: 1 for an unsafe step, else 0; 1 on
    termination). suppress: the state left the potential well, ``H(x, v) >= 0`` (at or above the
    separatrix energy) or ``|x| > x_max`` (the homoclinic excursion
    ``(-delta*q/(2*gamma))^(1/(q-2))``). jump: crossing the barrier is the task, so only
    ``|x| > x_max`` (an excursion beyond the homoclinic loop) is unsafe. Always 0 for a
    single-well system.

    ## Info
    ``t, x, v`` (float64, exact internal state), ``u`` (applied force), ``saturated``, ``energy``
    H(x, v), ``well`` (sgn x as -1/0/+1), ``in_well`` (H < 0: captured below the barrier top),
    ``cost``, ``mu_c`` and ``mu_ratio`` = mu/mu_c (Melnikov critical amplitude; double well
    only), ``target_well`` (jump), ``termination`` (when terminated). No value is ever NaN;
    ``mu_c`` is +inf (and ``mu_ratio`` 0) where the critical amplitude truly exceeds the largest
    double (large ``omega*nu/sqrt(-delta)``), ``energy`` +-inf where the state's energy does.

    ## Arguments
    Every [`OscillatorParams`][dwo_env.params.OscillatorParams] field (alpha, p, q, delta, gamma, mu, omega)
    and ``task`` ("suppress" or "jump"), ``u_max`` (0.1), ``control_steps_per_period`` (20),
    ``substeps`` (10), ``max_periods`` (100), ``x_bound`` (10), ``v_bound`` (10), ``init_x`` (1.5),
    ``init_v`` (1.0), ``effort_weight`` (task default), ``command_periods`` (jump, 10),
    ``termination_penalty`` (10), ``shaping`` (False), ``shaping_weight`` (1), ``shaping_gamma``
    (0.99), ``guide_weight`` (jump, 0), ``hold_effort_weight`` (jump, effort_weight),
    ``randomize`` (None), ``observe_params`` (()),
    ``render_mode`` (None, "rgb_array", "human").

    Bounds (``ValueError`` naming the argument; a value of the wrong type, e.g. a bool or a
    string for a number, raises ``TypeError``): ``0 < x_bound, v_bound <= 1e30``;
    ``0 <= init_x <= x_bound``, ``0 <= init_v <= v_bound``; ``1 <= control_steps_per_period,
    substeps <= 1e5``; ``max_periods`` and ``command_periods`` at most ``1e15`` control steps;
    the weights (``effort_weight``, ``hold_effort_weight``, ``termination_penalty``,
    ``shaping_weight``, ``guide_weight``) in ``[0, 1e6]``; ``0 < shaping_gamma <= 1``. The
    physics must make sense for a fixed-step simulation ([`check_physics`][dwo_env.settings.check_physics]): a confining
    potential (q > 2 with gamma > 0, q < 2 with delta > 0, q = 2 with delta + gamma > 0; an
    unbounded one, e.g. q = 1.5 with delta < 0, is refused); for a double well the scales
    ``x_b``, ``x_max`` within ``[1e-50, 1e50]`` and the well depth below 1e300 (q close to 2
    needs ``-delta/gamma`` close to 1; ``gamma = q``, ``delta = -2`` keeps ``x_max = 1``); and
    the RK4 step ``h = T/(control_steps_per_period*substeps)`` short against the well's own
    time scale, ``h*Omega <= 1`` with ``Omega = sqrt(-delta*(1 + q*(q-1)/2))`` (double well;
    [`natural_frequency`][dwo_env.params.OscillatorParams.natural_frequency]): at the default 200 steps per
    period this needs ``omega >= 0.077`` for the paper's well; raise ``substeps`` for slower
    forcing. A ``randomize`` box is checked at its corners (scales: a bound over the whole box).

    >>> import gymnasium as gym, dwo_env
    >>> env = gym.make("DoubleWell-v0", task="suppress", mu=0.24)
    >>> obs, info = env.reset(seed=0)
    >>> obs.shape, env.action_space
    ((6,), Box(-1.0, 1.0, (1,), float32))

    ## Version History
    * v0: initial version.
    """

    metadata = {"render_modes": ["human", "rgb_array"], "render_fps": 30}

    def __init__(self, task: str = "suppress", render_mode: str | None = None, **kwargs):
        self._settings = make_settings(task=task, **kwargs)
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode={render_mode!r} is not supported; allowed: None, "
                             f"{self.metadata['render_modes']}")
        self.render_mode = render_mode
        st = self._settings
        self._params = st.params
        self._u_max = st.u_max
        self._dt = st.dt
        self.action_space = spaces.Box(-1.0, 1.0, shape=(1,), dtype=np.float32)
        self.observation_space = st.observation_space()
        # the stepping core's records (dwo_env.core): one row each
        self._physics = core.physics_record(st.params)
        self._task = core.task_record(st)
        self._state = core.new_state(1, st.control_steps_per_period)
        self._out = core.new_output(1, st.task)
        self._action = np.zeros(1)
        self._set_params(st.params)
        self._bind_kernel()
        self._jump = st.task == "jump"
        self._max_steps = st.max_steps
        self._started = False  # until reset
        self._trail: list[tuple[float, float]] = []
        self._u = 0.0
        self._renderer = None

    @property
    def spec(self):
        """The `gymnasium.envs.registration.EnvSpec` that ``gym.make`` gave the env, with
        ``max_episode_steps`` the episode length that ``max_periods`` sets
        (``max_periods*control_steps_per_period``), so that wrappers reading it
        (``TimeAwareObservation``, sb3-contrib's ``TimeFeatureWrapper``) see the true length.
        The registrations themselves carry no ``max_episode_steps`` (the env truncates itself,
        no ``TimeLimit`` is added); ``None`` for an env built without ``gym.make``."""
        return self.__dict__.get("_spec")

    @spec.setter
    def spec(self, value):
        if value is not None and value.max_episode_steps is None:
            value = dataclasses.replace(value, max_episode_steps=self._max_steps)
        self.__dict__["_spec"] = value

    # ------------------------------------------------------------------ helpers
    def _bind_kernel(self):
        """The kernel handle of the state and the compiled step (rebuilt after unpickling)."""
        self._state_handle = core.state_handle(self._state)
        # randomized p or q change the power modes per episode: then the kernel reads them
        # from the record (per_row) instead of compiling them in
        kernel = core.closed_loop_kernel(self._physics["p_mode"][0], self._physics["q_mode"][0],
                                         per_row=bool(self.settings.randomize))
        self._kernel_args = (self._action, self._physics, self._task, self._state_handle,
                             *self._out)
        self._step_kernel = core.entry_point(kernel, *self._kernel_args)
        self._obs_row = self._out.obs[0]  # the kernel writes row 0 of the observation array

    def _set_params(self, params: OscillatorParams):
        """Write ``params`` into the kernel's records (at init, and at each reset when randomized)."""
        self._params = params
        core.set_physics_row(self._physics, 0, params)
        core.set_task_row(self._task, 0, self.settings.for_params(params))
        self._pobs = self.settings.param_obs(params) if self.settings.observe_params else None
        self._melnikov = melnikov_info(params)

    @property
    def t(self) -> float:
        """Current time ``t0 + k*dt`` (the kernel's state: reset time and step count)."""
        return float(self._state.t0[0] + self._state.k[0] * self._dt)

    def _set_u_max(self, settings):
        """A new force bound (``env.u_max = ...``): the kernel's task record follows."""
        self._settings = settings
        self._u_max = settings.u_max
        self._task["u_max"] = settings.u_max

    def _reset_info(self, x, v, H, target):
        info = {"t": self.t, "x": x, "v": v, "u": 0.0, "saturated": False, "energy": H,
                "well": (x > 0) - (x < 0), "in_well": H < 0.0, **self._melnikov}
        if self._jump:
            info["target_well"] = int(target)
        return info

    # ------------------------------------------------------------------ gym API
    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        st = self.settings
        x0, v0, target0 = tasks.draw_initial(self.np_random, st.init_x, st.init_v)
        if st.randomize:
            self._set_params(st.draw_params(self.np_random))
        t0 = 0.0
        if options:
            unknown = set(options) - set(_RESET_OPTIONS)
            if unknown:
                raise ValueError(f"unknown reset option(s) {sorted(unknown)}; allowed {_RESET_OPTIONS}")
            x0 = _finite_option(options, "x0", x0, st.x_bound, "x_bound")
            v0 = _finite_option(options, "v0", v0, st.v_bound, "v_bound")
            t0 = _finite_option(options, "t0", t0, PHASE_LIMIT / self._params.omega,
                                "1e12/omega")
            if "target_well" in options:
                if isinstance(options["target_well"], (bool, np.bool_)) or options["target_well"] not in (-1, 1):
                    raise ValueError(f"target_well={options['target_well']!r}: allowed -1 or +1")
                target0 = float(options["target_well"])
        core.reset_rows(self._state, 0, x0, v0, t0, target0, self.params.omega)
        self._started = True
        self._trail = [(x0, v0)]
        self._u = 0.0
        H = float(core.energy(self._physics, self._state.x, self._state.v, False)[0])
        target = target0
        obs = np.empty((1, tasks.OBS_DIM[self.task]), dtype=np.float32)
        core.observe(self._task, self._state_handle, obs, False)
        obs = obs[0]
        if self._pobs is not None:
            obs = np.concatenate([obs, self._pobs])
        if self.render_mode == "human":
            self.render()
        return obs, self._reset_info(x0, v0, H, target)

    def step(self, action):
        if not self._started:
            raise RuntimeError("DoubleWellEnv.step() called before reset(); call env.reset() first")
        # the action as given (the kernel clips it, once: core.hold); fast path for the usual
        # (1,) float array
        if type(action) is np.ndarray and action.shape == (1,) and action.dtype.kind == "f":
            a = float(action[0])
        else:
            a = _action_value(action)
        if not math.isfinite(a):
            raise ValueError(f"action={a!r} is not finite; allowed: a finite number (clipped to [-1, 1])")
        self._action[0] = a
        # row 0 of the kernel's output (core.RESULT_FIELDS)
        (_, _, r, H, cost, u, sat, status, target, x, v, t, well, in_well, terminated,
         truncated) = self._step_kernel(*self._kernel_args)
        obs = self._obs_row.copy()
        if self._pobs is not None:
            obs = np.concatenate([obs, self._pobs])
        info = {"t": t, "x": x, "v": v, "u": u, "saturated": sat, "energy": H, "well": well,
                "in_well": in_well, **self._melnikov}
        if self._jump:
            info["target_well"] = int(target)
        info["cost"] = cost
        if terminated:
            info["termination"] = tasks.TERMINATION_REASONS[status]
        if self.render_mode is not None:
            self._trail.append((x, v))
            del self._trail[:-TRAIL_LENGTH]
            self._u = u
            if self.render_mode == "human":
                self.render()
        return obs, r, terminated, truncated, info

    # ------------------------------------------------------------------ rendering
    def render(self):
        """``rgb_array``: a (320, 320, 3) uint8 phase-plane picture (trail of the last 200 states,
        the current state, the separatrix of a double well; the title gives t and the applied
        force u); ``human``: draws it in a matplotlib window."""
        if self.render_mode is None:
            gym.logger.warn("render() called without a render_mode; pass render_mode='rgb_array' or 'human'")
            return None
        if not self._started:
            raise RuntimeError("render() called before reset()")
        if self._renderer is None:
            self._renderer = PhasePlaneRenderer(human=self.render_mode == "human")
        xs, vs = zip(*self._trail)
        frame = self._renderer.draw(self.params, xs, vs, self.t, self._u)
        if self.render_mode == "human":
            self._renderer.show(1.0 / self.metadata["render_fps"])
            return None
        return frame

    def close(self):
        if self._renderer is not None:
            self._renderer.close()
        self._renderer = None

    def __getstate__(self):
        state = self.__dict__.copy()
        state["_renderer"] = None
        # numba objects and views of the output arrays: rebuilt on load
        for name in ("_state_handle", "_step_kernel", "_kernel_args", "_obs_row"):
            del state[name]
        return state

    def __setstate__(self, state):
        self.__dict__.update(state)
        self._bind_kernel()


def _action_value(action) -> float:
    """One action as a float, not clipped (the step kernel clips it): a real number or a real
    array of shape (1,) (int or float dtype); a bool, complex, string or object array raises
    ``TypeError``, another shape ``ValueError`` (the step checks that it is finite)."""
    arr = as_real_array(action, "action")
    if arr.shape not in ((1,), ()):
        raise ValueError(f"action must have shape (1,), got shape {arr.shape}")
    return float(arr.reshape(-1)[0])
