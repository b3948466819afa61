"""Settings of ``DoubleWell-v0`` and their validation (shared by the single and the vector env).

[`make_settings`][dwo_env.settings.make_settings] turns the env's keyword arguments (the [`OscillatorParams`][dwo_env.params.OscillatorParams]
fields and the env settings) into a frozen [`EnvSettings`][dwo_env.settings.EnvSettings], refusing a bad value with a
``TypeError`` or ``ValueError`` that names the argument and the allowed range (the validators of
[`dwo_env.validation`][dwo_env.validation]); [`check_physics`][dwo_env.settings.check_physics] refuses parameters a fixed-step simulation cannot
honour; [`check_action`][dwo_env.settings.check_action] and ``_finite_option`` check an action and a reset option. The
arguments and their bounds are documented in `dwo_env.env.DoubleWellEnv` (Arguments).
"""

from __future__ import annotations

import dataclasses
import itertools
import math
import numbers

import numpy as np
from gymnasium import spaces

from . import tasks
from .defaults import CONTROL_STEPS_PER_PERIOD, SUBSTEPS, U_MAX, V_BOUND, X_BOUND
from .melnikov import melnikov_scales
from .params import FIELDS, OscillatorParams, check_stability
from .validation import check_number, check_positive

__all__ = ["EnvSettings", "make_settings", "DEFAULT_STEPS", "check_physics", "check_action",
           "melnikov_info", "RANDOMIZABLE", "MAX_STEP_COUNT", "MAX_PER_PERIOD", "MAX_WEIGHT",
           "MAX_BOUND", "SCALE_LIMIT", "DEPTH_LIMIT", "SettingsAttributes", "SETTING_ATTRIBUTES",
           "as_real_array", "check_actions", "target_wells"]

_RESET_OPTIONS = ("x0", "v0", "t0", "target_well")


#: Bounds of the env settings (documented in DoubleWellEnv's Arguments): episode and command
#: lengths in control steps, the per-period counts, the reward weights and the length scales.
MAX_STEP_COUNT = 10**15
MAX_PER_PERIOD = 10**5
MAX_WEIGHT = 1e6
MAX_BOUND = 1e30
#: A double well's scales x_b (well bottom) and x_max (homoclinic excursion) must lie within
#: [1/SCALE_LIMIT, SCALE_LIMIT] (rewards divide by them; q close to 2 makes them huge or tiny).
SCALE_LIMIT = 1e50
#: ... and the well depth |V(x_b)| at most DEPTH_LIMIT.
DEPTH_LIMIT = 1e300
#: A reset option ``t0`` must keep the forcing phase resolved: ``|omega*t0| <= PHASE_LIMIT``
#: (the phase's rounding is then below 1e-4 rad).
PHASE_LIMIT = 1e12


@dataclasses.dataclass(frozen=True)
class EnvSettings:
    """Validated env settings (shared by the single and the vector env); see DoubleWellEnv."""

    params: OscillatorParams
    task: str = "suppress"
    u_max: float = U_MAX
    control_steps_per_period: int = CONTROL_STEPS_PER_PERIOD
    substeps: int = SUBSTEPS
    max_periods: float = 100.0
    x_bound: float = X_BOUND
    v_bound: float = V_BOUND
    init_x: float = 1.5
    init_v: float = 1.0
    effort_weight: float | None = None
    command_periods: float = 10.0
    termination_penalty: float = 10.0
    shaping: bool = False
    shaping_weight: float = 1.0
    shaping_gamma: float = 0.99
    guide_weight: float = 0.0
    hold_effort_weight: float | None = None
    #: domain randomization: ((field, low, high), ...) in FIELDS order, drawn at every reset
    randomize: tuple = ()
    #: parameter fields appended to the observation (after the task's columns), in FIELDS order
    observe_params: tuple = ()
    #: gamma was not given: it follows q (OscillatorParams' default) when q is drawn
    gamma_follows_q: bool = False

    # derived -----------------------------------------------------------------------
    @property
    def dt(self) -> float:
        """Control interval ``T / control_steps_per_period``."""
        return self.params.period / self.control_steps_per_period

    @property
    def h(self) -> float:
        """RK4 step ``dt / substeps``."""
        return self.dt / self.substeps

    @property
    def max_steps(self) -> int:
        return int(round(self.max_periods * self.control_steps_per_period))

    @property
    def command_steps(self) -> int:
        return max(1, int(round(self.command_periods * self.control_steps_per_period)))

    @property
    def task_code(self) -> int:
        return tasks.TASKS[self.task]

    @property
    def effort(self) -> float:
        if self.effort_weight is None:
            return tasks.TASK_DEFAULTS[self.task]["effort_weight"]
        return self.effort_weight

    @property
    def hold_effort(self) -> float:
        """Effort weight of a jump step that ends captured in the target well."""
        return self.effort if self.hold_effort_weight is None else self.hold_effort_weight

    @property
    def x_scale(self) -> float:
        return self.params.x_max if self.params.is_double_well else 1.0

    @property
    def x_b(self) -> float:
        return self.params.well_bottom if self.params.is_double_well else 1.0

    def observation_space(self) -> spaces.Box:
        xb, vb = self.x_bound, self.v_bound
        if self.task == "suppress":
            high = np.array([xb, vb, 1, 1, xb, vb], dtype=np.float32)
        else:
            high = np.array([xb, vb, 1, 1, 1], dtype=np.float32)
        low = -high
        if self.observe_params:
            ranges = {name: (lo, hi) for name, lo, hi in self.randomize}
            if self.gamma_follows_q and "q" in ranges and "gamma" not in ranges:
                ranges["gamma"] = ranges["q"]  # gamma follows the drawn q (draw_params)
            fixed = {name: (getattr(self.params, name),) * 2 for name in FIELDS}
            lo, hi = zip(*[ranges.get(name, fixed[name]) for name in self.observe_params])
            low = np.concatenate([low, np.array(lo, dtype=np.float32)])
            high = np.concatenate([high, np.array(hi, dtype=np.float32)])
        return spaces.Box(low, high, dtype=np.float32)

    def draw_params(self, rng: np.random.Generator) -> OscillatorParams:
        """Parameters of a new episode: ``params`` with the ``randomize`` fields drawn
        uniformly (one ``rng.uniform`` per field, in FIELDS order); ``params`` itself when
        nothing is randomized (no draw)."""
        if not self.randomize:
            return self.params
        vals = {name: float(rng.uniform(lo, hi)) for name, lo, hi in self.randomize}
        if self.gamma_follows_q and "gamma" not in vals and "q" in vals:
            vals["gamma"] = vals["q"]
        return self.params.replace(**vals)

    def param_obs(self, params: OscillatorParams) -> np.ndarray:
        """The float32 observation columns of ``observe_params`` for ``params``."""
        return np.array([getattr(params, name) for name in self.observe_params], dtype=np.float32)

    def for_params(self, params: OscillatorParams) -> "EnvSettings":
        """These settings with other physical parameters (an episode's draw)."""
        return dataclasses.replace(self, params=params)


DEFAULT_STEPS = EnvSettings(OscillatorParams()).max_steps


def make_settings(**kwargs) -> EnvSettings:
    """Validate env kwargs (OscillatorParams fields and env settings) into [`EnvSettings`][dwo_env.settings.EnvSettings].

    Raises ``TypeError`` for a value of the wrong type and ``ValueError`` for one out of range,
    naming the argument and the allowed range (see [`DoubleWellEnv`][dwo_env.settings], Arguments).
    """
    params, rest = OscillatorParams.from_kwargs(kwargs)
    names = {f.name for f in dataclasses.fields(EnvSettings)} - {"params", "gamma_follows_q"}
    unknown = set(rest) - names
    if unknown:
        raise ValueError(f"unknown DoubleWell-v0 argument(s) {sorted(unknown)}; allowed: "
                         f"{sorted(names | set(FIELDS))}")
    s = dict(rest)
    task = s.get("task", "suppress")
    if not isinstance(task, str):
        raise TypeError(f"task={task!r} must be a string: allowed {sorted(tasks.TASKS)}")
    if task not in tasks.TASKS:
        raise ValueError(f"task={task!r} is not a task: allowed {sorted(tasks.TASKS)}")
    for name in ("u_max", "max_periods", "command_periods"):
        if name in s:
            s[name] = check_positive(name, s[name])
    for name in ("x_bound", "v_bound"):
        if name in s:
            s[name] = check_number(name, s[name], low=0, low_open=True, high=MAX_BOUND,
                                   allowed=f"0 < {name} <= 1e30 (observations are float32)")
    defaults = EnvSettings(params)
    for name, bound in (("init_x", "x_bound"), ("init_v", "v_bound")):
        hi = s.get(bound, getattr(defaults, bound))
        if name in s:
            s[name] = check_number(name, s[name], low=0, high=hi,
                                   allowed=f"0 <= {name} <= {bound} = {hi!r} (the start must lie "
                                           "inside the observation space)") + 0.0  # -0.0 is 0
        elif getattr(defaults, name) > hi:
            raise ValueError(f"init_{bound[0]}={getattr(defaults, name)!r} (the default) exceeds "
                             f"{bound}={hi!r}: allowed 0 <= init_{bound[0]} <= {bound}; pass a smaller "
                             f"init_{bound[0]}")
    for name in ("termination_penalty", "shaping_weight", "guide_weight"):
        if name in s:
            s[name] = check_positive(name, s[name], allow_zero=True, high=MAX_WEIGHT)
    for name in ("control_steps_per_period", "substeps"):
        if name in s:
            s[name] = check_positive(name, s[name], integer=True, high=MAX_PER_PERIOD)
    for name in ("effort_weight", "hold_effort_weight"):
        if s.get(name) is not None:
            s[name] = check_positive(name, s[name], allow_zero=True, high=MAX_WEIGHT)
    if "shaping_gamma" in s:
        s["shaping_gamma"] = check_number("shaping_gamma", s["shaping_gamma"], low=0.0, low_open=True,
                                          high=1.0)
    if "shaping" in s and not isinstance(s["shaping"], (bool, np.bool_)):
        raise TypeError(f"shaping={s['shaping']!r} must be True or False")
    if "shaping" in s:
        s["shaping"] = bool(s["shaping"])
    s["gamma_follows_q"] = "gamma" not in kwargs
    box = {k: s.get(k, getattr(defaults, k)) for k in ("u_max", "x_bound", "v_bound", "init_x", "init_v")}
    check_physics(params, control_steps_per_period=s.get("control_steps_per_period", CONTROL_STEPS_PER_PERIOD),
                  substeps=s.get("substeps", SUBSTEPS), **box)
    if "randomize" in s:
        s["randomize"] = _check_randomize(s["randomize"], params, s["gamma_follows_q"],
                                          s.get("control_steps_per_period", CONTROL_STEPS_PER_PERIOD), s.get("substeps", SUBSTEPS),
                                          box)
    if "observe_params" in s:
        s["observe_params"] = _check_observe(s["observe_params"])
    settings = EnvSettings(params=params, **s)
    steps = settings.max_periods * settings.control_steps_per_period
    if not steps <= MAX_STEP_COUNT:
        raise ValueError(f"max_periods={settings.max_periods!r} is out of range: allowed "
                         f"max_periods*control_steps_per_period <= 1e15 control steps")
    if settings.max_steps < 1:
        raise ValueError(f"max_periods={settings.max_periods!r} gives no control step; allowed "
                         f"max_periods >= 1/control_steps_per_period")
    if not settings.command_periods * settings.control_steps_per_period <= MAX_STEP_COUNT:
        raise ValueError(f"command_periods={settings.command_periods!r} is out of range: allowed "
                         f"command_periods*control_steps_per_period <= 1e15 control steps")
    return settings


def _confining(params: OscillatorParams) -> bool:
    """The potential ``delta x^2/2 + gamma |x|^q/q`` grows to +inf as |x| -> inf."""
    d, g, q = params.delta, params.gamma, params.q
    if q > 2:
        return g > 0 or (g == 0 and d > 0)
    if q < 2:
        return d > 0 or (d == 0 and g > 0)
    return d + g > 0


def _scale_logs(params: OscillatorParams) -> tuple[float, float]:
    """``(max |ln x_b|, |ln x_max|, ln |V_b|)`` of a double well (logs: no overflow), with the
    well depth ``V_b = V(x_b) = delta/2*(1 - 2/q)*x_b^2``."""
    lb = params.log_well_bottom
    depth = math.log(-0.5 * params.delta) + math.log1p(-2.0 / params.q) + 2.0 * lb
    return max(abs(lb), abs(params.log_x_max)), depth


def _box_scale_logs(corners) -> tuple[float, float]:
    """Bounds of [`_scale_logs`][dwo_env.settings] over a randomize box from its corners' parameters.

    ``ln x_b = (ln(-delta) - ln gamma)/(q-2)``, ``ln x_max = (ln(-delta) + ln(q/2) - ln gamma)/(q-2)``:
    the numerators are monotone in each field (largest magnitude at a corner) and the divisor
    is smallest at the lowest q, so ``max|numerator|/(q_low - 2)`` bounds the scales on the box.
    """
    q_low = min(P.q for P in corners)
    num = max(max(abs(math.log(-P.delta) - math.log(P.gamma)),
                  abs(math.log(-P.delta) + math.log(0.5 * P.q) - math.log(P.gamma))) for P in corners)
    bound = num / (q_low - 2.0)
    depth = max(math.log(-0.5 * P.delta) for P in corners) + 2.0 * bound
    return bound, depth


def check_physics(params: OscillatorParams, *, control_steps_per_period: int = CONTROL_STEPS_PER_PERIOD,
                  substeps: int = SUBSTEPS, scale_logs: tuple[float, ...] | None = None,
                  u_max: float = U_MAX, x_bound: float = X_BOUND, v_bound: float = V_BOUND,
                  init_x: float = 1.5, init_v: float = 1.0) -> None:
    """Refuse, with a ValueError naming the fields, parameters the env cannot honestly simulate.

    * the potential must confine (grow to +inf for large |x|): q > 2 needs gamma > 0, q < 2
      needs delta > 0 (q = 2: delta + gamma > 0); otherwise every trajectory may escape;
    * a double well's length scales x_b and x_max within [1e-50, 1e50] (q close to 2 with
      -delta/gamma away from 1 makes them astronomically large or small);
    * the RK4 step ``h = T/(control_steps_per_period*substeps)`` passes the one stability check
      [`dwo_env.params.check_stability`][dwo_env.params.check_stability]: the well's own time scale, the forcing, the
      stiffness of the damping and restoring terms at the amplitudes the env can reach (from the
      initial box ``init_x``, ``init_v``, the force ``mu + u_max``, the well's scale; capped by
      ``x_bound``, ``v_bound``) and the force bound ``h*(mu + u_max) <= V``.
    """
    if not _confining(params):
        raise ValueError(
            f"q={params.q!r}, delta={params.delta!r}, gamma={params.gamma!r}: the potential "
            "delta*x^2/2 + gamma*|x|^q/q is unbounded below (every trajectory can escape); allowed: "
            "q > 2 with gamma > 0 (the double well needs delta < 0 too), q < 2 with delta > 0, "
            "q = 2 with delta + gamma > 0")
    if params.is_double_well:
        ln_scale, ln_depth = _scale_logs(params) if scale_logs is None else scale_logs
        if ln_scale > math.log(SCALE_LIMIT):
            raise ValueError(
                f"q={params.q!r}, delta={params.delta!r}, gamma={params.gamma!r}: the well bottom "
                f"x_b = (-delta/gamma)^(1/(q-2)) or the excursion x_max = (-delta*q/(2*gamma))^(1/(q-2)) "
                f"is exp(+-{ln_scale:.4g}); allowed 1e-50 <= x_b, x_max <= 1e50 (q closer to 2 "
                "needs -delta/gamma closer to 1; gamma = q and delta = -2 keep x_max = 1)")
        if ln_depth > math.log(DEPTH_LIMIT):
            raise ValueError(
                f"delta={params.delta!r}, q={params.q!r}, gamma={params.gamma!r}: the well depth "
                f"|V(x_b)| = -delta/2*(1 - 2/q)*x_b^2 is exp({ln_depth:.4g}); allowed |V(x_b)| <= 1e300 "
                "(energies must be representable)")
    n = control_steps_per_period * substeps
    check_stability(params, n, f"T/(control_steps_per_period*substeps) = T/{n}",
                    max_steps=float(MAX_PER_PERIOD) ** 2,
                    starts=((init_x, init_v), (0.0, init_v)), force=params.mu + u_max,
                    force_name=f"u_max={u_max!r}" if u_max >= params.mu else None, x_cap=x_bound,
                    v_cap=v_bound, cap_names=("x_bound", "v_bound"))


#: Fields that ``randomize`` may draw (omega fixes the control interval, so it stays fixed).
RANDOMIZABLE = ("alpha", "p", "q", "delta", "gamma", "mu")


def _check_randomize(spec, params: OscillatorParams, gamma_follows_q: bool,
                     control_steps_per_period: int = CONTROL_STEPS_PER_PERIOD, substeps: int = SUBSTEPS,
                     box: dict | None = None) -> tuple:
    if spec is None:
        return ()
    if not isinstance(spec, dict):
        raise TypeError(f"randomize={spec!r} must be a dict {{field: (low, high)}} with fields "
                        f"from {RANDOMIZABLE}")
    bad = [k for k in spec if k not in RANDOMIZABLE]
    if bad:
        raise ValueError(f"randomize: field(s) {bad} cannot be randomized; allowed {RANDOMIZABLE}"
                         + (" (omega fixes the control interval)" if "omega" in bad else ""))
    out = []
    for name in FIELDS:
        if name not in spec:
            continue
        pair = spec[name]
        if isinstance(pair, (str, bytes)) or not hasattr(pair, "__len__") or len(pair) != 2:
            raise TypeError(f"randomize[{name!r}]={pair!r} must be a pair (low, high) of real numbers")
        lo, hi = (check_number(f"randomize[{name!r}]", b) for b in pair)
        if not lo <= hi:
            raise ValueError(f"randomize[{name!r}]=({lo!r}, {hi!r}) is out of range: allowed finite "
                             "low <= high")
        out.append((name, lo, hi))
    # every corner of the box must be a valid oscillator of the same kind (the conditions are
    # monotone in each field, so the corners bound the box)
    corners = []
    for corner in itertools.product(*[(lo, hi) for _, lo, hi in out]):
        vals = {name: val for (name, _, _), val in zip(out, corner)}
        if gamma_follows_q and "gamma" not in vals and "q" in vals:
            vals["gamma"] = vals["q"]
        try:
            P = params.replace(**vals)
        except ValueError as err:
            raise ValueError(f"randomize={spec!r}: the corner {vals} is not a valid oscillator: {err}") from None
        if P.is_double_well != params.is_double_well:
            raise ValueError(f"randomize={spec!r}: the corner {vals} is "
                             f"{'not ' if params.is_double_well else ''}a double well, unlike the base "
                             "parameters; allowed ranges keep delta < 0, gamma > 0, q > 2 (or all not)")
        corners.append((vals, P))
    bound = _box_scale_logs([P for _, P in corners]) if params.is_double_well else None
    for vals, P in corners:
        try:
            check_physics(P, control_steps_per_period=control_steps_per_period, substeps=substeps,
                          scale_logs=bound, **(box or {}))
        except ValueError as err:
            raise ValueError(f"randomize={spec!r}: at the corner {vals} (or inside the box): {err}") from None
    return tuple(out)


def _check_observe(spec) -> tuple:
    if spec is None:
        return ()
    if isinstance(spec, str):
        names = (spec,)
    else:
        try:
            names = tuple(spec)
        except TypeError:
            raise TypeError(f"observe_params={spec!r} must be a field name or a sequence of field "
                            f"names from {FIELDS}") from None
    bad = [n for n in names if not isinstance(n, str) or n not in FIELDS]
    if bad:
        raise ValueError(f"observe_params: {bad} are not parameter fields; allowed {FIELDS}")
    return tuple(n for n in FIELDS if n in names)


def melnikov_info(params: OscillatorParams) -> dict:
    """``{"mu_c": .., "mu_ratio": mu/mu_c}`` for a double well (empty otherwise): info keys."""
    if not params.is_double_well:
        return {}

    sc = melnikov_scales(params)
    return {"mu_c": float(sc.mu_c), "mu_ratio": float(sc.mu_ratio)}


def check_action(action, u_max: float) -> tuple[float, float, bool]:
    """``(a, u, saturated)`` for one action: clipped to [-1, 1] (Gymnasium's convention).

    The action must be a real number or a real array of shape (1,) (int or float dtype); a
    bool, complex, string or object array raises ``TypeError``, another shape or a non-finite
    value ``ValueError``.
    """
    arr = as_real_array(action, "action")
    if arr.shape not in ((1,), ()):
        raise ValueError(f"action must have shape (1,), got shape {arr.shape}")
    a = float(arr.reshape(-1)[0])
    if not math.isfinite(a):
        raise ValueError(f"action={a!r} is not finite; allowed: a finite number (clipped to [-1, 1])")
    sat = a > 1.0 or a < -1.0
    if sat:
        a = 1.0 if a > 1.0 else -1.0
    return a, u_max * a, sat


_BIG = np.finfo(np.float64).max


def target_wells(value, n: int, *, length: str = "num_envs", where: str = "reset option ") -> np.ndarray:
    """``value``, the jump task's first commanded well (a number, or ``n`` of them; each -1 or
    +1), as a float array of length ``n``: the check of the vector env's ``target_well`` reset
    option, shared with the diagnostics' closed loop.

    Raises ValueError for a bool or a string (not a well), a length other than 1 or ``n`` (the
    message names ``length``) or a value other than -1 or +1.
    """
    raw = np.asarray(value)
    if raw.dtype.kind not in "iuf":  # a bool or a string is not a well (as the single env)
        raise ValueError(f"target_well={value!r}: allowed -1 or +1 (a "
                         f"number or an array of them; got dtype {raw.dtype})")
    try:
        tw = np.broadcast_to(raw.astype(float), (n,))
    except ValueError:
        raise ValueError(f"{where}target_well must be a scalar or have length {length}={n}") from None
    if not np.all(np.isin(tw, (-1.0, 1.0))):
        raise ValueError(f"target_well={value!r}: allowed -1 or +1")
    return tw.copy()


def as_real_array(value, name: str = "action", what: str | None = None) -> np.ndarray:
    """``value`` as a real (int or float dtype) ndarray, for actions and reset options.

    A torch tensor (``requires_grad`` too) is detached and copied to the CPU; a real number
    NumPy cannot hold (``Fraction(1, 2)``, ``2**64``, ``10**400``) is read as a float (the
    largest double beyond the doubles: an action that large is clipped); a bool, complex, string or object array raises ``TypeError``.
    """
    what = what or f"{name}={value!r} must be a real number or a real array of shape (1,)"
    if hasattr(value, "detach") and hasattr(value, "cpu"):  # a torch tensor
        value = value.detach().cpu().numpy()
    try:
        arr = np.asarray(value)
    except (TypeError, ValueError, RuntimeError) as exc:
        raise TypeError(f"{what} ({exc})") from None
    if arr.dtype.kind == "O" and arr.size and all(
            isinstance(a, numbers.Real) and not isinstance(a, (bool, np.bool_)) for a in arr.flat):
        out = np.empty(arr.shape, dtype=np.float64)
        for i, a in enumerate(arr.flat):
            try:
                out.flat[i] = float(a)
            except OverflowError:
                out.flat[i] = _BIG if a > 0 else -_BIG
        arr = out
    if arr.dtype.kind not in "iuf":
        raise TypeError(f"{what} (got dtype {arr.dtype}); allowed: a finite number (clipped to [-1, 1])")
    return arr


def _finite_option(options, name, default, bound=math.inf, bound_name=None):
    """A reset option: a real number, finite, ``|value| <= bound`` (the observation space's)."""
    if name not in options:
        return default
    allowed = f"|{name}| <= {bound_name} = {bound!r}" if bound_name else f"finite {name}"
    return check_number(name, options[name], low=-bound, high=bound, allowed=allowed,
                        what="reset option")


# ------------------------------------------------------------------ attributes of the envs
#: The env settings an env exposes as attributes (besides ``u_max``, ``params``, ``settings``, ``dt``).
SETTING_ATTRIBUTES = tuple(f.name for f in dataclasses.fields(EnvSettings)
                           if f.name not in ("params", "gamma_follows_q", "u_max"))


class SettingsAttributes:
    """The attributes of `DoubleWellEnv` and
    `DoubleWellVectorEnv` that feed the stepping kernel.

    * ``u_max`` is settable: the assignment is validated as the kwarg (with the stability
      check's force bound) and written into the kernel's task records, so the physics follows
      (``info["u"]`` and the state both use the new bound from the next step on);
    * every other setting (``task``, ``substeps``, ``x_bound``, ...), every physical field
      (``alpha``, ``p``, ``q``, ``delta``, ``gamma``, ``mu``, ``omega``: read from ``params``, the
      episode's under domain randomization), ``params``, ``settings`` and ``dt`` are read-only:
      an assignment raises ``AttributeError`` naming the keyword argument that sets it.

    A class using it keeps its settings in ``_settings`` and implements ``_set_u_max(settings)``.
    """

    __slots__ = ()
    _ENV_ID = "DoubleWell-v0"

    def _fixed(self, name: str):
        raise AttributeError(
            f"{type(self).__name__}.{name} cannot be set: it feeds the stepping kernel and is fixed "
            f"at creation; pass it as a keyword argument, e.g. gym.make({self._ENV_ID!r}, {name}=...) "
            f"(u_max is the one setting that can be changed on a live env)")

    @property
    def params(self) -> OscillatorParams:
        """The physical parameters (the episode's under domain randomization; read-only)."""
        return self._params

    @params.setter
    def params(self, value):
        self._fixed("params")

    @property
    def settings(self) -> EnvSettings:
        """The validated settings (read-only)."""
        return self._settings

    @settings.setter
    def settings(self, value):
        self._fixed("settings")

    @property
    def dt(self) -> float:
        """The control interval ``T/control_steps_per_period`` (read-only)."""
        return self._settings.dt

    @dt.setter
    def dt(self, value):
        self._fixed("dt")

    @property
    def u_max(self) -> float:
        """The force bound ``u = u_max*a`` (settable: validated, written into the kernel's records)."""
        return self._settings.u_max

    @u_max.setter
    def u_max(self, value):
        self._set_u_max(self._settings_with_u_max(value))

    def _settings_with_u_max(self, value) -> EnvSettings:
        st = self._settings
        u_max = check_positive("u_max", value)
        new = dataclasses.replace(st, u_max=u_max)
        for P in ([st.params] + ([self.params] if self.params is not st.params else [])):
            check_physics(P, control_steps_per_period=st.control_steps_per_period,
                          substeps=st.substeps, u_max=u_max, x_bound=st.x_bound,
                          v_bound=st.v_bound, init_x=st.init_x, init_v=st.init_v)
        if st.randomize:
            _check_randomize({name: (lo, hi) for name, lo, hi in st.randomize}, st.params,
                             st.gamma_follows_q, st.control_steps_per_period, st.substeps,
                             {"u_max": u_max, "x_bound": st.x_bound, "v_bound": st.v_bound,
                              "init_x": st.init_x, "init_v": st.init_v})
        return new


def _setting_property(name: str) -> property:
    def fget(self):
        return getattr(self._settings, name)

    def fset(self, value):
        self._fixed(name)

    return property(fget, fset, doc=f"The ``{name}`` setting (read-only; a keyword argument).")


def _field_property(name: str) -> property:
    def fget(self):
        return getattr(self.params, name)

    def fset(self, value):
        self._fixed(name)

    return property(fget, fset, doc=f"``params.{name}`` (read-only; a keyword argument).")


for _name in SETTING_ATTRIBUTES:
    setattr(SettingsAttributes, _name, _setting_property(_name))
for _name in FIELDS:
    setattr(SettingsAttributes, _name, _field_property(_name))
del _name


def check_actions(actions, num_envs: int) -> np.ndarray:
    """The ``(num_envs, 1)`` float64 actions of a vector-env step (clipping is the kernel's).

    A real array (int or float dtype) of shape ``(num_envs, 1)`` or ``(num_envs,)``; a bool,
    complex, string or object array raises ``TypeError``, another shape ``ValueError`` (the
    non-finite check is the step's).
    """
    arr = actions if type(actions) is np.ndarray and actions.dtype.kind in "iuf" else \
        as_real_array(actions, "actions", f"actions must be a real array of shape ({num_envs}, 1)")
    if arr.shape != (num_envs, 1):
        if arr.shape != (num_envs,):
            raise ValueError(f"actions must have shape ({num_envs}, 1), got shape {arr.shape}")
        arr = arr.reshape(num_envs, 1)
    return np.asarray(arr, dtype=np.float64)
