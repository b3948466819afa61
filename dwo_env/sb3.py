"""The SB3 adapter: [`DoubleWellSB3VecEnv`][dwo_env.sb3.DoubleWellSB3VecEnv], an SB3 ``VecEnv`` over
one batched env ([`DoubleWellVectorEnv`][dwo_env.vector_env.DoubleWellVectorEnv], same-step autoreset).

The class subclasses SB3's ``VecEnv``, so this module imports stable-baselines3 (and with it
torch) at its top; no module of ``dwo_env`` imports it at import time:
[`make_sb3_vec_env`][dwo_env.vector_env.make_sb3_vec_env] (the usual way to make one) imports it
when called, so ``import dwo_env`` and ``gym.make_vec`` stay free of SB3. The adapter is given
the batched env (it does not build it), so it does not import ``vector_env``.
"""

from __future__ import annotations

import warnings

import numpy as np
from gymnasium.vector import AutoresetMode
from stable_baselines3.common.vec_env import VecEnv

from .env import DoubleWellEnv
from .render import TRAIL_LENGTH, PhasePlaneRenderer
from .settings import check_actions

__all__ = ["DoubleWellSB3VecEnv"]


class DoubleWellSB3VecEnv(VecEnv):
    """An SB3 ``VecEnv`` of ``num_envs`` DoubleWell-v0 copies stepped by the batched kernel.

    It behaves as SB3's ``DummyVecEnv`` over ``gym.make("DoubleWell-v0", **env_kwargs)`` single
    envs seeded ``seed + i`` (same observations, rewards and infos; tested):

    * same-step autoreset; ``infos[i]`` holds the env's per-step info keys (``t, x, v, u,
      saturated, energy, well, in_well, cost``, ``mu_c, mu_ratio`` for a double well,
      ``target_well`` for jump, ``termination`` when terminated) as Python scalars, and
      ``"TimeLimit.truncated"`` (truncated and not terminated) at every step;
    * at the end of an episode ``infos[i]`` is the info of its last step, with its last
      observation in ``infos[i]["terminal_observation"]``; the returned observation and
      ``reset_infos[i]`` are those of the new episode;
    * ``get_attr``/``set_attr`` reach the batched env (its attributes are shared by all envs:
      ``params``, ``u_max``, ``task``, ``dt``, ``settings``, ...; ``params`` is per env under
      domain randomization; ``render_mode`` and ``metadata`` are the adapter's). ``set_attr``
      follows the env's attribute rules ([`dwo_env.settings.SettingsAttributes`][dwo_env.settings.SettingsAttributes]):
      ``set_attr("u_max", 0.5)`` rebuilds the kernel's records (the physics follows), the other
      settings and the physical fields (``mu``, ...) raise ``AttributeError``; ``env_method``
      supports ``render``, ``get_wrapper_attr``, ``has_wrapper_attr`` and ``set_wrapper_attr``;
    * ``render_mode="rgb_array"``: ``get_images()`` gives one phase-plane frame per env as
      `DoubleWellEnv.render` (so ``VecVideoRecorder`` records it); the trails cost a
      little per step, so leave it ``None`` for training.

    Wrappers that work on it (tested): ``VecMonitor(info_keywords=("cost",))``,
    ``VecNormalize``, ``VecVideoRecorder``.

    Parameters
    ----------
    venv : DoubleWellVectorEnv
        The batched env, made with ``autoreset_mode="same_step"``; ``make_sb3_vec_env(num_envs,
        **env_kwargs)`` makes it as ``DoubleWellVectorEnv(num_envs, autoreset_mode="same_step",
        **env_kwargs)``.
    seed : int, optional
        Env ``i`` is seeded ``seed + i`` at the first reset (SB3's ``VecEnv.seed`` convention).
    render_mode : {None, "rgb_array"}
        ``"rgb_array"`` keeps each env's trail for ``get_images``.
    info_keys : sequence of str, optional
        Only these of the env's info keys go into ``infos`` (``()``: none, only SB3's own
        ``TimeLimit.truncated`` and ``terminal_observation``); default all. Building the
        per-env dicts costs about as much as the batched step itself, so a
        training loop that reads no info key can pass ``()``.
    """

    @staticmethod
    def check_arguments(render_mode, info_keys) -> frozenset | None:
        """``info_keys`` as a frozenset (``None`` stays ``None``) once ``render_mode`` and
        ``info_keys`` are checked; ``ValueError`` naming the bad one otherwise."""
        if info_keys is not None:
            if isinstance(info_keys, str) or not all(isinstance(k, str) for k in info_keys):
                raise ValueError(f"info_keys={info_keys!r} must be a sequence of info key names (or None: all)")
            info_keys = frozenset(info_keys)
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode={render_mode!r}: allowed None or 'rgb_array' (the batched env "
                             "draws frames off-screen; for a window use DoubleWellEnv(render_mode='human'))")
        return info_keys

    _ENV_METHODS = ("render", "get_wrapper_attr", "has_wrapper_attr", "set_wrapper_attr")

    def __init__(self, venv, seed: int | None = None, render_mode: str | None = None, info_keys=None):
        if getattr(venv, "autoreset_mode", None) is not AutoresetMode.SAME_STEP:
            raise ValueError("venv must be a DoubleWellVectorEnv with autoreset_mode='same_step' (SB3's "
                             f"convention), got {venv!r}")
        info_keys = self.check_arguments(render_mode, info_keys)
        num_envs = venv.num_envs
        self._info_keys = info_keys
        self.venv = venv
        self.render_mode = render_mode
        self._env_metadata = {"render_modes": list(DoubleWellEnv.metadata["render_modes"]),
                              "render_fps": DoubleWellEnv.metadata["render_fps"]}
        super().__init__(num_envs, self.venv.single_observation_space, self.venv.single_action_space)
        # SB3's VecEnv sets metadata from render_mode; keep the frame rate for video recorders
        self.metadata = {**self.metadata, "render_fps": DoubleWellEnv.metadata["render_fps"]}
        if seed is not None:
            self.seed(seed)
        self._actions = None
        self._trails = [[] for _ in range(num_envs)] if render_mode else None
        self._renderers: list = [None] * num_envs
        self._t = np.zeros(num_envs)
        self._u = np.zeros(num_envs)

    @property
    def u_max(self) -> float:
        """The batched env's force bound (``set_attr("u_max", ...)`` changes it, records and all)."""
        return self.venv.u_max

    # ---------------------------------------------------------------- infos
    def _rows(self, infos: dict) -> list[dict]:
        """Per-env dicts of the vector env's info arrays (masked keys only where set)."""
        full, partial = {}, []
        for key, val in infos.items():
            if key.startswith("_") or key in ("final_obs", "final_info"):
                continue
            if self._info_keys is not None and key not in self._info_keys:
                continue
            mask = infos.get("_" + key)
            # tolist: Python scalars, as a single env's info holds
            if mask is None or mask.all():
                full[key] = val.tolist()
            else:
                partial.append((key, val, mask))
        keys = list(full)
        out = [dict(zip(keys, row)) for row in zip(*full.values())] if full else \
            [{} for _ in range(self.num_envs)]
        for key, val, mask in partial:
            for i in np.flatnonzero(mask):
                item = val[i]
                out[i][key] = item.item() if isinstance(item, np.generic) else item
        return out

    def _record(self, infos: dict, idx=None):
        if self._trails is None:
            return
        for i in range(self.num_envs) if idx is None else idx:
            self._trails[i].append((float(infos["x"][i]), float(infos["v"][i])))
            del self._trails[i][:-TRAIL_LENGTH]
        self._t = np.asarray(infos["t"], dtype=float).copy()
        self._u = np.asarray(infos["u"], dtype=float).copy()

    # ---------------------------------------------------------------- VecEnv API
    def reset(self):
        seeds = None if all(s is None for s in self._seeds) else self._seeds
        if seeds is not None and any(s is None for s in seeds):
            raise ValueError("seed: either all envs get a seed or none (the batched env seeds them together)")
        opts = self._options
        options = None
        if any(opts):
            keys = set(opts[0])
            if any(set(o) != keys for o in opts):
                raise ValueError("set_options: every env needs the same option keys (the batched env "
                                 "resets them together); give per-env values, or one dict for all")
            options = {k: np.array([o[k] for o in opts]) for k in keys}
        obs, infos = self.venv.reset(seed=seeds, options=options)
        self._reset_seeds()
        self._reset_options()
        self.reset_infos = self._rows(infos)
        if self._trails is not None:
            self._trails = [[] for _ in range(self.num_envs)]
            self._record(infos)
        return obs

    def step_async(self, actions):
        # refused here, where the caller passed them (the batched env's step checks them again)
        self._actions = check_actions(actions, self.num_envs)

    def step_wait(self):
        obs, r, term, trunc, infos = self.venv.step(self._actions)
        dones = term | trunc
        out = self._rows(infos)
        if dones.any():
            final = self._rows(infos["final_info"])
            for i in np.flatnonzero(dones):
                # the new episode's reset info (a reset reports no cost, no termination)
                self.reset_infos[i] = {k: v for k, v in out[i].items() if k not in ("cost", "termination")}
                out[i] = final[i]
                out[i]["terminal_observation"] = infos["final_obs"][i]
                if self._trails is not None:
                    self._trails[i] = []
        for i in range(self.num_envs):
            out[i]["TimeLimit.truncated"] = bool(trunc[i] and not term[i])
        self._record(infos)
        return obs, r.astype(np.float32), dones, out

    def close(self):
        for rnd in self._renderers:
            if rnd is not None:
                rnd.close()
        self._renderers = [None] * self.num_envs

    def get_images(self):
        if self.render_mode != "rgb_array":
            warnings.warn(f"The render mode is {self.render_mode}; pass render_mode='rgb_array' "
                          "to make_sb3_vec_env (or DoubleWellSB3VecEnv) to get frames")
            return [None] * self.num_envs
        return [self._frame(i) for i in range(self.num_envs)]

    def _frame(self, i: int) -> np.ndarray:
        if not self._trails[i]:
            raise RuntimeError("render() called before reset()")
        if self._renderers[i] is None:
            self._renderers[i] = PhasePlaneRenderer()
        xs, vs = zip(*self._trails[i])
        return self._renderers[i].draw(self._params(i), xs, vs, float(self._t[i]), float(self._u[i]))

    def _params(self, i: int):
        return self.venv._row_params(i)

    def get_attr(self, attr_name, indices=None):
        idx = list(self._get_indices(indices))
        if attr_name == "render_mode":
            return [self.render_mode for _ in idx]
        if attr_name == "metadata":
            return [dict(self._env_metadata) for _ in idx]
        if attr_name in ("params", "alpha", "p", "q", "delta", "gamma", "mu", "omega"):
            vals = [self._params(i) for i in idx]
            return vals if attr_name == "params" else [getattr(v, attr_name) for v in vals]
        if not hasattr(self.venv, attr_name) or attr_name.startswith("_"):
            raise AttributeError(f"the DoubleWell env has no attribute {attr_name!r}")
        val = getattr(self.venv, attr_name)
        return [val for _ in idx]

    def set_attr(self, attr_name, value, indices=None):
        idx = list(self._get_indices(indices))
        if sorted(idx) != list(range(self.num_envs)):
            raise ValueError(f"set_attr({attr_name!r}, indices={indices!r}): the envs share one "
                             "batched env, so an attribute can only be set for all of them "
                             "(indices=None)")
        if attr_name == "render_mode":
            raise ValueError("render_mode is fixed at creation: make_sb3_vec_env(render_mode=...)")
        setattr(self.venv, attr_name, value)

    def env_method(self, method_name, *method_args, indices=None, **method_kwargs):
        idx = list(self._get_indices(indices))
        if method_name == "render":
            if self.render_mode != "rgb_array":
                return [None for _ in idx]
            return [self._frame(i) for i in idx]
        if method_name in ("get_wrapper_attr", "has_wrapper_attr"):
            name = method_args[0] if method_args else method_kwargs["name"]
            try:
                vals = self.get_attr(name, idx)
            except AttributeError:
                if method_name == "has_wrapper_attr":
                    return [False for _ in idx]
                raise
            return [True for _ in idx] if method_name == "has_wrapper_attr" else vals
        if method_name == "set_wrapper_attr":
            name, value = method_args[:2] if len(method_args) >= 2 else \
                (method_kwargs["name"], method_kwargs["value"])
            self.set_attr(name, value, idx)
            return [None for _ in idx]
        raise AttributeError(f"env_method({method_name!r}): the batched env supports "
                             f"{self._ENV_METHODS} (its envs are rows of one vector env, not "
                             "separate env objects)")

    def env_is_wrapped(self, wrapper_class, indices=None):
        return [False for _ in self._get_indices(indices)]
