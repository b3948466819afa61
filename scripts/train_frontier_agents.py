"""Train the two agents of issue 18 item 5 against the optimal frontier, by imitation of the DP.

    python scripts/train_frontier_agents.py [--agents jump_small_force suppress_fast]
                                            [--out runs/frontier_agents] [--seed 0]

* ``jump_small_force`` (task jump, mu = 0.05, u_max = 0.05): a PPO ``MlpPolicy`` on the env's own
  observation fitted by DAgger (`agents.imitation.dagger`) to the minimum-time DP
  controller ([`agents.controllers.MinimumTime`][agents.controllers.MinimumTime], ``task="jump"``: reach the commanded well,
  then hold it), then evaluated beside the DP controller on the same starts and commands
  ([`agents.evaluate.evaluate`][agents.evaluate.evaluate]: commands met within 5 periods and held to the next command,
  median switch time, and their ratio).
* ``suppress_fast`` (task suppress, mu = 0.24, u_max = 0.1): a PPO approach policy fitted by DAgger
  to the approach of the minimum-effort DP controller ([`agents.controllers.MinimumEffort`][agents.controllers.MinimumEffort]
  at the price of time ``--teacher-weight``) with OGY locks on every UPO of period <= 2
  ([`agents.controllers.upo_locks`][agents.controllers.upo_locks] at ``--lock-radius`` and ``--lock-R``; the default
  ``R = 0.1`` makes the lock phase ~1 period instead of the tuned R = 1000's ~8, see
  `FAST_LOCKS`); deployed as [`agents.noninvasive.build_agent`][agents.noninvasive.build_agent] (the locks act inside their
  neighbourhoods, so the force vanishes after capture). Placed on the effort-capture-time
  frontier, computed here on the same starts with ``MinimumEffort`` at ``--frontier-weights`` and
  ``MinimumTime`` and the same locks (``scripts/package_suppress_fast.py`` ships it, measured
  against the published frontier of ``scripts/optimal_frontier.py`` part b).

Each agent's folder ``OUT/{name}/`` gets ``model.zip`` (``PPO.load``), ``config.json`` (env_kwargs,
method, teacher, DAgger history and data sizes, seeds, wall times; for suppress_fast the locks'
spec) and ``eval.json`` (the agent's and the DP controllers' metrics on the same starts).
``agents/pretrained`` is not touched: packaging is a separate step.

Capture (suppress) is reported under two rules ([`agents.evaluate.capture_times`][agents.evaluate.capture_times]): the kit's
default (stroboscopic repeat within 1e-4, |u| <= 1e-4 from then on) and the strict one (1e-5).
The distance to the frontier is ``effort / frontier_effort(t)`` at the agent's strict median
capture time ``t``, with ``frontier_effort(t)`` the smallest median effort of a frontier point
no slower than ``t`` ("staircase": achieved by a DP policy) and, stricter, the effort
interpolated linearly in ``t`` between neighbouring frontier points.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path

import numpy as np

AGENTS = ("jump_small_force", "suppress_fast", "shipped_jump")
JUMP_KW = {"mu": 0.05, "u_max": 0.05}
SUPPRESS_KW = {"mu": 0.24, "u_max": 0.1}
FRONTIER_WEIGHTS = (1e-4, 3e-4, 1e-3, 3e-3, 1e-2, 3e-2, 1e-1)
#: The locks of suppress_fast: OGY on every UPO of period <= 2 with fast gains (periodic LQR at
#: R = 0.1: closed-loop multipliers <= 7e-4 per period, against 0.41 at the tuned R = 1000), so
#: the lock phase from the neighbourhood's edge to the strict 1e-5 tolerance takes ~1 period.
FAST_LOCKS = {"radius": 0.02, "R": 0.1}


def _log(msg):
    print(f"[{time.strftime('%H:%M:%S')}] {msg}", flush=True)


def _json(obj):
    """JSON-able copy: floats (inf/nan as strings), lists for arrays."""
    if isinstance(obj, dict):
        return {str(k): _json(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_json(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return _json(obj.tolist())
    if isinstance(obj, (np.floating, float)):
        f = float(obj)
        return f if math.isfinite(f) else str(f)
    if isinstance(obj, (np.integer,)):
        return int(obj)
    return obj


def _write(path: Path, obj):
    path.write_text(json.dumps(_json(obj), indent=2))


def _widths(s: str, flag: str, example: str) -> list[int]:
    try:
        out = [int(k) for k in s.lower().split("x")]
    except ValueError:
        raise argparse.ArgumentTypeError(f"{flag} {s!r}: integers joined by 'x', e.g. {example}") from None
    if not out or min(out) < 1:
        raise argparse.ArgumentTypeError(f"{flag} {s!r}: positive integers")
    return out


def _arch(s: str):
    return _widths(s, "--net-arch", "64x64")


def _grid_spec(s: str):
    spec = _widths(s, "--phase-grid", "96x4")
    if len(spec) != 2 or spec[0] < 2:
        raise argparse.ArgumentTypeError(f"--phase-grid {s!r}: NODESxFEATURES with nodes >= 2, e.g. 96x4")
    return tuple(spec)


# ------------------------------------------------------------------------------------ jump
def jump_metrics(policy, kw, args, name):
    from agents.evaluate import evaluate

    t0 = time.perf_counter()
    r = evaluate(policy, "jump", env_kwargs=kw, name=name, n=args.eval_n, periods=args.eval_periods_jump,
                 seed=args.eval_seed, lyapunov=False)
    m = {k: r.metrics[k] for k in ("met", "met_lo", "met_hi", "commands", "switch_time", "switch_effort",
                                   "u_rms", "saturation")}
    m["eval_s"] = time.perf_counter() - t0
    return m


def train_jump(args, out: Path):
    import torch

    from dwo_env import OscillatorParams

    from agents.controllers import MinimumTime
    from agents.imitation import dagger, make_student, point_reflection

    torch.set_num_threads(1)
    run = out / "jump_small_force"
    run.mkdir(parents=True, exist_ok=True)
    P = OscillatorParams(mu=JUMP_KW["mu"])
    t0 = time.perf_counter()
    teacher = MinimumTime(P, JUMP_KW["u_max"], task="jump", grid=args.grid)
    solve_s = time.perf_counter() - t0
    _log(f"jump teacher {teacher!r}: solved in {solve_s:.1f} s")
    train_kw = {"task": "jump", **JUMP_KW}
    model = make_student("ppo", train_kw, net_arch=args.net_arch, seed=args.seed,
                         log_std_init=args.log_std_init)

    def cb(i, m, row):
        _log(f"jump DAgger {row}")

    res = dagger(teacher, model, train_kw, iterations=args.iterations, n_envs=args.n_envs,
                 periods=args.periods_jump, seed=args.seed, mirror=point_reflection, epochs=args.epochs,
                 batch_size=args.batch_size, lr=args.lr, progress=not args.no_progress, callback=cb)
    model.save(run / "model.zip")
    from stable_baselines3 import PPO

    shipped = PPO.load(run / "model.zip", device="cpu")  # evaluate what was saved
    agent = jump_metrics(shipped, JUMP_KW, args, "jump_small_force")
    dp = jump_metrics(teacher, JUMP_KW, args, "MinimumTime (DP)")
    ev = {"env_kwargs": JUMP_KW, "n": args.eval_n, "periods": args.eval_periods_jump, "seed": args.eval_seed,
          "within_periods": 5.0, "agent": agent, "dp": dp,
          "switch_time_ratio": agent["switch_time"] / dp["switch_time"],
          "targets": {"met >= 0.90": agent["met"] >= 0.90,
                      "switch_time <= 1.15 x DP": agent["switch_time"] <= 1.15 * dp["switch_time"]}}
    _write(run / "eval.json", ev)
    cfg = {"name": "jump_small_force", "algo": "ppo", "policy": "MlpPolicy", "env_id": "DoubleWellJump-v0",
           "env_kwargs": train_kw, "reward": "the env's default (unused by the imitation)",
           "method": "DAgger on the MinimumTime DP controller (agents.imitation.dagger): iteration 0 rolls "
                     "out the teacher, later ones the student; every visited state and its point "
                     "reflection labelled by the teacher; the PPO actor's mean fitted by one-sided "
                     "squared error at the action bounds; no RL fine-tuning",
           "teacher": {"class": "MinimumTime", **teacher.describe(), "solve_s": solve_s},
           "net_arch": args.net_arch, "log_std_init": args.log_std_init, "seed": args.seed,
           "dagger": {"iterations": args.iterations, "n_envs": args.n_envs, "periods": args.periods_jump,
                      "epochs": args.epochs, "batch_size": args.batch_size, "lr": args.lr,
                      "rollout_seeds": f"seed + 10000*(i + 1) + env, i = 0..{args.iterations - 1}",
                      "samples": int(len(res.obs)), "history": res.history},
           "wall_s": {"teacher": solve_s, "dagger": res.wall_s}, "command": " ".join(sys.argv)}
    _write(run / "config.json", cfg)
    _log(f"jump_small_force: {agent} vs DP {dp}")
    return ev


def shipped_jump(args, out: Path):
    """The shipped jump agent (``pretrained.load("jump")``, u_max = 0.1) reported as
    jump_small_force is: commands met and median switch time beside ``MinimumTime`` at its
    u_max, on the same starts (``OUT/shipped_jump/eval.json``)."""
    from dwo_env import OscillatorParams

    from agents import pretrained
    from agents.controllers import MinimumTime
    from agents.evaluate import evaluation_kwargs

    run = out / "shipped_jump"
    run.mkdir(parents=True, exist_ok=True)
    kw = evaluation_kwargs(pretrained.env_kwargs("jump"))
    kw.pop("max_periods", None)
    P = OscillatorParams(mu=kw["mu"])
    t0 = time.perf_counter()
    dp_ctrl = MinimumTime(P, kw["u_max"], task="jump", grid=args.grid)
    solve_s = time.perf_counter() - t0
    agent = jump_metrics(pretrained.load("jump"), kw, args, "pretrained:jump")
    dp = jump_metrics(dp_ctrl, kw, args, "MinimumTime (DP)")
    ev = {"env_kwargs": kw, "n": args.eval_n, "periods": args.eval_periods_jump, "seed": args.eval_seed,
          "within_periods": 5.0, "agent": agent, "dp": {**dp, "solve_s": solve_s},
          "switch_time_ratio": agent["switch_time"] / dp["switch_time"]}
    _write(run / "eval.json", ev)
    _log(f"shipped jump: {agent} vs DP {dp}")
    return ev


# -------------------------------------------------------------------------------- suppress
def suppress_metrics(policy, kw, args, name):
    """The kit's suppress metrics ([`agents.evaluate.evaluate`][agents.evaluate.evaluate]) and the strict capture rule
    on the same rollout starts."""
    from agents.evaluate import capture_times, evaluate
    from agents.rollout import rollout

    t0 = time.perf_counter()
    r = evaluate(policy, "suppress", env_kwargs=kw, name=name, n=args.eval_n, periods=args.eval_periods_suppress,
                 seed=args.eval_seed, lyapunov=False)
    m = {k: r.metrics[k] for k in ("captured", "capture_time_median", "effort_median", "u_rms_steady_median",
                                   "u_rms", "saturation")}
    from dwo_env.policies import as_policy

    rec = rollout(as_policy(policy), {"task": "suppress", **kw}, n_envs=args.eval_n,
                  periods=args.eval_periods_suppress, seed=args.eval_seed)
    u = rec["u"][1:]
    cps = int(round(rec["period"] / rec["dt"]))
    ct = capture_times(rec["x"], rec["v"], u, cps, tol=1e-5)
    m["captured_strict"] = float(np.isfinite(ct).mean())
    m["capture_time_strict_median"] = float(np.median(ct))
    m["effort_median_check"] = float(np.median((u ** 2).sum(0) * rec["dt"]))
    m["u_abs_steady_max"] = float(np.abs(u[-100 * cps:]).max())
    m["eval_s"] = time.perf_counter() - t0
    return m


def frontier_effort(points, t, rule: str = "strict"):
    """``(staircase, interpolated)`` frontier effort at capture time ``t`` (module docstring), the
    capture times of ``rule`` ("strict": 1e-5, "default": 1e-4)."""
    tk, ck = (("capture_time_strict_median", "captured_strict") if rule == "strict"
              else ("capture_time_median", "captured"))
    pts = sorted((p[tk], p["effort_median"]) for p in points if math.isfinite(p[tk]) and p[ck] >= 0.5)
    if not pts or not math.isfinite(t):
        return math.nan, math.nan
    stair = min((e for tt, e in pts if tt <= t), default=math.nan)
    # lower convex-free envelope: the least effort at each time, then monotone in time
    ts = np.array([p[0] for p in pts])
    es = np.minimum.accumulate(np.array([p[1] for p in pts]))
    if t <= ts[0]:
        interp = float(es[0]) if t == ts[0] else math.nan
    else:
        interp = float(np.interp(t, ts, es))
    return stair, interp


class GatedApproach:
    """The DP approach of ``ctrl`` (a ``MinimumEffort``/``MinimumTime`` suppress controller) only
    where its cost-to-go is at most ``gate_periods`` periods' worth of the price of time
    (``lam * gate_periods * T``; the state is then about that close to a lock), u = 0 elsewhere:
    the chaotic motion brings the state into that funnel by itself. A policy of normalized
    actions (the approach of an ``OGYLock``)."""

    def __init__(self, ctrl, gate_periods: float):
        from agents.imitation import dp_costs

        vf = ctrl.value[0]
        self.costs, self.dp = dp_costs(vf), vf.policy
        self.gate_periods = float(gate_periods)
        lam = vf.effort_weight if vf.kind == "min_cost" else 1.0
        # min_time values count control steps: gate on steps; min_cost: on the cost
        self.c0 = (lam * self.gate_periods * vf.params.period if vf.kind == "min_cost"
                   else self.gate_periods * vf.control.M)

    def __call__(self, obs):
        _, Q = self.costs(obs)
        a = self.dp(obs)[:, 0]
        return np.where(Q.min(1) <= self.c0, a, 0.0)[:, None].astype(np.float32)


def train_suppress(args, out: Path):
    import torch

    from dwo_env import OscillatorParams

    from agents.controllers import MinimumEffort, MinimumTime, OGYLock
    from agents.imitation import dagger, make_student, point_reflection
    from agents.noninvasive import build_agent, lock_spec, tuned_ogy, upo_locks

    torch.set_num_threads(1)
    run = out / args.suppress_name
    run.mkdir(parents=True, exist_ok=True)
    P = OscillatorParams(mu=SUPPRESS_KW["mu"])
    u_max = SUPPRESS_KW["u_max"]
    if args.lock_R is None:
        locks = tuned_ogy(P, u_max, "all_upos").locks
    else:
        locks = upo_locks(P, u_max, max_period=2, radius=args.lock_radius, R=args.lock_R)
    spec = lock_spec(locks)
    # the frontier on the evaluation starts (cached: it does not depend on the student)
    fpath = run / "frontier.json"
    key = {"grid": args.grid, "weights": list(args.frontier_weights), "n": args.eval_n,
           "periods": args.eval_periods_suppress, "seed": args.eval_seed, "locks": spec}
    cached = json.loads(fpath.read_text()) if fpath.exists() else None
    teachers = {}
    if cached is not None and cached.get("key") == _json(key) and not args.recompute_frontier:
        frontier = cached["points"]
        _log(f"suppress frontier from {fpath}")
    else:
        frontier = []
        for lam in list(args.frontier_weights) + [math.inf]:
            t0 = time.perf_counter()
            if math.isinf(lam):
                ctrl = MinimumTime(P, u_max, "suppress", grid=args.grid, horizon_periods=30, locks=locks)
            else:
                ctrl = MinimumEffort(P, u_max, lam, "suppress", grid=args.grid, horizon_periods=60, locks=locks)
                teachers[lam] = ctrl
            solve_s = time.perf_counter() - t0
            m = suppress_metrics(ctrl, SUPPRESS_KW, args, f"DP lam={lam:g}")
            frontier.append({"effort_weight": lam, "solve_s": solve_s, **m})
            _log(f"suppress frontier lam={lam:g}: {frontier[-1]}")
        _write(fpath, {"key": key, "points": frontier})
    lam_t = float(args.teacher_weight)
    t0 = time.perf_counter()
    teacher = teachers.get(lam_t) or MinimumEffort(P, u_max, lam_t, "suppress", grid=args.grid,
                                                   horizon_periods=60, locks=locks)
    solve_s = time.perf_counter() - t0
    dp_ctrl = teacher
    if args.teacher_gate > 0:
        teacher = OGYLock(GatedApproach(teacher, args.teacher_gate), locks)
    lock = OGYLock(None, locks)

    def learner_states(obs):
        return ~lock.lock_force(obs)[1]

    train_kw = {"task": "suppress", **SUPPRESS_KW}
    model = make_student("ppo", train_kw, net_arch=args.net_arch, seed=args.seed,
                         log_std_init=args.log_std_init, activation=args.activation,
                         phase_grid=args.phase_grid)

    def cb(i, m, row):
        _log(f"suppress DAgger {row}")

    near = np.array([o.orbit.points[b] for o in locks for b in range(o.orbit.period)])  # at phase 0

    def reset_options(rollout_seed):
        """A share ``--near-starts`` of the envs starts within ``--near-sigma`` (Gaussian) of an
        orbit point at phase 0, the rest uniform in the env's start box (|x| <= 1.5, |v| <= 1)."""
        rng = np.random.default_rng(rollout_seed)
        n = args.n_envs_suppress
        k = int(round(args.near_starts * n))
        c = near[rng.integers(0, len(near), n)]
        x0 = np.where(np.arange(n) < k, c[:, 0] + args.near_sigma * rng.standard_normal(n),
                      rng.uniform(-1.5, 1.5, n))
        v0 = np.where(np.arange(n) < k, c[:, 1] + args.near_sigma * rng.standard_normal(n),
                      rng.uniform(-1.0, 1.0, n))
        return {"x0": x0, "v0": v0}

    costs = None
    if args.cost_loss:
        from agents.imitation import dp_costs

        raw = dp_costs(dp_ctrl.value[0])

        def costs(obs):
            """The DP's lookahead costs; a level that cannot reach within the DP's horizon (inf)
            costs the row's largest finite cost, a row without one gives no gradient (zeros)."""
            lv, q = raw(obs)
            fin = np.isfinite(q)
            top = np.where(fin, q, -np.inf).max(1, keepdims=True)
            q = np.where(fin, q, np.where(np.isfinite(top), top, 0.0))
            return lv, q
    res = dagger(teacher, model, train_kw, iterations=args.iterations, n_envs=args.n_envs_suppress,
                 periods=args.periods_suppress, seed=args.seed, mirror=point_reflection,
                 learner_states=learner_states, reset_options=reset_options if args.near_starts > 0 else None,
                 costs=costs, epochs=args.epochs, batch_size=args.batch_size, lr=args.lr,
                 lr_schedule=args.lr_schedule, progress=not args.no_progress, callback=cb)
    model.save(run / "model.zip")
    from stable_baselines3 import PPO

    agent_pol = build_agent(PPO.load(run / "model.zip", device="cpu"), P, u_max, spec)  # the shipped form
    agent = suppress_metrics(agent_pol, SUPPRESS_KW, args, "suppress_fast")
    tp = next((p for p in frontier if p["effort_weight"] == lam_t), None) if args.teacher_gate <= 0 else None
    teacher_m = tp or suppress_metrics(teacher, SUPPRESS_KW, args, f"DP lam={lam_t:g} gate={args.teacher_gate:g}")
    stair, interp = frontier_effort(frontier, agent["capture_time_strict_median"])
    stair_d, interp_d = frontier_effort(frontier, agent["capture_time_median"], "default")
    ev = {"env_kwargs": SUPPRESS_KW, "n": args.eval_n, "periods": args.eval_periods_suppress,
          "seed": args.eval_seed, "agent": agent,
          "teacher": {"effort_weight": lam_t, "gate_periods": args.teacher_gate, **teacher_m},
          "frontier": frontier,
          "frontier_effort_at_agent_time": {"strict": {"staircase": stair, "interpolated": interp},
                                            "default": {"staircase": stair_d, "interpolated": interp_d}},
          "effort_over_frontier": {"strict": {"staircase": agent["effort_median"] / stair,
                                              "interpolated": agent["effort_median"] / interp},
                                   "default": {"staircase": agent["effort_median"] / stair_d,
                                               "interpolated": agent["effort_median"] / interp_d}},
          "targets": {"captured_strict >= 0.95": agent["captured_strict"] >= 0.95,
                      "capture_time_strict_median <= 5": agent["capture_time_strict_median"] <= 5,
                      "capture_time_median (1e-4) <= 5": agent["capture_time_median"] <= 5,
                      "u_abs_steady_max <= 1e-4": agent["u_abs_steady_max"] <= 1e-4,
                      "effort <= 1.25 x frontier (strict times, staircase)": agent["effort_median"] <= 1.25 * stair,
                      "effort <= 1.25 x frontier (default times, staircase)":
                          agent["effort_median"] <= 1.25 * stair_d}}
    _write(run / "eval.json", ev)
    cfg = {"name": "suppress_fast", "algo": "ppo", "policy": "MlpPolicy", "kind": "ogy_lock",
           "env_id": "DoubleWell-v0", "env_kwargs": train_kw, "u_max": u_max,
           "reward": "none (imitation, no RL fine-tuning)",
           "method": "DAgger on the approach of the MinimumEffort DP controller (agents.imitation.dagger) "
                     + ("with the tuned all-UPO OGY locks (agents/hyperparams/ogy.yml)" if args.lock_R is None
                        else f"with OGY locks on the 8 UPOs of period <= 2 at radius {args.lock_radius:g}, "
                             f"R = {args.lock_R:g} (agents.controllers.upo_locks)")
                     + "; the learner acts only outside the locks' neighbourhoods (those states alone are "
                       "labelled); every state and its point reflection labelled; "
                     + ("the loss: the DP's cost-to-go regret of the student's action (dp_costs)" if args.cost_loss
                        else "the loss: squared error to the teacher's action, one-sided at the bounds")
                     + "; no RL fine-tuning; deployed as agents.noninvasive.build_agent(model, P, u_max, locks)",
           "teacher": {"class": "MinimumEffort", "effort_weight": lam_t, "grid": args.grid,
                       "horizon_periods": 60, "solve_s": solve_s, "gate_periods": args.teacher_gate,
                       "gate": "the DP approach where its cost-to-go <= lam * gate_periods * T, u = 0 "
                               "elsewhere (GatedApproach); 0: everywhere"},
           "locks": spec, "net_arch": args.net_arch, "log_std_init": args.log_std_init, "seed": args.seed,
           "activation": args.activation,
           "phase_grid": None if args.phase_grid is None else {"nodes": args.phase_grid[0],
                                                                 "features": args.phase_grid[1]},
           "dagger": {"iterations": args.iterations, "n_envs": args.n_envs_suppress,
                      "periods": args.periods_suppress, "near_starts": args.near_starts,
                      "near_sigma": args.near_sigma, "epochs": args.epochs, "batch_size": args.batch_size,
                      "lr": args.lr, "lr_schedule": args.lr_schedule, "rollout_seeds": f"seed + 10000*(i + 1) + env, i = 0..{args.iterations - 1}",
                      "samples": int(len(res.obs)), "history": res.history},
           "wall_s": {"teacher": solve_s, "dagger": res.wall_s}, "command": " ".join(sys.argv)}
    _write(run / "config.json", cfg)
    _log(f"suppress_fast: {agent}; frontier effort at its time {stair:.3g} (staircase), {interp:.3g} (interp)")
    return ev


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    ap.add_argument("--agents", nargs="+", choices=AGENTS, default=list(AGENTS[:2]),
                    help="which agents to train (shipped_jump: report the shipped u_max = 0.1 jump agent "
                         "beside its DP controller)")
    ap.add_argument("--out", default="runs/frontier_agents", help="output folder (one subfolder per agent)")
    ap.add_argument("--seed", type=int, default=0, help="student init, rollout and fit seed")
    ap.add_argument("--grid", type=int, default=301, help="DP grid side (nodes per axis)")
    ap.add_argument("--net-arch", type=_arch, default=[64, 64], help="actor (and critic) widths, e.g. 64x64")
    ap.add_argument("--log-std-init", type=float, default=-2.0, help="PPO log std (unused by the imitation)")
    ap.add_argument("--activation", choices=("tanh", "relu"), default="tanh", help="the MLP's activation")
    ap.add_argument("--phase-grid", type=_grid_spec, default=None, metavar="NODESxFEATURES",
                    help="suppress: a learned feature grid per control phase in front of the MLP "
                         "(agents.features.PhaseGridFeatures), e.g. 96x4; default none (the raw observation)")
    ap.add_argument("--iterations", type=int, default=5, help="DAgger iterations")
    ap.add_argument("--epochs", type=int, default=10, help="fit epochs per DAgger iteration")
    ap.add_argument("--batch-size", type=int, default=512, help="fit minibatch size")
    ap.add_argument("--lr", type=float, default=1e-3, help="fit learning rate (Adam)")
    ap.add_argument("--lr-schedule", choices=("constant", "cosine"), default="constant",
                    help="the fit's learning rate within each DAgger iteration")
    ap.add_argument("--n-envs", type=int, default=64, help="jump: envs per DAgger rollout")
    ap.add_argument("--periods-jump", type=float, default=40.0, help="jump: periods per DAgger rollout")
    ap.add_argument("--n-envs-suppress", type=int, default=256, help="suppress: envs per DAgger rollout")
    ap.add_argument("--periods-suppress", type=float, default=15.0, help="suppress: periods per DAgger rollout")
    ap.add_argument("--lock-R", type=float, default=FAST_LOCKS["R"],
                    help="suppress: the OGY locks' LQR control weight R on every UPO of period <= 2 "
                         "(agents.controllers.upo_locks); a negative value: the tuned locks of "
                         "agents/hyperparams/ogy.yml (R = 1000, r = 0.02)")
    ap.add_argument("--lock-radius", type=float, default=FAST_LOCKS["radius"],
                    help="suppress: the locks' neighbourhood radius (with --lock-R >= 0)")
    ap.add_argument("--teacher-weight", type=float, default=1e-4,
                    help="suppress: the MinimumEffort price of time lam of the teacher")
    ap.add_argument("--teacher-gate", type=float, default=0.0,
                    help="suppress: the teacher's DP approach acts only within this many periods' worth "
                         "of cost-to-go (u = 0 elsewhere); 0: everywhere")
    ap.add_argument("--cost-loss", action="store_true",
                    help="suppress: fit the DP's cost-to-go regret of the student's action "
                         "(agents.imitation.dp_costs, AggreVaTe-style) instead of the squared error")
    ap.add_argument("--near-starts", type=float, default=0.0,
                    help="suppress: share of the DAgger rollouts started near an orbit point (phase 0)")
    ap.add_argument("--near-sigma", type=float, default=0.15, help="suppress: spread of those starts")
    ap.add_argument("--frontier-weights", type=float, nargs="+", default=list(FRONTIER_WEIGHTS),
                    help="suppress: the MinimumEffort prices of time of the frontier (plus MinimumTime)")
    ap.add_argument("--recompute-frontier", action="store_true", help="ignore a cached frontier.json")
    ap.add_argument("--suppress-name", default="suppress_fast", help="suppress run subfolder")
    ap.add_argument("--eval-n", type=int, default=32, help="evaluation starts")
    ap.add_argument("--eval-periods-jump", type=float, default=160.0, help="jump evaluation horizon (periods)")
    ap.add_argument("--eval-periods-suppress", type=float, default=500.0, help="suppress evaluation horizon")
    ap.add_argument("--eval-seed", type=int, default=1000, help="evaluation seed (env i: seed + i)")
    ap.add_argument("--no-progress", action="store_true", help="no progress bars")
    args = ap.parse_args(argv)
    if args.lock_R is not None and args.lock_R < 0:
        args.lock_R = None
    elif not (args.lock_radius > 0):
        ap.error(f"--lock-radius {args.lock_radius!r}: allowed > 0")
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    if "jump_small_force" in args.agents:
        train_jump(args, out)
    if "suppress_fast" in args.agents:
        train_suppress(args, out)
    if "shipped_jump" in args.agents:
        shipped_jump(args, out)


if __name__ == "__main__":
    main()
