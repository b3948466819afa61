"""The closed-loop diagnostics' settings ([`ControlSettings`][analysis.control.ControlSettings]): a
documented subset of the env's settings ([`dwo_env.settings.EnvSettings`][dwo_env.settings.EnvSettings]).

The diagnostics run the env's step kernel, so their control settings are the env's: the same
field names, the same defaults (taken from ``EnvSettings``) and the same validation
([`dwo_env.settings.make_settings`][dwo_env.settings.make_settings]). Only the fields the closed
loop reads are kept (the control grid, ``u_max``, the task and its observation options), plus
the first commanded well, which the env draws at reset and the diagnostics take as given. The
policy protocol and its adapters live in [`dwo_env.policies`][dwo_env.policies].
"""

from __future__ import annotations

import dataclasses

from dwo_env.settings import EnvSettings, make_settings

__all__ = ["ControlSettings"]

_TASK_OPTIONS = ("target_well", "command_periods", "x_bound", "v_bound")
#: EnvSettings' defaults: the one place the env's settings are defaulted
_ENV = {f.name: f.default for f in dataclasses.fields(EnvSettings)}


@dataclasses.dataclass(frozen=True)
class ControlSettings:
    """Closed-loop settings: the fields of [`EnvSettings`][dwo_env.settings.EnvSettings] the
    closed loop reads, with the env's meaning and defaults (validated by the env's rules), and
    the first commanded well.

    ``control_steps_per_period`` (20), ``u_max`` (0.1), ``task`` ("suppress" or "jump"),
    ``target_well`` (jump: the first commanded well, +1 or -1; default +1), ``command_periods``
    (jump: the command flips every this many forcing periods, 10), ``x_bound``, ``v_bound``
    (10, the observation box; the diagnostics clip observations to it as the env does but do not
    stop a trajectory that leaves it).
    """

    control_steps_per_period: int = _ENV["control_steps_per_period"]
    u_max: float = _ENV["u_max"]
    task: str = _ENV["task"]
    target_well: float = 1.0
    command_periods: float = _ENV["command_periods"]
    x_bound: float = _ENV["x_bound"]
    v_bound: float = _ENV["v_bound"]

    @property
    def command_steps(self) -> int:
        """Control steps per command (jump): the env's rule, ``EnvSettings.command_steps``."""
        return EnvSettings.command_steps.fget(self)

    @classmethod
    def make(cls, control_steps_per_period=_ENV["control_steps_per_period"], u_max=_ENV["u_max"],
             task=_ENV["task"],
             task_options: dict | None = None) -> "ControlSettings":
        """Validate through [`dwo_env.settings.make_settings`][dwo_env.settings.make_settings] (same errors as the env's kwargs)."""
        opts = dict(task_options or {})
        unknown = set(opts) - set(_TASK_OPTIONS)
        if unknown:
            raise ValueError(f"unknown task_options {sorted(unknown)}; allowed {_TASK_OPTIONS}")
        target = opts.pop("target_well", 1.0)
        if target not in (-1, 1):
            raise ValueError(f"target_well={target!r}: allowed -1 or +1")
        # init_x = init_v = 0: the diagnostics draw no starts, so the env's default start box
        # must not bound the observation box
        st = make_settings(task=task, u_max=u_max, control_steps_per_period=control_steps_per_period,
                           init_x=0.0, init_v=0.0, **opts)
        return cls(control_steps_per_period=st.control_steps_per_period, u_max=st.u_max,
                   task=st.task, target_well=float(target), command_periods=st.command_periods,
                   x_bound=st.x_bound, v_bound=st.v_bound)
