"""Native vector env of DoubleWell-v0 over the batched (SIMD) RK4 kernel, and an SB3 adapter."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from gymnasium import spaces
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from . import core, tasks
from .params import FIELDS, OscillatorParams
from .settings import (_RESET_OPTIONS, MAX_STEP_COUNT, PHASE_LIMIT, SettingsAttributes, as_real_array,
                       check_actions, make_settings, melnikov_info, target_wells)
from .validation import check_number, show

__all__ = ["DoubleWellVectorEnv", "make_sb3_vec_env", "check_actions"]


#: Largest ``num_envs`` (each env holds ~100 float64 of state, ring buffer and records).
MAX_NUM_ENVS = 10**7

_AUTORESET = {"nextstep": AutoresetMode.NEXT_STEP, "samestep": AutoresetMode.SAME_STEP}


def _autoreset_mode(mode) -> AutoresetMode:
    """An `AutoresetMode` from the enum or a string ("next_step", "NextStep", "same_step",
    "SameStep", any case); ``DISABLED`` is refused (the env resets its rows itself)."""
    if isinstance(mode, AutoresetMode):
        out = mode
    elif isinstance(mode, str):
        out = _AUTORESET.get(mode.replace("_", "").replace("-", "").lower())
        if out is None and mode.lower() == "disabled":
            out = AutoresetMode.DISABLED
    else:
        out = None
    if out is None or out == AutoresetMode.DISABLED:
        raise ValueError(f"autoreset_mode={mode!r}: allowed AutoresetMode.NEXT_STEP ('next_step', "
                         "'NextStep') or AutoresetMode.SAME_STEP ('same_step', 'SameStep')"
                         + ("; AutoresetMode.DISABLED is not supported (episodes end and reset by "
                            "rows)" if out == AutoresetMode.DISABLED else ""))
    return out


class DoubleWellVectorEnv(SettingsAttributes, VectorEnv):
    """``num_envs`` copies of `DoubleWellEnv` stepped by one batched kernel.

    Same keyword arguments, observations, rewards and info keys as the single env (infos are
    dicts of arrays with Gymnasium's ``_key`` masks). Env ``i`` behaves bitwise like a single
    env seeded with ``seed + i`` and fed the same actions (tested).

    Autoreset: ``autoreset_mode="next_step"`` (Gymnasium's default): the step after an episode
    ends resets that env, returns its first observation with reward 0 and ignores its action.
    ``"same_step"``: the env is reset in the step that ends it; the last observation is in
    ``infos["final_obs"]`` (rows masked by ``infos["_final_obs"]``) and its info in
    ``infos["final_info"]``. Truncation after ``max_periods*control_steps_per_period`` steps, or
    after ``max_episode_steps`` when that is given and shorter (the registrations set none, so
    ``gym.make_vec(..., max_periods=500)`` runs 500 periods, as ``gym.make`` does).

    Parameters
    ----------
    num_envs : int
        Number of environments.
    autoreset_mode : str or AutoresetMode
        "next_step" (default) or "same_step".
    max_episode_steps : int, optional
        Step limit per episode (as gym.make's TimeLimit).
    **kwargs
        As `DoubleWellEnv`.
    """

    metadata = {"render_modes": [], "autoreset_mode": AutoresetMode.NEXT_STEP}

    def __init__(self, num_envs: int = 1, task: str = "suppress", *, autoreset_mode="next_step",
                 max_episode_steps: int | None = None, render_mode: str | None = None, **kwargs):
        if isinstance(num_envs, (bool, np.bool_)) or not isinstance(num_envs, (int, np.integer)):
            raise ValueError(f"num_envs={num_envs!r} is out of range: allowed an integer 1 <= "
                             f"num_envs <= {MAX_NUM_ENVS:.0e}")
        if not 1 <= num_envs <= MAX_NUM_ENVS:
            raise ValueError(f"num_envs={show(num_envs)} is out of range: allowed an integer 1 <= "
                             f"num_envs <= {MAX_NUM_ENVS:.0e}")
        if render_mode is not None:
            raise ValueError(f"render_mode={render_mode!r}: the vector env does not render; "
                             "use DoubleWellEnv(render_mode=...)")
        mode = _autoreset_mode(autoreset_mode)
        self.metadata = {**self.metadata, "autoreset_mode": mode}
        self.autoreset_mode = mode
        self._settings = st = make_settings(task=task, **kwargs)
        self._num_envs = N = int(num_envs)
        self._params = st.params
        self._dt = st.dt
        self._task_name = st.task
        self._max_steps = st.max_steps
        if max_episode_steps is not None:
            mes = check_number("max_episode_steps", max_episode_steps, low=1, high=MAX_STEP_COUNT,
                               integer=True)
            self._max_steps = min(self._max_steps, mes)
        self.single_action_space = spaces.Box(-1.0, 1.0, shape=(1,), dtype=np.float32)
        self.action_space = batch_space(self.single_action_space, N)
        self.single_observation_space = st.observation_space()
        self.observation_space = batch_space(self.single_observation_space, N)
        self.render_mode = None
        # the stepping core's records (dwo_env.core): physics and task rows (one shared row, or
        # one per env when randomized: then each reset redraws its env's row), the state (structure
        # of arrays) and the step kernel compiled for them
        self._randomized = rows_differ = bool(st.randomize)
        n_rows = N if rows_differ else 1
        self._physics = core.physics_record(st.params, n_rows)
        self._task = core.task_record(st, n_rows)
        self._task["max_steps"] = self._max_steps
        self._state = core.new_state(N, st.control_steps_per_period)
        self._state_handle = core.state_handle(self._state)
        self._pobs = np.tile(st.param_obs(st.params), (N, 1)) if st.observe_params else None
        self._melnikov = {key: np.full(N, val) for key, val in melnikov_info(st.params).items()}
        for arr in self._melnikov.values():
            arr.flags.writeable = self._randomized
        # (through numba's dispatcher: its ~4 us of argument typing per call is small beside a
        # batch step, and it checks the argument types)
        self._step_kernel = core.closed_loop_kernel(
            self._physics["p_mode"][0], self._physics["q_mode"][0], per_row=rows_differ)
        self._rngs: list[np.random.Generator] | None = None
        self._prev_done = np.zeros(N, dtype=bool)
        self._no_done = np.zeros(N, dtype=bool)
        self._no_done.flags.writeable = False
        self._n_prev_done = 0
        self._all = np.ones(N, dtype=bool)
        self._started = False

    # ------------------------------------------------------------------ attributes
    @property
    def num_envs(self) -> int:
        """Number of environments (read-only)."""
        return self._num_envs

    @num_envs.setter
    def num_envs(self, value):
        raise AttributeError("DoubleWellVectorEnv.num_envs cannot be set: it sizes the batched "
                             "state; make a new env, DoubleWellVectorEnv(num_envs=...)")

    @property
    def max_steps(self) -> int:
        """Steps per episode: ``max_periods*control_steps_per_period``, or ``max_episode_steps``
        when shorter (read-only)."""
        return self._max_steps

    @max_steps.setter
    def max_steps(self, value):
        self._fixed("max_steps")

    def _set_u_max(self, settings):
        """A new force bound (``venv.u_max = ...``, ``set_attr``): every row's task record follows."""
        self._settings = settings
        self._task["u_max"] = settings.u_max

    def get_attr(self, name: str) -> tuple:
        """Gymnasium's ``get_attr``: the attribute ``name`` of each env (a tuple of ``num_envs``).

        The envs are rows of one batched env, so a shared attribute (``u_max``, ``task``, ``dt``,
        ``settings``, ...) is the same object for all; ``params`` (and the fields ``mu``, ...)
        are per env under domain randomization. Private names are refused.
        """
        return self.call(name)

    def call(self, name: str, *args, **kwargs) -> tuple:
        """Gymnasium's ``call``: ``name`` of each env, called with ``args``/``kwargs`` if it is a
        method (a tuple of ``num_envs`` results).

        The envs are rows of one batched env: a method of the vector env would act on all rows
        at once, so only attributes are supported here (``AttributeError`` for a method, since
        calling, e.g., ``reset`` once per env would reset the batch ``num_envs`` times).
        """
        if not isinstance(name, str) or name.startswith("_"):
            raise AttributeError(f"the DoubleWell env has no public attribute {name!r}")
        if name in ("params",) + tuple(f for f in ("alpha", "p", "q", "delta", "gamma", "mu", "omega")):
            vals = [self._row_params(i) for i in range(self._num_envs)]
            return tuple(v if name == "params" else getattr(v, name) for v in vals)
        if not hasattr(self, name):
            raise AttributeError(f"the DoubleWell env has no attribute {name!r}")
        val = getattr(self, name)
        if callable(val):
            raise AttributeError(f"call({name!r}): {name} is a method of the batched env (it acts on "
                                 "all rows at once); call it on the vector env itself")
        if args or kwargs:
            raise TypeError(f"call({name!r}, ...): {name} is an attribute, not a method")
        return tuple(val for _ in range(self._num_envs))

    def set_attr(self, name: str, values) -> None:
        """Gymnasium's ``set_attr``: ``values`` a list/tuple of one value per env, or one value
        for all.

        The envs share one batched env, so every env must get the same value (``ValueError``
        otherwise); the attributes that feed the kernel follow [`SettingsAttributes`][dwo_env.settings.SettingsAttributes]
        (``u_max`` settable with the records rebuilt, the others ``AttributeError``).
        """
        if not isinstance(name, str) or name.startswith("_"):
            raise AttributeError(f"set_attr({name!r}): allowed a public attribute name")
        if isinstance(values, (list, tuple)):
            if len(values) != self._num_envs:
                raise ValueError(f"set_attr({name!r}): got {len(values)} values for "
                                 f"num_envs={self._num_envs}; give one per env or a single value")
            first = values[0]
            if any(not _same(v, first) for v in values[1:]):
                raise ValueError(f"set_attr({name!r}): the envs share one batched env, so every env "
                                 "must get the same value")
            values = first
        setattr(self, name, values)

    def _row_params(self, i: int):
        if not self._randomized:
            return self._params

        row = self._physics[i]
        return OscillatorParams(**{name: float(row[name]) for name in FIELDS})

    # ------------------------------------------------------------------ helpers
    def _seed(self, seed):
        N = self._num_envs
        if seed is None:
            seeds = [None] * N
        elif isinstance(seed, (int, np.integer)):
            seeds = [int(seed) + i for i in range(N)]
        else:
            seeds = list(seed)
            if len(seeds) != N:
                raise ValueError(f"seed has {len(seeds)} entries; need num_envs={N}")
        self._rngs = [seeding.np_random(s)[0] for s in seeds]

    def _reset_envs(self, idx: np.ndarray, options: dict | None = None):
        st = self._settings
        draws = np.array([tasks.draw_initial(self._rngs[i], st.init_x, st.init_v) for i in idx])
        x0, v0, tg0 = draws[:, 0], draws[:, 1], draws[:, 2]
        if self._randomized:
            for i in idx:
                self._set_row(i, st.draw_params(self._rngs[i]))
        t0 = np.zeros(len(idx))
        if options:
            unknown = set(options) - set(_RESET_OPTIONS)
            if unknown:
                raise ValueError(f"unknown reset option(s) {sorted(unknown)}; allowed {_RESET_OPTIONS}")
            x0 = _option_array(options, "x0", x0, idx, self._num_envs, st.x_bound, "x_bound")
            v0 = _option_array(options, "v0", v0, idx, self._num_envs, st.v_bound, "v_bound")
            t0 = _option_array(options, "t0", t0, idx, self._num_envs,
                               PHASE_LIMIT / self._params.omega, "1e12/omega")
            if "target_well" in options:
                tg0 = target_wells(options["target_well"], self._num_envs)[idx]
        core.reset_rows(self._state, idx, x0, v0, t0, tg0, self._params.omega)

    def _set_row(self, i: int, params):
        """Env ``i`` gets the parameters ``params`` (a randomized episode's draw)."""
        core.set_physics_row(self._physics, i, params)
        core.set_task_row(self._task, i, self._settings.for_params(params))
        if self._pobs is not None:
            self._pobs[i] = self._settings.param_obs(params)
        for key, val in melnikov_info(params).items():
            self._melnikov[key][i] = val

    def _with_params(self, obs: np.ndarray) -> np.ndarray:
        return obs if self._pobs is None else np.concatenate([obs, self._pobs], axis=1)

    def _obs_all(self) -> np.ndarray:
        obs = np.empty((self._num_envs, tasks.OBS_DIM[self._task_name]), dtype=np.float32)
        core.observe(self._task, self._state_handle, obs, self._randomized)
        return self._with_params(obs)

    def _infos(self, u, sat, H, target, status=None, t=None, x=None, v=None, well=None,
               in_well=None) -> dict[str, Any]:
        state = self._state
        if t is None:
            t = state.t0 + state.k * self._dt
        x = state.x.copy() if x is None else x
        v = state.v.copy() if v is None else v
        if well is None:
            well = np.sign(x).astype(np.int64)
        infos = {"t": t, "x": x, "v": v, "u": u,
                 "saturated": sat, "energy": H, "well": well,
                 "in_well": H < 0.0 if in_well is None else in_well}
        if self._task_name == "jump":
            infos["target_well"] = target.astype(np.int64)
        infos.update({key: val.copy() for key, val in self._melnikov.items()} if self._randomized
                     else self._melnikov)
        for key in list(infos):
            infos["_" + key] = self._all
        if status is not None and status.any():
            term = np.full(self._num_envs, None, dtype=object)
            for code, reason in tasks.TERMINATION_REASONS.items():
                term[status == code] = reason
            infos["termination"] = term
            infos["_termination"] = status != 0
        return infos

    def _energy(self):
        return core.energy(self._physics, self._state.x, self._state.v, self._randomized)

    def _targets_now(self):
        return self._state.target.copy()

    # ------------------------------------------------------------------ API
    def reset(self, *, seed: int | list[int] | None = None, options: dict[str, Any] | None = None):
        """Reset all envs; ``seed`` int seeds env i with ``seed + i``; options as the single env
        (scalars or arrays of length num_envs)."""
        if seed is not None or self._rngs is None:
            self._seed(seed)
        idx = np.arange(self._num_envs)
        self._reset_envs(idx, options)
        self._prev_done = self._no_done
        self._n_prev_done = 0
        self._started = True
        N = self._num_envs
        infos = self._infos(np.zeros(N), np.zeros(N, bool), self._energy(), self._targets_now())
        return self._obs_all(), infos

    def step(self, actions):
        if not self._started:
            raise RuntimeError("DoubleWellVectorEnv.step() called before reset(); call reset() first")
        N = self._num_envs
        acts = check_actions(actions, N)
        rows, obs = core.new_output(N, self._task_name)
        n_bad, n_done, *_ = self._step_kernel(acts.reshape(N), self._physics, self._task,
                                              self._state_handle, rows, obs)
        if n_bad:
            raise ValueError("actions contain non-finite values; allowed: finite numbers (clipped to [-1, 1])")
        # the results are field views of this step's own rows array (not copied: nothing else
        # writes to it)
        r, H, cost, u, sat, status, target, t = (rows[name] for name in (
            "reward", "energy", "cost", "u", "saturated", "status", "target", "t"))
        obs = self._with_params(obs)
        terminated = rows["terminated"]
        truncated = rows["truncated"]
        infos = self._infos(u, sat, H, target, status if n_done else None, t, rows["x"], rows["v"],
                            rows["well"], rows["in_well"])
        infos["cost"] = cost
        infos["_cost"] = self._all
        if self.autoreset_mode == AutoresetMode.NEXT_STEP:
            if self._n_prev_done:
                idx = np.flatnonzero(self._prev_done)
                self._reset_envs(idx)
                r[idx] = 0.0
                terminated[idx] = False
                truncated[idx] = False
                obs[idx] = self._obs_all()[idx]
                self._patch_infos(infos, idx)
                done = terminated | truncated
                self._prev_done, self._n_prev_done = done, int(done.sum())
            elif n_done:  # n_done counts this step's ends (no row was reset in it)
                self._prev_done, self._n_prev_done = terminated | truncated, n_done
            else:
                self._prev_done, self._n_prev_done = self._no_done, 0
        else:
            done = terminated | truncated
            if done.any():
                idx = np.flatnonzero(done)
                infos["final_obs"] = np.where(done[:, None], obs, 0).astype(np.float32)
                infos["_final_obs"] = done
                infos["final_info"] = {k: (val.copy() if isinstance(val, np.ndarray) else val)
                                       for k, val in infos.items()}
                infos["_final_info"] = done
                self._reset_envs(idx)
                obs[idx] = self._obs_all()[idx]
                self._patch_infos(infos, idx)
        return obs, r, terminated, truncated, infos

    def _patch_infos(self, infos, idx):
        """Replace the info rows of the freshly reset envs ``idx`` by their reset info."""
        H = self._energy()
        st = self._state
        fresh = {"t": st.t0 + st.k * self._dt, "x": st.x, "v": st.v, "energy": H,
                 "well": np.sign(st.x).astype(np.int64), "in_well": H < 0.0}
        if self._task_name == "jump":
            fresh["target_well"] = self._targets_now().astype(np.int64)
        for key, val in fresh.items():
            infos[key] = infos[key].copy()
            infos[key][idx] = val[idx]
        infos["u"] = infos["u"].copy()
        infos["u"][idx] = 0.0
        infos["saturated"] = infos["saturated"].copy()
        infos["saturated"][idx] = False
        if self._randomized:  # the new episodes' parameters
            for key, val in self._melnikov.items():
                infos[key][idx] = val[idx]  # infos hold copies

    def close_extras(self, **kwargs):
        pass

    def __getstate__(self):
        state = self.__dict__.copy()
        del state["_state_handle"]  # a numba object: rebuilt on load
        return state

    def __setstate__(self, state):
        self.__dict__.update(state)
        self._state_handle = core.state_handle(self._state)


def _same(a, b) -> bool:
    try:
        return bool(np.all(a == b))
    except Exception:  # noqa: BLE001 (objects without a usable ==)
        return a is b


def _option_array(options, name, default, idx, N, bound=math.inf, bound_name=None):
    if name not in options:
        return default
    raw = as_real_array(options[name], name, f"reset option {name}={show(options[name])} must be a "
                        f"real number or a real array of length num_envs={N}")
    val = raw.astype(float)
    if not np.isfinite(val).all():
        raise ValueError(f"reset option {name} must be finite")
    if bound_name is not None and not np.all(np.abs(val) <= bound):
        raise ValueError(f"reset option {name}={options[name]!r} is out of range: allowed |{name}| <= "
                         f"{bound_name} = {bound!r}")
    try:
        return np.broadcast_to(val, (N,))[idx].astype(float)
    except ValueError:
        raise ValueError(f"reset option {name} must be a scalar or have length num_envs={N}") from None


def make_sb3_vec_env(num_envs: int = 8, seed: int | None = None, render_mode: str | None = None,
                     info_keys=None, **env_kwargs):
    """An SB3 ``VecEnv`` of ``num_envs`` DoubleWell-v0 copies stepped by the batched kernel:
    ``DoubleWellSB3VecEnv(DoubleWellVectorEnv(num_envs, autoreset_mode="same_step", **env_kwargs),
    seed, render_mode, info_keys)``.

    It behaves as SB3's ``DummyVecEnv`` over ``gym.make("DoubleWell-v0", **env_kwargs)`` single
    envs seeded ``seed + i``; what it supports (infos, autoreset, ``get_attr``/``set_attr``,
    ``get_images``, wrappers) is in [`DoubleWellSB3VecEnv`][dwo_env.sb3.DoubleWellSB3VecEnv].
    Needs stable-baselines3 (``pip install "dwo-env[agents]"``).

    Parameters
    ----------
    num_envs : int
        Number of environments.
    seed : int, optional
        Env ``i`` is seeded ``seed + i`` at the first reset (SB3's ``VecEnv.seed`` convention).
    render_mode : {None, "rgb_array"}
        ``"rgb_array"`` keeps each env's trail for ``get_images``.
    info_keys : sequence of str, optional
        Only these of the env's info keys go into ``infos`` (``()``: none); default all.
    **env_kwargs
        `DoubleWellEnv`'s arguments (plus ``max_episode_steps``, a step limit
        below ``max_periods``).

    Returns
    -------
    DoubleWellSB3VecEnv
    """
    # lazy: dwo_env.sb3 imports stable-baselines3 (and torch); importing it here keeps
    # `import dwo_env.vector_env` (and gym.make_vec) free of them
    from .sb3 import DoubleWellSB3VecEnv

    DoubleWellSB3VecEnv.check_arguments(render_mode, info_keys)
    venv = DoubleWellVectorEnv(num_envs, autoreset_mode="same_step", **env_kwargs)
    return DoubleWellSB3VecEnv(venv, seed=seed, render_mode=render_mode, info_keys=info_keys)
