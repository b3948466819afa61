"""The closed-loop diagnostics' settings: the env's own [`EnvSettings`][dwo_env.settings.EnvSettings].

One settings concept serves the env and the diagnostics. The closed loop runs the env's step
kernel, so its control settings are the env's:
[`closed_loop_settings`][analysis.control.closed_loop_settings] validates the diagnostics'
arguments through the env's [`make_settings`][dwo_env.settings.make_settings] (the same names,
defaults and errors as the env's kwargs), and the driver stores and reads the resulting
``EnvSettings`` (it writes the kernel's task record from it with `dwo_env.core.task_record`, as
the envs do). Of its fields the closed loop reads the control grid, ``u_max``, the task and its
observation options (``command_periods``, ``x_bound``, ``v_bound``); the reward fields keep the
env's defaults and are not reported; ``params`` and ``substeps`` are the run's (the physics
being analysed, ``steps_per_period/control_steps_per_period``).

The first commanded well (jump) is not a setting: in the env it is the reset option
``target_well``, drawn at reset when not given, and in the diagnostics it is likewise an initial
condition of the run, a separate argument ``target_well`` (+1 or -1) beside ``x0`` and ``v0``.
Adding it to ``EnvSettings`` would make it an env keyword argument the env then ignores (or a
change of the env's behaviour); a second settings record for the diagnostics (the former
``ControlSettings``, a copy of seven of these fields) would be a second concept to keep in step.
So the settings stay the env's and the well stays where the env keeps it.
"""

from __future__ import annotations

import numpy as np

from dwo_env.defaults import CONTROL_STEPS_PER_PERIOD, U_MAX
from dwo_env.settings import EnvSettings, make_settings

__all__ = ["closed_loop_settings", "settings_record", "TASK_OPTIONS"]

#: The keys of the diagnostics' ``task_options``: the first commanded well and the env settings
#: of the task's observation.
TASK_OPTIONS = ("target_well", "command_periods", "x_bound", "v_bound")
#: The settings a closed-loop run reports (a map's fingerprint): the fields it reads, in order.
_RECORD = ("control_steps_per_period", "u_max", "task", "target_well", "command_periods",
           "x_bound", "v_bound")


def closed_loop_settings(control_steps_per_period: int = CONTROL_STEPS_PER_PERIOD,
                         u_max: float = U_MAX, task: str = "suppress",
                         task_options: dict | None = None) -> tuple[EnvSettings, float]:
    """The env settings of a closed loop and its first commanded well, validated as the env's.

    Parameters
    ----------
    control_steps_per_period, u_max, task
        As the env's keyword arguments (defaults 20, 0.1, "suppress").
    task_options : dict, optional
        ``target_well`` (jump: the first commanded well, +1 or -1, as the env's reset option;
        default +1), ``command_periods`` (jump: the command flips every this many forcing
        periods; default 10), ``x_bound``, ``v_bound`` (the observation box, default 10: the
        diagnostics clip observations to it as the env does but do not stop a trajectory that
        leaves it).

    Returns
    -------
    settings : EnvSettings
        Built by [`make_settings`][dwo_env.settings.make_settings] (same errors as the env's
        kwargs) with ``init_x = init_v = 0`` (the diagnostics draw no starts) and the default
        physics; the driver replaces ``params`` and ``substeps`` with the run's.
    target_well : float
        +1.0 or -1.0.

    Raises
    ------
    ValueError
        For an unknown ``task_options`` key, a ``target_well`` other than +1 or -1, or a
        setting the env refuses (TypeError for a wrong type, as the env).
    """
    opts = dict(task_options or {})
    unknown = set(opts) - set(TASK_OPTIONS)
    if unknown:
        raise ValueError(f"unknown task_options {sorted(unknown)}; allowed {TASK_OPTIONS}")
    target = opts.pop("target_well", 1.0)
    if isinstance(target, (bool, np.bool_)) or target not in (-1, 1):
        raise ValueError(f"target_well={target!r}: allowed -1 or +1")
    # init_x = init_v = 0: the diagnostics draw no starts, so the env's default start box
    # must not bound the observation box
    settings = make_settings(task=task, u_max=u_max, control_steps_per_period=control_steps_per_period,
                             init_x=0.0, init_v=0.0, **opts)
    return settings, float(target)


def settings_record(settings: EnvSettings, target_well: float) -> dict:
    """The closed-loop settings a run reports: the fields of ``settings`` the closed loop reads
    and the first commanded well, as a JSON-able dict (a map's fingerprint, its store's attrs).

    Parameters
    ----------
    settings : EnvSettings
        From [`closed_loop_settings`][analysis.control.closed_loop_settings].
    target_well : float
        The first commanded well.

    Returns
    -------
    dict
        ``control_steps_per_period``, ``u_max``, ``task``, ``target_well``,
        ``command_periods``, ``x_bound``, ``v_bound``, in this order.
    """
    rec = {name: getattr(settings, name) for name in _RECORD if name != "target_well"}
    rec["target_well"] = target_well
    return {name: rec[name] for name in _RECORD}
