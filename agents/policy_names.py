"""Policies by name: the names that ``dwo evaluate --policy``, the demo, the distributed
evaluation and the scripts share ([`build_policies`][agents.policy_names.build_policies]).

    build_policies(["pretrained", "pyragas", "mintime"], "suppress", {"mu": 0.24})

Its own module (not the CLI's) so that [`agents.distributed`][agents.distributed] resolves names without
importing the CLI, which imports it.
"""

from __future__ import annotations

from pathlib import Path

__all__ = ["POLICY_NAMES", "UsageError", "build_policies"]


class UsageError(ValueError):
    """Bad command-line input found after parsing: reported by [`main`][agents.cli.main] as a usage error
    (``dwo <command>: error: ...``, exit status 2), like argparse's own."""


POLICY_NAMES = ("pretrained", "pretrained:NAME", "run:DIR", "runs:GLOB", "zero", "cancellation",
                "pyragas", "ogy", "ogy-all", "pump", "pump-coast", "feedback", "mintime", "NAME+coast")


def _tuned_pyragas() -> tuple[float, float]:
    from . import pretrained  # lazy: keeps the CLI's start fast

    try:
        g = pretrained.card("suppress").get("baselines", {}).get("pyragas", {})
    except ValueError:
        g = {}
    return g.get("K", 0.05), g.get("Kv", 0.1)


def build_policies(names, task, env_kwargs, run_overrides=None):
    """``[(label, policy, env_kwargs)]`` by name: pretrained, pretrained:NAME, zero, cancellation, ogy,
    ogy-all (the tuned OGY of agents/hyperparams/ogy.yml: one orbit or all UPOs of period <= 2),
    pyragas, pump, pump-coast, feedback, mintime (`MinimumTime`, dynamic programming on the env's
    control grid), run:DIR (evaluated at its unshaped training point
    updated by ``run_overrides``, default ``env_kwargs``); a jump name with ``+coast`` appended is wrapped
    in [`CoastingHold`][agents.controllers.CoastingHold]. ``pyragas`` uses the gains tuned for the shipped
    suppress agent's card (``agents.tuning``), falling back to K = 0.05, Kv = 0.1."""
    from dwo_env.settings import make_settings  # lazy: keeps the CLI's start fast

    from . import controllers as C  # lazy: keeps the CLI's start fast
    from .evaluate import evaluation_kwargs  # lazy: keeps the CLI's start fast

    st = make_settings(task=task, **env_kwargs)
    P, u_max = st.params, st.u_max
    out = []
    for name in names:
        if name.endswith("+coast"):
            if task != "jump":
                raise UsageError(f"{name!r}: the coasting hold is for task jump")
            for label, pol, kw in build_policies([name[: -len("+coast")]], task, env_kwargs, run_overrides):
                st_kw = make_settings(task=task, **kw)
                out.append((f"{label} + coasting hold", C.CoastingHold(pol, st_kw.params, st_kw.u_max), kw))
            continue
        if name == "pretrained" or name.startswith("pretrained:"):
            from . import pretrained  # lazy: keeps the CLI's start fast

            # a shipped agent (the task's, or a named one such as suppress_dr) on the unshaped
            # task at the requested point
            which = task if name == "pretrained" else name.split(":", 1)[1]
            if which not in pretrained.available():
                raise UsageError(f"{name!r}: no shipped agent {which!r}; available: "
                                 f"{', '.join('pretrained:' + a for a in pretrained.available())}")
            label = f"pretrained {pretrained.card(which)['algo'].upper()}" if name == "pretrained" else which
            kw = evaluation_kwargs(pretrained.env_kwargs(which), **env_kwargs)
            out.append((f"agent ({label})", pretrained.load(which), kw))
        elif name.startswith("run:"):
            from .train import load_run  # lazy: keeps the CLI's start fast

            if not (Path(name[4:]) / "config.yml").exists():
                raise UsageError(f"{name!r}: {name[4:]!r} is not a run folder of dwo train (no config.yml)")
            model, run_kw, label = load_run(name[4:])
            # the run's unshaped training point (its reward weights, observation layout), with
            # the requested parameters on top; the observation layout is the run's
            obs_kw = {k: v for k, v in run_kw.items() if k == "observe_params"}
            top = env_kwargs if run_overrides is None else run_overrides
            out.append((label, model, {**evaluation_kwargs(run_kw), **top, **obs_kw}))
        elif name == "zero":
            out.append(("uncontrolled", C.ZeroControl(u_max), env_kwargs))
        elif name == "cancellation":
            kw = dict(env_kwargs, u_max=max(u_max, P.mu))
            out.append(("Melnikov cancellation", C.MelnikovCancellation(P, kw["u_max"]), kw))
        elif name == "pyragas":
            K, Kv = _tuned_pyragas()
            out.append((f"Pyragas K={K} Kv={Kv}", C.DelayedFeedback(u_max, K, Kv), env_kwargs))
        elif name == "pump":
            out.append(("energy pump", C.EnergyPump(P, u_max), env_kwargs))
        elif name == "pump-coast":
            out.append(("energy pump (coast)", C.EnergyPump(P, u_max, hold="coast"), env_kwargs))
        elif name in ("ogy", "ogy-all"):
            # the tuned OGY of agents/hyperparams/ogy.yml: one orbit, or every UPO of period <= 2
            from .controllers import tuned_ogy  # lazy: keeps the CLI's start fast

            if task != "suppress":
                raise UsageError(f"{name!r} is a suppress controller")
            which = "single" if name == "ogy" else "all_upos"
            try:
                ctrl = tuned_ogy(P, u_max, which, control_steps_per_period=st.control_steps_per_period,
                                 substeps=st.substeps)
            except ValueError as exc:
                raise UsageError(f"{name!r} at these parameters: {exc}") from None
            label = (f"OGY (P{ctrl.orbit.period}, r={ctrl.radius}, R={ctrl.R:g})" if name == "ogy" else
                     f"OGY, all {len(ctrl.locks)} UPOs (r={ctrl.locks[0].radius})")
            out.append((label, ctrl, env_kwargs))
        elif name == "feedback":
            out.append(("linear feedback", C.LinearFeedback(P, u_max), env_kwargs))
        elif name == "mintime":
            # the minimum-time controller of the task on the env's control grid (dynamic programming)
            try:
                ctrl = C.MinimumTime(P, u_max, task, control_steps_per_period=st.control_steps_per_period,
                                     substeps=st.substeps, hold_periods=st.command_periods)
            except ValueError as exc:
                raise UsageError(f"{name!r} at these parameters: {exc}") from None
            out.append(("minimum time (DP)", ctrl, env_kwargs))
        else:
            raise UsageError(f"unknown policy {name!r}; allowed: {', '.join(POLICY_NAMES)}")
    return out
