"""Closed-loop settings of the diagnostics ([`ControlSettings`][analysis.policies.ControlSettings]).

The policy protocol and its adapters (``from_sb3``, ``from_callable``, ``zero_policy``,
``as_policy``) live in [`dwo_env.policies`][dwo_env.policies]; this module holds what only the closed-loop
diagnostics need: the env's control and task settings (control steps per period, ``u_max``,
task options) validated by the env's rules.
"""

from __future__ import annotations

import dataclasses

from dwo_env.defaults import CONTROL_STEPS_PER_PERIOD, U_MAX, V_BOUND, X_BOUND

__all__ = ["ControlSettings"]

_TASK_OPTIONS = ("target_well", "command_periods", "x_bound", "v_bound")


@dataclasses.dataclass(frozen=True)
class ControlSettings:
    """Closed-loop settings, with the env's meaning and defaults (validated by the env's rules).

    ``control_steps_per_period`` (20), ``u_max`` (0.1), ``task`` ("suppress" or "jump"),
    ``target_well`` (jump: the first commanded well, +1 or -1; default +1), ``command_periods``
    (jump: the command flips every this many forcing periods, 10), ``x_bound``, ``v_bound``
    (10, the observation box; the diagnostics clip observations to it as the env does but do not
    stop a trajectory that leaves it).
    """

    control_steps_per_period: int = CONTROL_STEPS_PER_PERIOD
    u_max: float = U_MAX
    task: str = "suppress"
    target_well: float = 1.0
    command_periods: float = 10.0
    x_bound: float = X_BOUND
    v_bound: float = V_BOUND

    @property
    def command_steps(self) -> int:
        return max(1, int(round(self.command_periods * self.control_steps_per_period)))

    @classmethod
    def make(cls, control_steps_per_period=CONTROL_STEPS_PER_PERIOD, u_max=0.1, task="suppress",
             task_options: dict | None = None) -> "ControlSettings":
        """Validate through [`dwo_env.settings.make_settings`][dwo_env.settings.make_settings] (same errors as the env's kwargs)."""
        from dwo_env.settings import make_settings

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
