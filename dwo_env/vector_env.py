"""Native vector env of DoubleWell-v0 over the batched (SIMD) RK4 kernel, and an SB3 adapter."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from gymnasium import spaces
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from . import dynamics, tasks
from .env import _RESET_OPTIONS, _finite_option, make_settings, melnikov_info

__all__ = ["DoubleWellVectorEnv", "make_sb3_vec_env", "check_actions"]


class DoubleWellVectorEnv(VectorEnv):
    """``num_envs`` copies of :class:`~dwo_env.env.DoubleWellEnv` stepped by one batched kernel.

    Same keyword arguments, observations, rewards and info keys as the single env (infos are
    dicts of arrays with Gymnasium's ``_key`` masks). Env ``i`` behaves bitwise like a single
    env seeded with ``seed + i`` and fed the same actions (tested).

    Autoreset: ``autoreset_mode="next_step"`` (Gymnasium's default): the step after an episode
    ends resets that env, returns its first observation with reward 0 and ignores its action.
    ``"same_step"``: the env is reset in the step that ends it; the last observation is in
    ``infos["final_obs"]`` (rows masked by ``infos["_final_obs"]``) and its info in
    ``infos["final_info"]``. Truncation after ``min(max_episode_steps, max_periods*control_steps)``
    steps (``gym.make_vec`` passes the registration's ``max_episode_steps``).

    Parameters
    ----------
    num_envs : int
        Number of environments.
    autoreset_mode : str or AutoresetMode
        "next_step" (default) or "same_step".
    max_episode_steps : int, optional
        Step limit per episode (as gym.make's TimeLimit).
    **kwargs
        As :class:`~dwo_env.env.DoubleWellEnv`.
    """

    metadata = {"render_modes": [], "autoreset_mode": AutoresetMode.NEXT_STEP}

    def __init__(self, num_envs: int = 1, task: str = "suppress", *, autoreset_mode="next_step",
                 max_episode_steps: int | None = None, render_mode: str | None = None, **kwargs):
        if not isinstance(num_envs, (int, np.integer)) or isinstance(num_envs, bool) or num_envs < 1:
            raise ValueError(f"num_envs={num_envs!r} is out of range: allowed an integer >= 1")
        if render_mode is not None:
            raise ValueError(f"render_mode={render_mode!r}: the vector env does not render; "
                             "use DoubleWellEnv(render_mode=...)")
        mode = AutoresetMode(autoreset_mode) if isinstance(autoreset_mode, AutoresetMode) else \
            {"next_step": AutoresetMode.NEXT_STEP, "same_step": AutoresetMode.SAME_STEP}.get(
                str(autoreset_mode).lower())
        if mode is None:
            raise ValueError(f"autoreset_mode={autoreset_mode!r}: allowed 'next_step' or 'same_step'")
        self.metadata = {**self.metadata, "autoreset_mode": mode}
        self.autoreset_mode = mode
        self.settings = st = make_settings(task=task, **kwargs)
        self.num_envs = N = int(num_envs)
        self.params = st.params
        self.task = st.task
        self.u_max = st.u_max
        self.dt = st.dt
        self.max_steps = st.max_steps
        if max_episode_steps is not None:
            if not isinstance(max_episode_steps, (int, np.integer)) or max_episode_steps < 1:
                raise ValueError(f"max_episode_steps={max_episode_steps!r}: allowed an integer >= 1")
            self.max_steps = min(self.max_steps, int(max_episode_steps))
        self.single_action_space = spaces.Box(-1.0, 1.0, shape=(1,), dtype=np.float32)
        self.action_space = batch_space(self.single_action_space, N)
        self.single_observation_space = st.observation_space()
        self.observation_space = batch_space(self.single_observation_space, N)
        self.render_mode = None
        # kernel arguments
        self._P = st.params.as_array()
        self._pm, self._qm = dynamics.modes(self._P)
        self._kernel = dynamics.batch_kernel(self._pm, self._qm)
        # per-env rows (identical unless randomized: then each reset redraws its env's row and
        # the step uses the per-row RK4 kernel)
        self._randomized = bool(st.randomize)
        self._Pn = np.tile(self._P, (N, 1))
        self._pmn = np.full(N, self._pm, dtype=np.int64)
        self._qmn = np.full(N, self._qm, dtype=np.int64)
        self._scn = np.tile(tasks.pack_scales(st), (N, 1))
        self._pobs = np.tile(st.param_obs(st.params), (N, 1)) if st.observe_params else None
        self._melnikov = {key: np.full(N, val) for key, val in melnikov_info(st.params).items()}
        for arr in self._melnikov.values():
            arr.flags.writeable = self._randomized
        # state (structure of arrays)
        self._x = np.zeros(N)
        self._v = np.zeros(N)
        self._c = np.ones(N)
        self._s = np.zeros(N)
        self._t0 = np.zeros(N)
        self._k = np.zeros(N, dtype=np.int64)
        self._target0 = np.ones(N)
        m = st.control_steps_per_period
        self._buf_x = np.zeros((m, N))
        self._buf_v = np.zeros((m, N))
        self._rngs: list[np.random.Generator] | None = None
        self._prev_done = np.zeros(N, dtype=bool)
        self._all = np.ones(N, dtype=bool)
        self._started = False

    # ------------------------------------------------------------------ helpers
    def _seed(self, seed):
        N = self.num_envs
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
        st = self.settings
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
            x0 = _option_array(options, "x0", x0, idx, self.num_envs, st.x_bound, "x_bound")
            v0 = _option_array(options, "v0", v0, idx, self.num_envs, st.v_bound, "v_bound")
            t0 = _option_array(options, "t0", t0, idx, self.num_envs)
            if "target_well" in options:
                tw = np.broadcast_to(np.asarray(options["target_well"], dtype=float), (self.num_envs,))[idx]
                if not np.all(np.isin(tw, (-1.0, 1.0))):
                    raise ValueError(f"target_well={options['target_well']!r}: allowed -1 or +1")
                tg0 = tw
        tasks.reset_batch(idx, x0, v0, t0, self.params.omega, self._x, self._v, self._c, self._s,
                          self._k, self._buf_x, self._buf_v)
        self._t0[idx] = t0
        self._target0[idx] = tg0

    def _set_row(self, i: int, params):
        """Env ``i`` gets the parameters ``params`` (a randomized episode's draw)."""
        P = params.as_array()
        self._Pn[i] = P
        self._pmn[i], self._qmn[i] = dynamics.modes(P)
        self._scn[i] = tasks.pack_scales(self.settings.for_params(params))
        if self._pobs is not None:
            self._pobs[i] = self.settings.param_obs(params)
        for key, val in melnikov_info(params).items():
            self._melnikov[key][i] = val

    def _with_params(self, obs: np.ndarray) -> np.ndarray:
        return obs if self._pobs is None else np.concatenate([obs, self._pobs], axis=1)

    def _obs_all(self) -> np.ndarray:
        st = self.settings
        obs = np.empty((self.num_envs, tasks.OBS_DIM[self.task]), dtype=np.float32)
        tg = self._targets_now()
        m = self._buf_x.shape[0]
        j = self._k % m
        cols = np.arange(self.num_envs)
        tasks.write_obs(st.task_code, self._x, self._v, self._c, self._s, self._buf_x[j, cols],
                        self._buf_v[j, cols], tg, st.x_bound, st.v_bound, obs)
        return self._with_params(obs)

    def _infos(self, u, sat, H, target, status=None, t=None, well=None) -> dict[str, Any]:
        x = self._x
        if t is None:
            t = self._t0 + self._k * self.dt
        if well is None:
            well = np.sign(x).astype(np.int64)
        infos = {"t": t, "x": x.copy(), "v": self._v.copy(), "u": u,
                 "saturated": sat, "energy": H, "well": well, "in_well": H < 0.0}
        if self.task == "jump":
            infos["target_well"] = target.astype(np.int64)
        infos.update({key: val.copy() for key, val in self._melnikov.items()} if self._randomized
                     else self._melnikov)
        for key in list(infos):
            infos["_" + key] = self._all
        if status is not None and status.any():
            term = np.full(self.num_envs, None, dtype=object)
            for code, reason in tasks.TERMINATION_REASONS.items():
                term[status == code] = reason
            infos["termination"] = term
            infos["_termination"] = status != 0
        return infos

    def _energy(self):
        return tasks.energy_rows(self._x, self._v, self._Pn, self._qmn)

    def _targets_now(self):
        st = self.settings
        return np.where((self._k // st.command_steps) % 2 == 0, self._target0, -self._target0)

    # ------------------------------------------------------------------ API
    def reset(self, *, seed: int | list[int] | None = None, options: dict[str, Any] | None = None):
        """Reset all envs; ``seed`` int seeds env i with ``seed + i``; options as the single env
        (scalars or arrays of length num_envs)."""
        if seed is not None or self._rngs is None:
            self._seed(seed)
        idx = np.arange(self.num_envs)
        self._reset_envs(idx, options)
        self._prev_done[:] = False
        self._started = True
        N = self.num_envs
        infos = self._infos(np.zeros(N), np.zeros(N, bool), self._energy(), self._targets_now())
        return self._obs_all(), infos

    def step(self, actions):
        if not self._started:
            raise RuntimeError("DoubleWellVectorEnv.step() called before reset(); call reset() first")
        N = self.num_envs
        acts = check_actions(actions, N)
        st = self.settings
        a, u, x_old, v_old = np.empty(N), np.empty(N), np.empty(N), np.empty(N)
        sat = np.empty(N, dtype=bool)
        if tasks.pre_step_batch(acts, self.u_max, self._x, self._v, x_old, v_old, a, u, sat):
            raise ValueError("actions contain non-finite values; allowed: finite numbers (clipped to [-1, 1])")
        if self._randomized:
            dynamics.rk4_batch_rows(self._x, self._v, self._c, self._s, u, st.h, st.substeps,
                                    self._Pn, self._pmn, self._qmn)
        else:
            self._kernel(self._x, self._v, self._c, self._s, u, st.h, st.substeps, self._P, self._pm, self._qm)
        H, r, target, t, cost = np.empty(N), np.empty(N), np.empty(N), np.empty(N), np.empty(N)
        status = np.empty(N, dtype=np.int64)
        well = np.empty(N, dtype=np.int64)
        obs = np.empty((N, tasks.OBS_DIM[self.task]), dtype=np.float32)
        tasks.post_step_batch(st.task_code, x_old, v_old, self._x, self._v, self._c, self._s,
                              self._k, a, self._Pn, self._qmn, self._buf_x, self._buf_v, self._target0,
                              self._t0, self.dt, st.command_steps, self._scn, H, r, cost, status, target,
                              obs, t, well)
        obs = self._with_params(obs)
        terminated = status != 0
        truncated = self._k >= self.max_steps
        infos = self._infos(u, sat, H, target, status, t, well)
        infos["cost"] = cost
        infos["_cost"] = self._all
        if self.autoreset_mode == AutoresetMode.NEXT_STEP:
            if self._prev_done.any():
                idx = np.flatnonzero(self._prev_done)
                self._reset_envs(idx)
                r[idx] = 0.0
                terminated[idx] = False
                truncated[idx] = False
                obs[idx] = self._obs_all()[idx]
                self._patch_infos(infos, idx)
            self._prev_done = terminated | truncated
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
        fresh = {"t": self._t0 + self._k * self.dt, "x": self._x, "v": self._v, "energy": H,
                 "well": np.sign(self._x).astype(np.int64), "in_well": H < 0.0}
        if self.task == "jump":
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


def check_actions(actions, num_envs: int) -> np.ndarray:
    """The ``(num_envs, 1)`` float64 actions of a vector-env step (clipping is the kernel's).

    A real array (int or float dtype) of shape ``(num_envs, 1)`` or ``(num_envs,)``; a bool,
    complex, string or object array raises ``TypeError``, another shape ``ValueError`` (the
    non-finite check is the step's).
    """
    arr = np.asarray(actions)
    if arr.dtype.kind not in "iuf":
        raise TypeError(f"actions must be a real array of shape ({num_envs}, 1) (got dtype {arr.dtype}); "
                        "allowed: finite numbers (clipped to [-1, 1])")
    if arr.shape != (num_envs, 1):
        if arr.shape != (num_envs,):
            raise ValueError(f"actions must have shape ({num_envs}, 1), got shape {arr.shape}")
        arr = arr.reshape(num_envs, 1)
    return np.asarray(arr, dtype=np.float64)


def _option_array(options, name, default, idx, N, bound=math.inf, bound_name=None):
    if name not in options:
        return default
    raw = np.asarray(options[name])
    if raw.dtype.kind not in "iuf":
        raise TypeError(f"reset option {name}={options[name]!r} must be a real number or a real array "
                        f"of length num_envs={N} (got dtype {raw.dtype})")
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


def make_sb3_vec_env(num_envs: int = 8, seed: int | None = None, **env_kwargs):
    """An SB3 ``VecEnv`` of ``num_envs`` DoubleWell-v0 copies stepped by the batched kernel.

    SB3's convention: same-step autoreset, the last observation of an episode in
    ``infos[i]["terminal_observation"]``, ``infos[i]["TimeLimit.truncated"]`` on truncation.
    ``env_kwargs`` are DoubleWellEnv's arguments (plus ``max_episode_steps``).
    """
    from stable_baselines3.common.vec_env import VecEnv

    class _DoubleWellSB3VecEnv(VecEnv):
        def __init__(self):
            kw = dict(env_kwargs)
            kw.setdefault("max_episode_steps", 2000)
            self.venv = DoubleWellVectorEnv(num_envs, autoreset_mode="same_step", **kw)
            super().__init__(num_envs, self.venv.single_observation_space, self.venv.single_action_space)
            self._seed_value = seed
            self._actions = None
            self.render_mode = None
            self.u_max = self.venv.u_max

        def reset(self):
            obs, infos = self.venv.reset(seed=self._seed_value)
            self._seed_value = None
            self.reset_infos = [{} for _ in range(self.num_envs)]
            return obs

        def step_async(self, actions):
            self._actions = check_actions(actions, self.num_envs)

        def step_wait(self):
            obs, r, term, trunc, infos = self.venv.step(self._actions)
            dones = term | trunc
            out = [{} for _ in range(self.num_envs)]
            if dones.any():
                final = infos["final_obs"]
                for i in np.flatnonzero(dones):
                    out[i]["terminal_observation"] = final[i]
                    out[i]["TimeLimit.truncated"] = bool(trunc[i] and not term[i])
                    out[i]["episode_info"] = {k: infos["final_info"][k][i] for k in ("x", "v", "energy")}
            return obs, r.astype(np.float32), dones, out

        def seed(self, seed=None):
            self._seed_value = seed
            return [None if seed is None else seed + i for i in range(self.num_envs)]

        def close(self):
            pass

        def get_attr(self, attr_name, indices=None):
            return [getattr(self.venv, attr_name) for _ in self._get_indices(indices)]

        def set_attr(self, attr_name, value, indices=None):
            setattr(self.venv, attr_name, value)

        def env_method(self, method_name, *method_args, indices=None, **method_kwargs):
            raise NotImplementedError("per-env methods are not available on the batched env")

        def env_is_wrapped(self, wrapper_class, indices=None):
            return [False for _ in self._get_indices(indices)]

    return _DoubleWellSB3VecEnv()
