"""The optimal frontiers of both tasks (issue 18): how far from optimal each policy is.

    python scripts/optimal_frontier.py [--out runs/optimal] [--quick] [--parts a,b,c,d,e]

(a) jump at mu = 0.05 and 0.24, u_max in {0.02, ..., 0.2}: the switch time of the certified lower
    bound (`analysis.optimal_control.lower_bound`), of the DP policy in the env
    (`agents.controllers.MinimumTime`), of the energy pump and of the shipped jump agents,
    and the share of switch commands met within 5 periods (reach and hold to the next command,
    `agents.evaluate.command_stats`); the smallest u_max at which the lower bound still
    allows a switch within 5 and within 50 periods from the left well (below it: certified
    infeasible);
(b) suppress at mu = 0.24, u_max = 0.1: the effort-capture-time frontier (``MinimumEffort`` swept
    over the price of time lam, and ``MinimumTime``), with every suppress policy placed on it;
(c) pictures of the value function T*(x, v) at phase 0 for both tasks, and of the lower bound;
(d) the DP policies recomputed at mu in {0.21, 0.25, 0.36}: solve time, capture, switches;
(e) the lower bound's convergence as the boxes shrink (full and a tight domain), and round by
    round of the adaptive subdivision (``--e-adaptive-only``: only those), against the DP policy's
    first entry from the left well's natural orbit.

``--parts a_search`` reruns only part (a)'s certificate search (the adaptive bound), keeping the
rest of part (a) from --out's frontier.json; ``--parts a_agents`` only its shipped agents' columns
(after an agent is re-shipped: ~2 min instead of part (a)'s ~15).

Every policy of a table is evaluated on the same starts, horizon and metric
(`agents.evaluate.evaluate`, seed 1000). Writes ``frontier.json``, ``tables.txt`` and the
figures into ``--out`` (``figures/optimal`` holds the committed run).
"""

from __future__ import annotations

import argparse
import json
import math
import time
from pathlib import Path

import numpy as np

MU_JUMP = (0.05, 0.24)
U_MAXES = (0.02, 0.03, 0.04, 0.05, 0.07, 0.1, 0.15, 0.2)
LAMS = (1e-6, 1e-5, 1e-4, 1e-3, 1e-2, 1e-1)
MU_OTHER = (0.21, 0.25, 0.36)
#: Smallest u_max the infeasibility search tries.
SEARCH_FLOOR = 1e-3
#: Leaf budget of the adaptive lower bound (over the 20 phase slices) in parts (a) and (e).
ADAPTIVE_BOXES = 1_200_000


def _log(msg):
    print(f"[{time.strftime('%H:%M:%S')}] {msg}", flush=True)


def reference_state(P):
    """The left well's reference state at phase 0: its u = 0 natural (period-1) orbit where
    the oscillator settles in the left well (mu = 0.05), else the well bottom (mu = 0.24: no
    orbit stays in one well)."""
    from dwo_env.dynamics import simulate

    _, x, v = simulate(P, -P.well_bottom, 0.0, 300 * P.period, P.period / 200)
    if np.all(x[-2000:] < 0) and np.all(P.energy(x[-2000:], v[-2000:]) < 0):
        return float(x[-1]), float(v[-1]), "natural orbit of the left well"
    return -P.well_bottom, 0.0, "left well bottom"


def command_records(roll, m, command_steps, within):
    """Per switch command: the state at its start and the time (periods) to the capture that
    is held to the command's end (inf if not met within ``within`` periods)."""
    x, v, H, tg = roll["x"], roll["v"], roll["energy"], roll["target"]
    n_steps = x.shape[0] - 1
    limit = int(round(within * m))
    out = []
    for start in range(0, n_steps - command_steps + 1, command_steps):
        end = start + command_steps
        for i in range(x.shape[1]):
            t = tg[start, i]
            if np.sign(x[start, i]) == t and H[start, i] < 0:
                continue  # already there: not a switch command
            seg = (np.sign(x[start + 1:end + 1, i]) == t) & (H[start + 1:end + 1, i] < 0)
            stays = np.flip(np.logical_and.accumulate(np.flip(seg)))
            first = int(np.argmax(stays)) if stays.any() else -1
            met = 0 <= first < limit
            out.append((x[start, i], v[start, i], t, (first + 1) / m if met else math.inf))
    return np.array(out).reshape(-1, 4)


def part_a(args, out):
    from agents import controllers as C
    from agents.rollout import rollout
    from analysis.optimal_control import Well, lower_bound
    from dwo_env import OscillatorParams

    rows, smallest = [], {}
    n, periods = (4, 60) if args.quick else (16, 160)
    umaxes = (0.05, 0.1) if args.quick else U_MAXES
    boxes = 101 if args.quick else 301
    for mu in ((0.05,) if args.quick else MU_JUMP):
        P = OscillatorParams(mu=mu)
        x0, v0, ref = reference_state(P)
        for u_max in umaxes:
            t0 = time.perf_counter()
            kw = {"mu": mu, "u_max": u_max}
            dp = C.MinimumTime(P, u_max, "jump", grid=args.grid, horizon_periods=20)
            t_dp = time.perf_counter() - t0
            lb = lower_bound(P, u_max, Well(+1), boxes=boxes, horizon_periods=10)
            roll = rollout(dp, {**kw, "task": "jump"}, n_envs=n, periods=periods, seed=1000)
            rec = command_records(roll, 20, 200, 5.0)
            lbs = np.array([lb.periods(r[0], r[1]) if r[2] > 0 else
                            lower_bound_mirror(lb, r[0], r[1]) for r in rec])
            met = np.isfinite(rec[:, 3])
            ok = bool(np.all(lbs[met] <= rec[met, 3] + 1e-12))
            row = {"mu": mu, "u_max": u_max, "reference": ref,
                   "lb_ref": float(lb.periods(x0, v0)), "dp_value_ref": float(dp.periods(x0, v0)),
                   "dp_solve_s": t_dp, "dp_commands": int(len(rec)), "dp_met": float(met.mean()),
                   "dp_switch_median": float(np.median(rec[met, 3])) if met.any() else math.inf,
                   "lb_commands_median": float(np.median(lbs[met])) if met.any() else math.nan,
                   "lb_over_dp_median": float(np.median(lbs[met] / rec[met, 3])) if met.any() else math.nan,
                   "bound_below_achieved": ok}
            row.update(_policy_cells(P, u_max, n, periods))
            rows.append(row)
            _log(f"jump mu={mu} u_max={u_max}: lb(ref) {row['lb_ref']:.3g}, DP value {row['dp_value_ref']:.3g}, "
                 f"DP met {row['dp_met']:.3f} median {row['dp_switch_median']:.3g}; bound <= achieved: {ok}")
        smallest.update(certificate_search(P, x0, v0, ref, mu, umaxes, args.quick))
    _plot_a(rows, out)
    return {"rows": rows, "certified_infeasible": smallest, "n": n, "periods": periods,
            "boxes": boxes}


def certificate_search(P, x0, v0, ref, mu, umaxes, quick=False, horizons=(5.0, 50.0)):
    """The smallest u_max at which the adaptive lower bound (refined at the reference state)
    still allows a switch within 5 and within 50 periods: below it no admissible control
    switches that fast (certified). One adaptive bound at the search's floor first: if it allows
    the switch there, there is no certificate at any u_max of the search (the bound there and at
    the smallest u_max of the table are reported: how far it gets); else a geometric bisection."""
    from analysis.optimal_control import Well, lower_bound

    kw = dict(boxes=61 if quick else 101, max_depth=3 if quick else 5,
              max_boxes=300_000 if quick else ADAPTIVE_BOXES, refine_at=[(x0, v0)])
    out = {}
    for horizon in horizons:
        def bound(u):
            lb = lower_bound(P, u, Well(+1), horizon_periods=horizon, **kw)
            t = lb.table
            _log(f"  adaptive bound mu={mu} u_max={u:.4g} (horizon {horizon:g}): {float(lb.periods(x0, v0)):.3g} "
                 f"periods, {t.leaves} boxes, {t.rounds[-1]['seconds']:.0f} s ({t.stop})")
            return float(lb.periods(x0, v0)), t.leaves, t.stop

        at_floor, leaves, stop = bound(SEARCH_FLOOR)
        rec = {"reference": ref, "bound_at_floor": at_floor, "boxes_at_floor": leaves, "stop_at_floor": stop}
        if at_floor <= horizon:
            rec.update(infeasible_below=SEARCH_FLOOR, allowed_at=SEARCH_FLOOR)
            if horizon == 5.0:
                rec["bound_at_smallest_table_u_max"] = (min(umaxes), bound(min(umaxes))[0])
        else:
            lo, hi = SEARCH_FLOOR, min(umaxes)
            while bound(hi)[0] > horizon and hi < 1.0:
                lo, hi = hi, hi * 2
            for _ in range(2 if quick else 4):
                mid = math.sqrt(lo * hi)
                if bound(mid)[0] > horizon:
                    lo = mid
                else:
                    hi = mid
            rec.update(infeasible_below=lo, allowed_at=hi)
        out[f"mu={mu}, within {horizon:g} periods"] = rec
        if rec["infeasible_below"] <= SEARCH_FLOOR:
            _log(f"jump mu={mu}: no certificate within {horizon:g} periods (the bound is {at_floor:.3g} periods "
                 f"at u_max = {SEARCH_FLOOR:g})")
        else:
            _log(f"jump mu={mu}: the bound forbids a switch within {horizon:g} periods below u_max = "
                 f"{rec['infeasible_below']:.4g}")
    return out


def _policy_cells(P, u_max, n, periods, agents_only=False) -> dict:
    """Part (a)'s columns of the energy pump (unless ``agents_only``) and the shipped jump
    agents at ``(P.mu, u_max)``: ``{"LABEL: met": share, "LABEL: switch": median periods}``,
    every policy on the same starts (``n``, ``periods``, seed 1000)."""
    from agents import controllers as C
    from agents import pretrained
    from agents.evaluate import evaluate, evaluation_kwargs

    kw = {"mu": P.mu, "u_max": u_max}
    others = [] if agents_only else [("energy pump", C.EnergyPump(P, u_max), kw)]
    for name in ("jump", "jump_sac"):
        others.append((f"agent {name}", pretrained.load(name),
                       evaluation_kwargs(pretrained.env_kwargs(name), **kw)))
    cells = {}
    for label, pol, ekw in others:
        res = evaluate(pol, "jump", env_kwargs=ekw, n=n, periods=periods, lyapunov=False,
                       transient=max(0, min(100, periods - 50)), name=label)
        cells[f"{label}: met"] = res.metrics["met"]
        cells[f"{label}: switch"] = res.metrics["switch_time"]
    return cells


def part_a_agents(args, out):
    """Only the shipped agents' columns of part (a) (``--parts a_agents``: after an agent is
    re-shipped), re-evaluated on part (a)'s starts into --out's frontier.json's part a; the DP,
    bound and pump entries are kept."""
    from dwo_env import OscillatorParams

    a = json.loads((Path(args.out) / "frontier.json").read_text())["a"]
    for row in a["rows"]:
        row.update(_policy_cells(OscillatorParams(mu=row["mu"]), row["u_max"], a["n"], a["periods"],
                                 agents_only=True))
        _log(f"jump mu={row['mu']} u_max={row['u_max']}: PPO met {row['agent jump: met']:.3f} "
             f"median {row['agent jump: switch']:.3g}")
    _plot_a(a["rows"], out)
    return a


def part_a_search(args, out):
    """Only the certificate search of part (a) (``--parts a_search``), into --out's
    frontier.json's part a (its other rows kept)."""
    from dwo_env import OscillatorParams

    path = Path(args.out) / "frontier.json"
    a = json.loads(path.read_text())["a"]
    umaxes = (0.05, 0.1) if args.quick else U_MAXES
    smallest = {}
    for mu in ((0.05,) if args.quick else MU_JUMP):
        P = OscillatorParams(mu=mu)
        x0, v0, ref = reference_state(P)
        smallest.update(certificate_search(P, x0, v0, ref, mu, umaxes, args.quick))
    a["certified_infeasible"] = smallest
    return a


def lower_bound_mirror(lb, x, v):
    """The bound to the LEFT well from the right-well bound, by the system's symmetry
    (x, v, t) -> (-x, -v, t + T/2): ``T_{-1}(x, v, phase 0) = T_{+1}(-x, -v, phase pi)``."""
    return float(lb.periods(-x, -v, math.pi))


def _plot_a(rows, out):
    from analysis._mpl import subplots

    fig, (ax1, ax2) = subplots(1, 2, figsize=(11, 4.4))
    series = [("DP policy", "dp_met", "dp_switch_median", "C0", "o"),
              ("energy pump", "energy pump: met", "energy pump: switch", "C1", "."),
              ("agent jump (PPO)", "agent jump: met", "agent jump: switch", "C2", "."),
              ("agent jump_sac", "agent jump_sac: met", "agent jump_sac: switch", "C3", ".")]
    for mu, ls in zip(MU_JUMP, ("-", "--")):
        r = [x for x in rows if x["mu"] == mu]
        if not r:
            continue
        u = np.array([x["u_max"] for x in r])
        dp_ok = np.array([x["dp_met"] >= 0.5 for x in r])
        lb = np.array([x["lb_commands_median"] for x in r])
        ax1.plot(u[dp_ok], lb[dp_ok], "k" + ls, marker="v", label=f"lower bound (at the DP's commands), mu={mu}")
        for label, met_key, t_key, col, mk in series:
            met = np.array([x[met_key] for x in r])
            t = np.array([x[t_key] for x in r], dtype=float)
            ax1.plot(u, np.where(met >= 0.5, t, np.nan), col + ls, marker=mk, label=f"{label}, mu={mu}")
            ax2.plot(u, met, col + ls, marker=mk, label=f"{label}, mu={mu}")
    for ax in (ax1, ax2):
        ax.set_xscale("log")
        ax.set_xticks(U_MAXES)
        ax.set_xticklabels([f"{u:g}" for u in U_MAXES], fontsize=7)
        ax.minorticks_off()
        ax.set_xlabel("u_max")
    ax1.set_ylabel("median switch time (forcing periods)")
    ax1.set_title("jump: median switch time over the met commands,\ndrawn where >= half of the "
                  "commands are met (solid mu = 0.05, dashed 0.24)", fontsize=9)
    ax1.legend(fontsize=6)
    ax2.set_ylabel("share of switch commands met within 5 periods")
    ax2.set_title("jump: commands met (reach within 5 periods, hold to the next command);\n"
                  "16 starts x 160 periods, the same commands for every policy", fontsize=9)
    fig.tight_layout()
    fig.savefig(out / "jump_frontier.png", dpi=120)


#: The suppress frontier's locks: the tuned ones (agents/hyperparams/ogy.yml, periodic LQR at
#: R = 1000) and the fast ones of suppress_fast (R = 0.1: the lock phase from the neighbourhood's
#: edge to the strict capture tolerance takes ~1 period instead of ~8).
LOCK_SETS = {"tuned": {"radius": 0.02, "R": 1000.0}, "fast": {"radius": 0.02, "R": 0.1}}
#: Extra prices of time of the fast-lock frontier (where suppress_fast sits).
LAMS_FAST = (3e-4, 3e-3, 3e-2)


def part_b(args, out):
    """The suppress frontier for each lock set of `LOCK_SETS` (``MinimumEffort`` over lam and
    ``MinimumTime``, the DP targeting of the locks' neighbourhoods then the locks), and every
    suppress policy on the same starts. Both capture rules are reported: the kit's (strobe
    repeat within 1e-4) and the strict one (1e-5). A frontier whose key (lams, locks, grid, starts)
    matches ``--out``'s frontier.json is reused, the policies are always re-evaluated."""
    from agents import controllers as C
    from agents.cli import build_policies
    from agents.evaluate import evaluate
    from agents.pretrained import available
    from analysis.periodic_orbits import find_periodic_orbits
    from dwo_env import OscillatorParams

    P = OscillatorParams(mu=0.24)
    kw = {"mu": 0.24, "u_max": 0.1}
    n, periods = (8, 200) if args.quick else (32, 500)
    orbits = find_periodic_orbits(P, 2, steps_per_period=200)
    old = getattr(args, "_previous", {}).get("b", {})
    frontiers = {}
    for name, ls in LOCK_SETS.items():
        lams = LAMS[::2] if args.quick else LAMS
        if name == "fast" and not args.quick:
            lams = tuple(sorted(lams + LAMS_FAST))
        key = {"lams": list(lams), "locks": ls, "grid": args.grid, "n": n, "periods": periods}
        prev = old.get("frontiers", {}).get(name, {})
        if prev.get("key") == key:
            frontiers[name] = prev
            _log(f"suppress frontier ({name} locks) reused from frontier.json")
            continue
        locks = C.upo_locks(P, 0.1, radius=ls["radius"], R=ls["R"], orbits=orbits)
        pts = []
        for lam in list(lams) + [math.inf]:
            t0 = time.perf_counter()
            if math.isinf(lam):
                ctrl = C.MinimumTime(P, 0.1, "suppress", grid=args.grid, horizon_periods=30, locks=locks)
            else:
                ctrl = C.MinimumEffort(P, 0.1, lam, "suppress", grid=args.grid, horizon_periods=60,
                                       locks=locks)
            solve_s = time.perf_counter() - t0
            pts.append({"lam": lam, "solve_s": solve_s, **_sup(ctrl, kw, n, periods, f"min effort lam={lam:g}")})
            _log(f"suppress frontier ({name} locks) lam={lam:g}: {pts[-1]}")
        frontiers[name] = {"key": key, "points": pts}
    placed = []
    names = ["zero", "pyragas", "ogy", "ogy-all", "pretrained", "pretrained:suppress_noninvasive"]
    names += [f"pretrained:{a}" for a in ("suppress_fast",) if a in available()]
    policies = list(build_policies(names, "suppress", kw))
    fast = C.OGYLock(None, C.upo_locks(P, 0.1, orbits=orbits, **LOCK_SETS["fast"]))
    policies.insert(4, ("OGY, all 8 UPOs, fast locks (r=0.02, R=0.1)", fast, kw))
    for label, pol, ekw in policies:
        placed.append({"policy": label, **_sup(pol, ekw, n, periods, label)})
        _log(f"suppress {label}: {placed[-1]}")
    _plot_b(frontiers, placed, out, n, periods)
    return {"frontiers": frontiers, "policies": placed, "n": n, "periods": periods}


def _sup(pol, kw, n, periods, name):
    """The kit's suppress metrics of ``pol`` (`agents.evaluate.evaluate`, seed 1000) and its
    capture under the strict rule (strobe repeat within 1e-5, |u| <= 1e-4 from then on) on the
    same rollout starts."""
    from agents.evaluate import capture_times, evaluate
    from agents.rollout import rollout
    from dwo_env.policies import as_policy

    m = evaluate(pol, "suppress", env_kwargs=kw, n=n, periods=periods, lyapunov=False, name=name).metrics
    rec = rollout(as_policy(pol), {"task": "suppress", **kw}, n_envs=n, periods=periods, seed=1000)
    u = rec["u"][1:]
    ct = capture_times(rec["x"], rec["v"], u, int(round(rec["period"] / rec["dt"])), tol=1e-5)
    return {"captured": m["captured"], "capture_time": m["capture_time_median"],
            "captured_strict": float(np.isfinite(ct).mean()), "capture_time_strict": float(np.median(ct)),
            "effort": m["effort_median"], "u_rms_steady": m["u_rms_steady_median"],
            "u_abs_tail_max": float(np.abs(u[-100 * int(round(rec["period"] / rec["dt"])):]).max())}


def _plot_b(frontiers, placed, out, n, periods):
    from analysis._mpl import subplots

    fig, axs = subplots(1, 2, figsize=(13, 5.2))
    floor = 1e-7
    for ax, tk, ck, rule in ((axs[0], "capture_time", "captured", "the kit's rule: strobe repeat within 1e-4"),
                             (axs[1], "capture_time_strict", "captured_strict", "strict rule: within 1e-5")):
        for (name, fr), style in zip(frontiers.items(), ("k--o", "k-o")):
            ls = LOCK_SETS.get(name, {})
            f = sorted((r for r in fr["points"] if np.isfinite(r[tk])), key=lambda r: -r["lam"])  # the sweep
            ax.plot([r[tk] for r in f], [r["effort"] for r in f], style, ms=4,
                    label=f"DP frontier, {name} locks (R={ls.get('R', '?'):g}): min effort + lam t")
        for j, r in enumerate(placed):
            e = max(r["effort"], floor)
            t = r[tk] if np.isfinite(r[tk]) else periods
            ax.plot([t], [e], marker="s", ls="", color=f"C{j}",
                    label=f"{r['policy']} (captured {r[ck]:.2f})" + (" [effort 0 drawn at 1e-7]" if r["effort"] < floor else "")
                    + (" [never captured: drawn at the horizon]" if not np.isfinite(r[tk]) else ""))
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("median capture time (forcing periods)")
        ax.set_ylabel("median total effort int u^2 dt")
        ax.set_title(f"suppress, mu = 0.24, u_max = 0.1 ({n} starts, {periods} periods)\n"
                     f"capture: {rule}, |u| <= 1e-4 from then on", fontsize=9)
        ax.legend(fontsize=5.5)
    fig.tight_layout()
    fig.savefig(out / "suppress_frontier.png", dpi=120)


def part_c(args, out):
    from agents import controllers as C
    from analysis._mpl import subplots
    from analysis.optimal_control import Well, lower_bound, min_time
    from dwo_env import OscillatorParams

    P = OscillatorParams(mu=0.05)
    fig, axs = subplots(2, 2, figsize=(12, 9.5))
    for ax, u in zip(axs[0], (0.05, 0.1)):
        min_time(P, u, Well(+1, hold_periods=10), grid=args.grid, horizon_periods=20).plot(ax=ax)
    lower_bound(P, 0.1, Well(+1), boxes=101 if args.quick else 301, horizon_periods=10
                ).plot(ax=axs[1][0])
    ctrl = C.MinimumTime(OscillatorParams(mu=0.24), 0.1, "suppress", grid=args.grid, horizon_periods=30)
    ctrl.value[0].plot(ax=axs[1][1])
    fig.tight_layout()
    fig.savefig(out / "value_functions.png", dpi=110)
    return {}


def part_d(args, out):
    from agents import controllers as C
    from agents.evaluate import evaluate
    from dwo_env import OscillatorParams

    rows = []
    n, periods = (4, 200) if args.quick else (16, 300)
    for mu in (MU_OTHER[:1] if args.quick else MU_OTHER):
        P = OscillatorParams(mu=mu)
        t0 = time.perf_counter()
        sup = C.MinimumTime(P, 0.1, "suppress", grid=args.grid, horizon_periods=30)
        t_s = time.perf_counter() - t0
        rs = evaluate(sup, "suppress", env_kwargs={"mu": mu, "u_max": 0.1}, n=n, periods=periods,
                      lyapunov=False, name=f"min time mu={mu}")
        t0 = time.perf_counter()
        jmp = C.MinimumTime(P, 0.1, "jump", grid=args.grid, horizon_periods=20)
        t_j = time.perf_counter() - t0
        rj = evaluate(jmp, "jump", env_kwargs={"mu": mu, "u_max": 0.1}, n=n, periods=min(periods, 160),
                      lyapunov=False, transient=max(0, min(100, min(periods, 160) - 50)),
                      name=f"min time mu={mu}")
        rows.append({"mu": mu, "suppress_solve_s": t_s, **{f"suppress_{k}": v for k, v in _sup(rs).items()},
                     "jump_solve_s": t_j, "jump_met": rj.metrics["met"], "jump_switch": rj.metrics["switch_time"]})
        _log(f"mu={mu}: {rows[-1]}")
    return {"rows": rows, "n": n, "periods": periods}


def _dp_first_entry(P, u_max, x0, v0, grid):
    """The DP policy's first entry (periods) into the right well from ``(x0, v0)`` at phase 0,
    in the env."""
    from analysis.optimal_control import Well, min_time
    from dwo_env.vector_env import DoubleWellVectorEnv

    vf = min_time(P, u_max, Well(+1), grid=grid, horizon_periods=12)
    env = DoubleWellVectorEnv(1, task="jump", mu=P.mu, u_max=u_max, command_periods=1e6, max_periods=13)
    obs, _ = env.reset(seed=0, options={"x0": x0, "v0": v0, "t0": 0.0, "target_well": 1.0})
    for step in range(1, 241):
        obs, _, _, _, info = env.step(vf.policy(obs))
        if info["x"][0] > 0 and info["energy"][0] < 0:
            return step / 20
    return math.inf


def adaptive_rows(P, u_max, x0, v0, first, quick=False):
    """The adaptive bound's convergence: one row per refinement round (leaves over the 20
    slices, the finest box, the bound at the reference state, the ratio to the DP entry and the
    cumulative seconds), from `lower_bound(refine_at=...)` on a 101 base grid, depth 5."""
    from analysis.optimal_control import Well, energy_floor, lower_bound

    floor = float(energy_floor(P, u_max, Well(+1), x0, v0))
    lb = lower_bound(P, u_max, Well(+1), boxes=61 if quick else 101, horizon_periods=10,
                     refine_at=[(x0, v0)], max_depth=3 if quick else 5,
                     max_boxes=300_000 if quick else ADAPTIVE_BOXES)
    t = lb.table
    rows = []
    for i, r in enumerate(t.rounds):
        val = max(r["steps"][0] / t.control_steps_per_period, floor)   # as LowerBound.periods
        rows.append({"u_max": u_max, "round": i, "leaves": r["leaves"], "finest": r["finest"][0],
                     "lb": val, "dp_entry": first, "ratio": val / first, "seconds": r["seconds"]})
    _log(f"adaptive bound u_max={u_max}: {rows[-1]['lb']:.3g} periods at {rows[-1]['leaves']} leaves "
         f"({t.stop}; {t.violations} violations), DP entry {first:.3g}")
    return rows, {"stop": t.stop, "violations": t.violations, "final_periods": float(lb.periods(x0, v0))}


def part_e(args, out):
    """The lower bound from the left well's natural orbit (mu = 0.05) as the boxes shrink, next to
    the DP policy's first entry into the right well from the same state, in the env: uniform
    boxes (full and a tight domain), and adaptive subdivision round by round."""
    from analysis.optimal_control import Well, lower_bound
    from dwo_env import OscillatorParams

    P = OscillatorParams(mu=0.05)
    x0, v0, ref = reference_state(P)
    old = {}
    if args.e_adaptive_only:
        path = Path(args.out) / "frontier.json"
        old = json.loads(path.read_text()).get("e", {}) if path.exists() else {}
    rows = old.get("rows", [])
    adaptive, info = [], {}
    sizes = (101, 201) if args.quick else (101, 201, 301, 401, 501)
    for u_max in (0.05, 0.1):
        first = _dp_first_entry(P, u_max, x0, v0, args.grid)
        if not args.e_adaptive_only:
            for domain, name in ((None, "full"), ((-1.3, 1.3, -0.9, 0.9), "tight")):
                for b in sizes:
                    t0 = time.perf_counter()
                    lb = lower_bound(P, u_max, Well(+1), boxes=b, domain=domain, horizon_periods=10)
                    val = float(lb.periods(x0, v0))
                    rows.append({"u_max": u_max, "domain": name, "boxes": b, "lb": val, "dp_entry": first,
                                 "ratio": val / first, "seconds": time.perf_counter() - t0})
                    _log(f"bound u_max={u_max} {name} {b} boxes: {val:.3g} vs DP entry {first:.3g} periods")
        r, info[str(u_max)] = adaptive_rows(P, u_max, x0, v0, first, args.quick)
        adaptive += r
    return {"rows": rows, "adaptive": adaptive, "adaptive_info": info, "reference": ref}


class _HelpFormatter(argparse.ArgumentDefaultsHelpFormatter, argparse.RawDescriptionHelpFormatter):
    """Defaults shown, the description's layout kept."""


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=_HelpFormatter)
    ap.add_argument("--out", default="runs/optimal", help="output folder (the committed run is "
                    "figures/optimal)")
    ap.add_argument("--quick", action="store_true", help="a smoke run: fewer points, coarser grids")
    ap.add_argument("--grid", type=int, default=301, help="DP grid nodes per side")
    ap.add_argument("--parts", default="a,b,c,d,e", help="which parts to run (comma-separated)")
    ap.add_argument("--e-adaptive-only", action="store_true", help="part e: keep the uniform rows of "
                    "--out's frontier.json, recompute the DP entries and the adaptive rounds")
    ap.add_argument("--tables", action="store_true", help="only redraw the figures of parts a and b and rewrite tables.txt from "
                    "--out's frontier.json")
    args = ap.parse_args(argv)
    if args.tables:
        result = json.loads((Path(args.out) / "frontier.json").read_text())
        if "a" in result:
            _plot_a(result["a"]["rows"], Path(args.out))
        if "b" in result:
            _plot_b(result["b"]["frontiers"], result["b"]["policies"], Path(args.out), result["b"]["n"],
                    result["b"]["periods"])
        (Path(args.out) / "tables.txt").write_text(tables(result))
        print(tables(result))
        return
    if args.quick:
        args.grid = min(args.grid, 151)
    import torch

    torch.set_num_threads(1)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    path = out / "frontier.json"
    result = json.loads(path.read_text()) if path.exists() else {}
    args._previous = result  # part b reuses a frontier whose key matches
    for part in args.parts.split(","):
        t0 = time.perf_counter()
        # a_search: part a's certificate search only; a_agents: its shipped agents' columns only
        key = "a" if part in ("a_search", "a_agents") else part
        result[key] = globals()["part_" + part](args, out)
        result[key]["seconds" if key == part else part[2:] + "_seconds"] = time.perf_counter() - t0
        path.write_text(json.dumps(result, indent=1, default=float))
        _log(f"part {part} done in {time.perf_counter() - t0:.0f} s")
    (out / "tables.txt").write_text(tables(result))
    print(tables(result))


def tables(result) -> str:
    lines = []
    if "a" in result:
        lines.append("(a) jump: switch time (forcing periods) and commands met within 5 periods")
        lines.append(f"{'mu':>5} {'u_max':>6} {'lb(ref)':>8} {'T*(ref)':>8} {'lb cmd':>7} {'DP':>6} "
                     f"{'lb/DP':>6} {'DP met':>7} {'pump':>10} {'PPO':>10} {'SAC':>10}  bound<=achieved")
        for r in result["a"]["rows"]:
            def cell(k):
                return f"{r[k + ': met']:.2f}/{r[k + ': switch']:.3g}"
            lines.append(f"{r['mu']:>5} {r['u_max']:>6} {r['lb_ref']:>8.3g} {r['dp_value_ref']:>8.3g} "
                         f"{r['lb_commands_median']:>7.3g} {r['dp_switch_median']:>6.3g} {r['lb_over_dp_median']:>6.2f} "
                         f"{r['dp_met']:>7.3f} {cell('energy pump'):>10} {cell('agent jump'):>10} "
                         f"{cell('agent jump_sac'):>10}  {r['bound_below_achieved']}")
        lines.append("  (ref: the left well's reference state at phase 0; lb cmd, DP: medians over the met "
                     "commands; pump/PPO/SAC: met share/median switch time)")
        for k, v in result["a"]["certified_infeasible"].items():
            if v["infeasible_below"] <= SEARCH_FLOOR:
                far = (f"; the adaptive bound reaches {v['bound_at_floor']:.3g} periods at u_max = "
                       f"{SEARCH_FLOOR:g}") if "bound_at_floor" in v else ""
                if "bound_at_smallest_table_u_max" in v:
                    u, b = v["bound_at_smallest_table_u_max"]
                    far += f" and {b:.3g} at {u:g}"
                lines.append(f"  {k}: no certificate: the bound allows the switch at every u_max >= "
                             f"{SEARCH_FLOOR:g} (the search's floor), from the {v['reference']}{far}")
            else:
                lines.append(f"  {k}: certified infeasible below u_max = {v['infeasible_below']:.4g} "
                             f"(the bound allows it at {v['allowed_at']:.4g}), from the {v['reference']}")
    if "b" in result:
        lines.append("(b) suppress, mu = 0.24, u_max = 0.1: captured share, median capture time (periods) under "
                     "the kit's rule (1e-4) / the strict rule (1e-5), median effort int u^2 dt")
        for name, fr in result["b"]["frontiers"].items():
            ls = LOCK_SETS.get(name, {})
            lines.append(f"  DP frontier with the {name} locks (OGY on the 8 UPOs of period <= 2, r = "
                         f"{ls.get('radius', '?')}, R = {ls.get('R', '?'):g})")
            for r in fr["points"]:
                lines.append(f"    DP lam={r['lam']:<8g} captured {r['captured']:.2f}/{r['captured_strict']:.2f} "
                             f"time {r['capture_time']:>5.3g}/{r['capture_time_strict']:<5.3g} effort {r['effort']:.3g} "
                             f"steady u_rms {r['u_rms_steady']:.2g}")
        for r in result["b"]["policies"]:
            lines.append(f"  {r['policy']:<44} captured {r['captured']:.2f}/{r['captured_strict']:.2f} "
                         f"time {r['capture_time']:>5.3g}/{r['capture_time_strict']:<5.3g} effort {r['effort']:.3g} "
                         f"steady u_rms {r['u_rms_steady']:.2g}")
    if "e" in result:
        lines.append(f"(e) lower bound vs the DP policy's first entry, from the {result['e']['reference']} (mu = 0.05)")
        for r in result["e"]["rows"]:
            lines.append(f"  u_max={r['u_max']:<5} {r['domain']:<5} domain {r['boxes']:>4} boxes: bound {r['lb']:.3g}, "
                         f"DP entry {r['dp_entry']:.3g} periods, ratio {r['ratio']:.2f} ({r['seconds']:.0f} s)")
    if "e" in result and result["e"].get("adaptive"):
        lines.append("(e') adaptive subdivision (101 base boxes per axis, depth 5: the boxes on the bound's "
                     "near-optimal paths quartered each round), round by round")
        for r in result["e"]["adaptive"]:
            lines.append(f"  u_max={r['u_max']:<5} round {r['round']:>2}: {r['leaves']:>8} boxes (finest "
                         f"{r['finest']:.2g}), bound {r['lb']:.3g}, DP entry {r['dp_entry']:.3g} periods, "
                         f"ratio {r['ratio']:.2f} ({r['seconds']:.0f} s)")
        for u, v in result["e"]["adaptive_info"].items():
            lines.append(f"  u_max={u}: stopped: {v['stop']}; enclosure violations {v['violations']}")
    if "d" in result:
        lines.append("(d) DP recomputed at other mu (u_max = 0.1)")
        for r in result["d"]["rows"]:
            lines.append(f"  mu={r['mu']}: suppress solve {r['suppress_solve_s']:.1f} s, captured "
                         f"{r['suppress_captured']:.2f} in {r['suppress_capture_time']:.3g} periods, effort "
                         f"{r['suppress_effort']:.3g}; jump solve {r['jump_solve_s']:.1f} s, met "
                         f"{r['jump_met']:.2f}, switch {r['jump_switch']:.3g}")
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    main()
