"""Evaluate any policy (SB3 model or classical controller) on a task with chaos diagnostics.

    dwo evaluate --task suppress --policy pretrained|zero|cancellation|pyragas|run:DIR [...]

[`evaluate`][agents.evaluate.evaluate] runs the policy in closed loop from many initial conditions (the env's reset
distribution, env i seeded ``seed + i``) over a fixed horizon of forcing periods and returns one
row of metrics with 95% confidence intervals. Every metric comes from one closed-loop run per
policy ([`analysis.lyapunov.closed_loop_rollout`][analysis.lyapunov.closed_loop_rollout]): the env's own trajectory of each start
(bitwise an ``n``-env vector env's rollout), with, for suppress, a companion per start for
lambda_1 along that same trajectory. Nothing terminates: a start that leaves the observation
box (the env would end its episode) keeps integrating without the termination penalty and is
flagged in ``per_ic["left_box"]``.

* ``return``: mean episode return over the horizon (the env's reward);
* ``u_rms``, ``u_peak``: RMS and peak ``|u|`` over the whole horizon; ``saturation``: fraction of
  steps at which the policy asked for more than ``u_max`` (clipped);
* ``lambda1``: closed-loop maximal Lyapunov exponent per initial condition (two-trajectory
  method, [`analysis.lyapunov`][analysis.lyapunov]; the same horizon for all policies: ``transient`` periods then the
  rest averaged);
* ``K``: 0-1 test for chaos on the stroboscopic series of x after the transient; a series whose
  spread is below ``K_TOL`` (1e-6, relative) counts as constant (K = 0): a feedback policy acts
  on float32 observations, so a stabilised orbit keeps a deterministic jitter of ~1e-9 that the
  0-1 test would otherwise read as noise (K near 1);
* ``regular``: fraction of initial conditions with lambda1 < 0 and K < 0.1;
* ``in_target``: fraction of time in the commanded well (jump) / inside the potential well
  below the separatrix energy (suppress);
* jump: ``met``: fraction of switch commands met, i.e. the commanded well reached (sgn x = target
  and H < 0) within ``within_periods`` forcing periods and held until the next command (commands
  that find the state already in the commanded well are not counted);
  ``switch_time``: median time (forcing periods) to reach it, over the met commands;
  ``switch_effort``: median ``int u^2 dt`` from the command to the capture.
* suppress, non-invasiveness ([`capture_times`][agents.evaluate.capture_times]): ``captured``: fraction of starts whose
  stroboscopic state becomes periodic (period <= 6) with ``|u| <= 1e-4`` and stays so to the end
  of the horizon; ``capture_time``: the period at which that begins (median over all starts, a
  start never captured counting as infinitely late); ``effort``: total ``int u^2 dt`` over the
  horizon (median); ``u_rms_steady``: RMS force over the last 100 periods (median). A
  non-invasive controller (OGY, delayed feedback) ends with ``u_rms_steady`` ~ 0; one that holds
  a persistent force does not, however small its RMS.
"""

from __future__ import annotations

import math
import textwrap
import warnings
from dataclasses import dataclass, field

import numpy as np

from analysis.lyapunov import closed_loop_rollout
from analysis.zero_one import zero_one_test
from dwo_env.policies import as_policy
from dwo_env.settings import make_settings
from dwo_env.vector_env import DoubleWellVectorEnv

from .stats import format_estimate, t_interval, wilson_interval  # wilson_interval: re-exported
from .threads import torch_threads

__all__ = ["evaluate", "EvalResult", "format_table", "wilson_interval", "command_stats", "K_TOL",
           "evaluation_kwargs", "EVAL_SEED", "capture_times", "CAPTURE_TOL", "CAPTURE_U_TOL",
           "STEADY_PERIODS", "REWARD_KEYS", "reward_settings", "describe_reward", "policy_name",
           "COLUMNS", "column_legend"]

#: Relative spread below which a stroboscopic series is constant for the 0-1 test.
K_TOL = 1e-6

#: Default evaluation seed of :func:`evaluate`, ``dwo evaluate`` and the model cards.
EVAL_SEED = 1000


def _mean_ci(a) -> tuple[float, float, float]:
    """``(mean, lo, hi)``: Student-t 95% interval ([`agents.stats.t_interval`][agents.stats.t_interval]); NaN bounds
    for a column without spread (e.g. no saturation at any start)."""
    return t_interval(a)


#: The env arguments that enter the reward only (not the dynamics, nor the observation): a
#: table's rows are comparable in ``return`` only when these agree (:func:`format_table`).
REWARD_KEYS = ("effort_weight", "hold_effort_weight", "guide_weight", "termination_penalty", "shaping",
               "shaping_weight", "shaping_gamma")

#: The reward of each task (dwo_env.tasks), with the weights named as env arguments.
REWARD_FORMULAS = {
    "suppress": "r = -|s - s(t-T)|^2/x_max^2 - effort_weight*a^2",
    "jump": "r = 1[in the commanded well] - guide_weight*(x/x_b - target)^2 - w*a^2 "
            "(w = hold_effort_weight on captured steps, else effort_weight)",
}


def reward_settings(settings) -> dict:
    """The reward weights in force for validated env ``settings``
    ([`dwo_env.settings.EnvSettings`][dwo_env.settings.EnvSettings]), defaults resolved: ``effort_weight`` and
    ``termination_penalty``; jump also ``hold_effort_weight`` and ``guide_weight``; with
    shaping on, ``shaping``, ``shaping_weight`` and ``shaping_gamma``."""
    r = {"effort_weight": float(settings.effort)}
    if settings.task == "jump":
        r["hold_effort_weight"] = float(settings.hold_effort)
        r["guide_weight"] = float(settings.guide_weight)
    r["termination_penalty"] = float(settings.termination_penalty)
    if settings.shaping:
        r.update(shaping=True, shaping_weight=float(settings.shaping_weight),
                 shaping_gamma=float(settings.shaping_gamma))
    return r


def describe_reward(task: str, reward: dict) -> str:
    """One line: the task's reward formula and the weights of ``reward`` ([`reward_settings`][agents.evaluate.reward_settings])."""
    weights = ", ".join(f"{k}={v:g}" if isinstance(v, float) else f"{k}={v}" for k, v in reward.items())
    return f"{REWARD_FORMULAS[task]}, -termination_penalty on termination; {weights}"


def policy_name(policy) -> str:
    """A row label for ``policy`` when ``evaluate`` is given no ``name``: a controller's class
    and its scalar settings (``DelayedFeedback(K=0.05, Kv=0.1)``), an SB3 model's class
    (``PPO``), a function's name."""
    if hasattr(policy, "describe"):
        try:
            d = policy.describe()
        except Exception:  # a describe() that needs state the policy does not have yet
            d = {}
        fields = ", ".join(f"{k}={v:.4g}" if isinstance(v, float) else f"{k}={v}" for k, v in d.items()
                           if k != "u_max" and isinstance(v, (int, float, str, bool)) and v is not None)
        label = f"{type(policy).__name__}({fields})"
        return label if len(label) <= 48 else label[:45] + "...)"
    if hasattr(policy, "predict") and hasattr(policy, "policy"):  # an SB3 model
        return type(policy).__name__
    name = getattr(policy, "__name__", None)
    if isinstance(name, str) and name != "<lambda>":
        return name
    return type(policy).__name__


@dataclass
class EvalResult:
    """Metrics of one policy on one task; per-initial-condition arrays in ``per_ic``.

    ``reward`` holds the reward weights the ``return`` was scored with
    ([`reward_settings`][agents.evaluate.reward_settings]), ``env_kwargs`` the env arguments of the evaluation, ``transient``
    and ``seed`` the rest of its settings."""

    name: str
    task: str
    n: int
    periods: float
    metrics: dict = field(default_factory=dict)
    per_ic: dict = field(default_factory=dict)
    traces: dict = field(default_factory=dict)
    reward: dict = field(default_factory=dict)
    env_kwargs: dict = field(default_factory=dict)
    transient: int = 100
    seed: int = EVAL_SEED

    def row(self) -> dict:
        """The JSON row: the policy's name, its metrics, the reward and the env arguments."""
        return {"policy": self.name, **self.metrics, "reward": dict(self.reward),
                "env_kwargs": {k: v for k, v in self.env_kwargs.items() if k != "task"}}


def command_stats(x, energy, target, steps_per_period: int, command_steps: int,
                  within_periods: float, u=None, dt: float | None = None) -> dict:
    """Commands met within ``within_periods`` periods and held, from recorded trajectories.

    ``x, energy, target`` have shape (steps + 1, n) (one row per control step, the initial state
    first). A command is an interval of constant target; it is met when the state is in the
    commanded well (sgn x = target and H < 0) from some step within ``within_periods`` periods of
    the command's start until the command's end. Only switch commands count (the state is not in
    the commanded well when the command starts); the others are reported as ``n_trivial``.
    ``reached`` counts the switch commands whose well was entered within ``within_periods``,
    held to the command's end or not. With ``u`` (shape (steps, n), the force of each step) and ``dt``, ``switch_efforts`` holds
    ``int u^2 dt`` from the command's start to the capture, per met command.
    """
    n_steps = x.shape[0] - 1
    captured = energy < 0
    sx = np.sign(x)
    met, reached, times, trivial, total, efforts = 0, 0, [], 0, 0, []
    limit = int(round(within_periods * steps_per_period))
    for start in range(0, n_steps, command_steps):
        end = min(start + command_steps, n_steps)
        if end - start < min(command_steps, limit):
            break  # incomplete last command
        tg = target[start]  # the command (row k holds the target in force for step k)
        seg = (sx[start + 1:end + 1] == tg) & captured[start + 1:end + 1]  # states after each step
        # last index from which the state stays inside to the end
        stays = np.flip(np.logical_and.accumulate(np.flip(seg, 0), 0), 0)
        first = np.where(stays.any(0), stays.argmax(0), -1)
        for i in range(x.shape[1]):
            if sx[start, i] == tg[i] and captured[start, i]:
                trivial += 1  # already in the commanded well: not a switch command
                continue
            total += 1
            reached += bool(seg[:limit, i].any())
            if 0 <= first[i] < limit:
                met += 1
                times.append((first[i] + 1) / steps_per_period)
                if u is not None:
                    efforts.append(float(np.sum(u[start:start + first[i] + 1, i] ** 2) * dt))
    return {"commands": total, "met": met, "reached": reached, "n_trivial": trivial,
            "switch_times": np.array(times), "switch_efforts": np.array(efforts)}


#: Stroboscopic return distance below which a state repeats (capture_times).
CAPTURE_TOL = 1e-4
#: Largest |u| of a captured period.
CAPTURE_U_TOL = 1e-4
#: Periods at the end of the horizon over which the steady-state RMS force is taken.
STEADY_PERIODS = 100


def capture_times(x, v, u, steps_per_period: int, *, max_period: int = 6, tol: float = CAPTURE_TOL,
                  u_tol: float = CAPTURE_U_TOL, min_tail: int = 10) -> np.ndarray:
    """Time to capture (forcing periods) per trajectory, ``inf`` where never captured.

    ``x, v`` have shape (steps + 1, n) (one row per control step, the initial state first),
    ``u`` shape (steps, n) (the force of each step). With ``z_p`` the state at the end of period
    p, a period p is *captured with period k* when ``|z_p - z_{p-k}| < tol`` and
    ``max |u| <= u_tol`` during period p. The capture time is the smallest ``p0 - k`` over
    ``k = 1..max_period`` such that every period from ``p0`` to the end of the horizon is captured
    with period k, and at least ``min_tail`` periods remain (so a chaotic trajectory that repeats
    by chance in its last periods does not count).
    """
    m = int(steps_per_period)
    n_per = (x.shape[0] - 1) // m
    z = np.stack([x[::m][:n_per + 1], v[::m][:n_per + 1]], axis=-1)  # (n_per + 1, n, 2)
    umax = np.abs(u[:n_per * m]).reshape(n_per, m, -1).max(axis=1)  # (n_per, n): period p = row p-1
    small = umax <= u_tol
    best = np.full(x.shape[1], np.inf)
    for k in range(1, max_period + 1):
        if n_per <= k:
            break
        rep = np.linalg.norm(z[k:] - z[:-k], axis=-1) < tol  # period p = k..n_per (row p - k)
        good = rep & small[k - 1:]
        stays = np.flip(np.logical_and.accumulate(np.flip(good, 0), 0), 0)
        has = stays.any(0)
        p0 = stays.argmax(0) + k  # the first period of the captured tail
        t = np.where(has & (n_per - p0 + 1 >= min_tail), p0 - k, np.inf).astype(float)
        best = np.minimum(best, t)
    return best


#: Training-only env kwargs: the reward shaping and the parameter randomization.
TRAINING_ONLY = ("task", "shaping", "shaping_weight", "shaping_gamma", "randomize")


def evaluation_kwargs(train_kwargs: dict, **point) -> dict:
    """The env kwargs to evaluate an agent trained with ``train_kwargs``: the unshaped task at
    fixed parameters (``randomize`` dropped; the base values, or ``point``'s, are used), keeping
    its observation layout (``observe_params``) and everything else."""
    kw = {k: v for k, v in train_kwargs.items() if k not in TRAINING_ONLY}
    kw.update(point)
    return kw


def evaluate(policy, task: str = "suppress", *, env_kwargs: dict | None = None, name: str | None = None,
             n: int = 32, periods: float = 500, transient: int = 100, seed: int = EVAL_SEED,
             within_periods: float = 5.0, lyapunov: bool = True, progress: bool = False,
             keep_traces: int = 2) -> EvalResult:
    """Evaluate ``policy`` (``a = policy(obs[n, d])`` or anything with SB3's ``predict``).

    Parameters
    ----------
    policy : callable or SB3 model or controller
    task : {"suppress", "jump"}
    env_kwargs : dict
        DoubleWell-v0 arguments (physical parameters, ``u_max``, ...) the policy acts in.
    n : int
        Number of initial conditions (and, for jump, command sequences).
    periods : float
        Horizon in forcing periods (the same for every policy compared): a whole number.
    transient : int
        Periods excluded from the Lyapunov average and the 0-1 test.
    seed : int
        Seeds the initial conditions (env i gets ``seed + i``) and the Lyapunov perturbations;
        [`EVAL_SEED`][agents.evaluate] (1000) by default, as ``dwo evaluate`` and the model cards.
    within_periods : float
        jump: deadline for a command to be met.
    name : str, optional
        The row's label in [`format_table`][agents.evaluate.format_table]; default [`policy_name`][agents.evaluate.policy_name] (the controller's
        class and settings, the SB3 model's class).
    progress : bool
        Progress bar for the closed-loop run.

    Returns
    -------
    EvalResult
        Its ``reward`` states the reward weights that ``return`` was scored with.
    """
    if name is None:
        name = policy_name(policy)
    with torch_threads():  # the kit's rule (agents.threads): 1 unless told otherwise
        return _evaluate(policy, task, env_kwargs, name, n, periods, transient, seed, within_periods,
                         lyapunov, progress, keep_traces)


def _evaluate(policy, task, env_kwargs, name, n, periods, transient, seed, within_periods, lyapunov,
              progress, keep_traces):
    kw = dict(env_kwargs or {})
    kw["task"] = task
    st = make_settings(**kw)
    if not (isinstance(transient, (int, np.integer)) and transient >= 0):
        raise ValueError(f"transient={transient!r}: allowed an integer >= 0")
    if not (isinstance(periods, (int, float, np.integer, np.floating)) and math.isfinite(periods)
            and float(periods) == int(periods)):
        raise ValueError(f"periods={periods!r}: allowed a whole number of forcing periods")
    if periods - transient < 50:
        raise ValueError(f"periods={periods!r}, transient={transient!r}: the 0-1 test needs "
                         "periods - transient >= 50 stroboscopic samples")
    if st.randomize:
        raise ValueError("env_kwargs: evaluate at fixed parameters (drop 'randomize'); a "
                         "domain-randomized agent is evaluated point by point")
    P = st.params
    pol = as_policy(policy)
    if hasattr(policy, "reset_stats"):
        policy.reset_stats()
    # one closed-loop pass: the episode's records and lambda_1 along the same trajectory
    # (analysis.lyapunov.closed_loop_rollout: bitwise an n-env vector env's rollout from the
    # env's own starts; suppress runs a companion per start for lambda_1)
    _, info = DoubleWellVectorEnv(n, **{**kw, "max_periods": periods}).reset(seed=seed)
    pol_run = pol
    if st.observe_params:
        # the closed loop builds the task's observation columns; append the constant parameter
        # columns exactly as the env does
        ctx = st.param_obs(P)

        def pol_run(obs, _pol=pol, _ctx=ctx):
            return _pol(np.concatenate([obs, np.broadcast_to(_ctx, (obs.shape[0], _ctx.size))], axis=1))
    lyap = bool(lyapunov) and task == "suppress"  # jump switches wells on command: no lambda1
    rec = closed_loop_rollout(st, info["x"], info["v"], pol_run, periods=int(round(periods)),
                              transient=transient, lyapunov=lyap,
                              target_well=info["target_well"] if task == "jump" else 1.0,
                              seed=seed, progress=progress)
    u, x, E = rec["u"][1:], rec["x"], rec["energy"]
    cps = st.control_steps_per_period
    per = {"return": rec["reward"][1:].sum(0), "u_rms": np.sqrt((u ** 2).mean(0)),
           "u_peak": np.abs(u).max(0), "saturation": rec["saturated"][1:].mean(0),
           "effort": (u ** 2).sum(0) * st.dt,
           "u_rms_steady": np.sqrt((u[-min(STEADY_PERIODS * cps, len(u)):] ** 2).mean(0)),
           "left_box": rec["left_box"]}
    if task == "jump":
        per["in_target"] = ((np.sign(x[1:]) == rec["target"][1:]) & (E[1:] < 0)).mean(0)
    else:
        per["in_target"] = (E[1:] < 0).mean(0)
    strobe = x[transient * cps::cps]  # x at t = kT after the transient
    per["K"] = np.array([zero_one_test(strobe[:, i], seed=seed, tol=K_TOL) for i in range(n)])
    per["lambda1"] = rec["lambda1"]
    m = {}
    for key in ("return", "u_rms", "u_peak", "saturation", "in_target", "K", "lambda1"):
        m[key], m[key + "_lo"], m[key + "_hi"] = _mean_ci(per[key])
    m["u_rms_median"] = float(np.median(per["u_rms"]))
    m["effort_median"] = float(np.median(per["effort"]))
    m["u_rms_steady_median"] = float(np.median(per["u_rms_steady"]))
    for key in ("effort", "u_rms_steady"):
        m[key], m[key + "_lo"], m[key + "_hi"] = _mean_ci(per[key])
    if task == "suppress":
        per["capture_time"] = capture_times(x, rec["v"], u, cps)
        cap = np.isfinite(per["capture_time"])
        m["captured"] = float(cap.mean())
        m["captured_lo"], m["captured_hi"] = wilson_interval(int(cap.sum()), n)
        m["capture_time_median"] = float(np.median(per["capture_time"]))
        ok = (per["lambda1"] < 0) & (per["K"] < 0.1)
        m["regular"] = float(ok.mean())
        m["regular_lo"], m["regular_hi"] = wilson_interval(int(ok.sum()), n)
    else:
        cs = command_stats(x, E, rec["target"], cps, st.command_steps, within_periods, u=u, dt=st.dt)
        k, tot = cs["met"], cs["commands"]
        m["met"] = k / tot if tot else math.nan
        m["met_lo"], m["met_hi"] = wilson_interval(k, tot)
        m["commands"] = tot
        m["switch_time"] = float(np.median(cs["switch_times"])) if k else math.nan
        m["switch_effort"] = float(np.median(cs["switch_efforts"])) if k else math.nan
    traces = {key: rec[key][:, :keep_traces] for key in ("t", "x", "v", "u")}
    return EvalResult(name=name, task=task, n=n, periods=periods, metrics=m, per_ic=per, traces=traces,
                      reward=reward_settings(st), env_kwargs=kw, transient=transient, seed=seed)


#: The table's columns per task, in two blocks printed one under the other (effort, then
#: outcome): (metric key, header, legend). Every metric is also in ``EvalResult.metrics`` (and
#: evaluation.json) under its key, with ``_lo``/``_hi`` bounds.
_EFFORT = [
    ("return", "return", "mean episode return over the horizon, under the reward stated above"),
    ("u_rms", "u_rms", "RMS force |u| over the whole horizon (mean over starts)"),
    ("u_peak", "u_peak", "peak |u| over the horizon"),
    ("saturation", "sat", "fraction of steps at which the policy asked for more than u_max (clipped)"),
]
COLUMNS = {
    "suppress": [
        _EFFORT + [
            ("effort_median", "effort", "median total effort int u^2 dt over the horizon"),
            ("u_rms_steady_median", "u_steady", f"median RMS force over the last {STEADY_PERIODS} "
                                                "periods (~0: non-invasive)"),
        ],
        [
            ("in_target", "in_well", "fraction of time inside a well (energy below the separatrix, "
                                     "H < 0)"),
            ("K", "K", "0-1 test for chaos on x(kT) after the transient (0 regular, 1 chaotic)"),
            ("lambda1", "lambda1", "closed-loop maximal Lyapunov exponent (1/time) after the "
                                   "transient"),
            ("regular", "regular", "fraction of starts with lambda1 < 0 and K < 0.1 (measured after "
                                   "the transient)"),
            ("captured", "captured", "fraction of starts that end on a periodic orbit (period <= 6) "
                                     "with |u| <= 1e-4 to the end of the horizon"),
            ("capture_time_median", "t_capture", "median period at which that capture begins (n/a "
                                                 "or inf: most starts never captured)"),
        ],
    ],
    "jump": [
        _EFFORT + [
            ("switch_effort", "switch_effort", "median int u^2 dt from a command to its capture"),
        ],
        [
            ("in_target", "in_target", "fraction of time in the commanded well with H < 0"),
            ("K", "K", "0-1 test for chaos on x(kT) after the transient"),
            ("met", "met", "fraction of switch commands met within the deadline and held"),
            ("switch_time", "t_switch", "median time to reach the commanded well (periods), over "
                                        "the met commands"),
        ],
    ],
}

#: Why ``captured`` and ``regular`` can disagree (printed under suppress tables).
CAPTURED_VS_REGULAR = ("captured vs regular: captured looks at the end of the horizon (a start may "
                       "be captured at any period, however late); regular is measured over the "
                       "whole window after the transient, so a start captured late (e.g. OGY "
                       "waiting for the chaotic orbit to pass near its UPO) is captured but not "
                       "regular: lambda1 and K still see its chaotic stretch.")


def column_legend(task: str) -> list[str]:
    """One line per column of [`format_table`][agents.evaluate.format_table] for ``task``: header and meaning."""
    cols = [c for block in COLUMNS[task] for c in block]
    w = max(len(h) for _, h, _ in cols)
    lines = ["columns: mean [95% CI] (Student t for means, Wilson for fractions; no interval "
             "where a column has no spread)"]
    lines += [f"  {h.ljust(w)}  {text}" for _, h, text in cols]
    if task == "suppress":
        lines.append(CAPTURED_VS_REGULAR)
    return lines


def _wrap(text: str, width: int = 100, indent: str = "  ") -> list[str]:
    return textwrap.wrap(text, width, subsequent_indent=indent)


def _settings_of(r: EvalResult) -> dict:
    """The env arguments of a row other than the reward and the observation layout."""
    return {k: v for k, v in r.env_kwargs.items()
            if k not in REWARD_KEYS and k not in ("task", "observe_params", "max_periods")}


def format_table(results: list[EvalResult], *, legend: bool = True, header: bool = True,
                 point: dict | None = None) -> str:
    """A plain-text comparison table: mean [95% CI] (Student t for means, Wilson for
    proportions); a value without an interval when its column has no spread (NaN bounds).

    Parameters
    ----------
    results : list of EvalResult
        The rows (same task). Rows with the same name are numbered.
    legend : bool
        A line per column under the table (what it measures), and for suppress why
        ``captured`` and ``regular`` can disagree.
    header : bool
        Lines above the table: the task, starts, seed, horizon and transient, the reward every
        row was scored with (or, when the rows' rewards differ, each row's, with a warning:
        their returns are not comparable), and the env arguments of the evaluation; a row
        evaluated at other arguments is marked ``*`` and its arguments listed.
    point : dict, optional
        The evaluation's env arguments, for the header (default: the first row's).
    """
    if not results:
        return ""
    task = results[0].task
    names, seen = [], {}
    for r in results:
        seen[r.name] = seen.get(r.name, 0) + 1
        names.append(r.name if seen[r.name] == 1 else f"{r.name} ({seen[r.name]})")
    base = dict(point) if point is not None else _settings_of(results[0])
    base = {k: v for k, v in base.items() if k not in REWARD_KEYS and k not in ("task", "observe_params",
                                                                                  "max_periods")}
    odd = [i for i, r in enumerate(results) if _settings_of(r) != base]
    labels = [label + (" *" if i in odd else "") for i, label in enumerate(names)]
    blocks = []
    for cols in COLUMNS[task]:
        head = ["policy"] + [h for _, h, _ in cols]
        rows = [[label] + [format_estimate(r.metrics[c], r.metrics.get(c + "_lo", math.nan),
                                           r.metrics.get(c + "_hi", math.nan)) if c in r.metrics else "n/a"
                           for c, _, _ in cols] for label, r in zip(labels, results)]
        w = [max(len(str(x)) for x in col) for col in zip(head, *rows)]
        block = ["  ".join(h.ljust(k) for h, k in zip(head, w)).rstrip(), "  ".join("-" * k for k in w)]
        block += ["  ".join(str(c).ljust(k) for c, k in zip(row, w)).rstrip() for row in rows]
        blocks.append(block)
    lines = []
    if header:
        r0 = results[0]
        lines.append(f"{task}: {r0.n} starts (seed {r0.seed}: env i gets seed + i), {r0.periods:g} forcing "
                     f"periods; lambda1 and K after a {r0.transient}-period transient")
        rewards = [r.reward for r in results]
        if all(rw == rewards[0] for rw in rewards):
            lines += _wrap("reward (every row): " + describe_reward(task, rewards[0]))
        else:
            warnings.warn("format_table: the rows were scored under different rewards; their returns "
                          "are not comparable", UserWarning, stacklevel=2)
            lines.append("reward DIFFERS between rows (their returns are not comparable): "
                         + REWARD_FORMULAS[task])
            for label, r in zip(names, results):
                lines.append(f"  {label}: " + ", ".join(f"{k}={v:g}" if isinstance(v, float) else
                                                        f"{k}={v}" for k, v in r.reward.items()))
        args = ", ".join(f"{k}={v}" for k, v in sorted(base.items())) or "the defaults"
        lines += _wrap(f"env arguments: {args} (the others at DoubleWell-v0's defaults)")
        for i in odd:
            other = {k: v for k, v in _settings_of(results[i]).items() if base.get(k, object()) != v}
            gone = sorted(set(base) - set(_settings_of(results[i])))
            lines += _wrap(f"* {names[i]}: evaluated at "
                           + ", ".join([f"{k}={v}" for k, v in sorted(other.items())]
                                       + [f"{k} at its default" for k in gone]))
    for k, block in enumerate(blocks):
        lines += ([""] if k else []) + block
    if legend:
        lines += [x for line in column_legend(task) for x in _wrap(line, indent="    ")]
    return "\n".join(lines)
