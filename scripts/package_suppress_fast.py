"""Ship the DAgger run of ``suppress_fast`` (issue 18) as ``agents/pretrained/suppress_fast``.

    python scripts/package_suppress_fast.py [RUN_DIR] [--frontier runs/optimal/frontier.json]

``RUN_DIR`` (default ``runs/frontier_agents/suppress_fast``) is what
``scripts/train_frontier_agents.py --agents suppress_fast`` wrote (``model.zip``, ``config.json``,
``eval.json``). The deployed agent (the model's approach with the run's OGY locks,
[`agents.controllers.build_agent`][agents.controllers.build_agent]) is evaluated by [`agents.evaluate.evaluate`][agents.evaluate.evaluate] on the
kit's protocol (32 starts, 500 periods, seed 1000) and under the strict capture rule on the same
starts; its distance to the frontier is taken against the published frontier of part (b) of
``scripts/optimal_frontier.py`` (``--frontier``: its ``frontier.json``, both lock sets' sweeps together),
the staircase rule of ``train_frontier_agents.frontier_effort``. Nothing is written unless every
target of the issue is met (``--force`` writes anyway, for a look at the card).
"""

from __future__ import annotations

import argparse
import json
import math
import shutil
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "agents" / "pretrained"
NAME = "suppress_fast"


def frontier_points(path: Path) -> list[dict]:
    """The frontier of part (b) (``frontier.json``), every lock set's sweep together (the best
    DP point at each time is the lower envelope of them all), as
    ``train_frontier_agents.frontier_effort`` reads it."""
    b = json.loads(Path(path).read_text())["b"]
    return [{"locks": name, "effort_weight": p["lam"], "capture_time_strict_median": p["capture_time_strict"],
             "captured_strict": p["captured_strict"], "capture_time_median": p["capture_time"],
             "captured": p["captured"], "effort_median": p["effort"]}
            for name, fr in b["frontiers"].items() for p in fr["points"]]


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    ap.add_argument("run", nargs="?", default="runs/frontier_agents/suppress_fast",
                    help="the training run (model.zip, config.json)")
    ap.add_argument("--frontier", default="figures/optimal/frontier.json",
                    help="part (b)'s frontier.json (scripts/optimal_frontier.py)")
    ap.add_argument("--force", action="store_true", help="write the card even if a target is missed")
    args = ap.parse_args(argv)
    import torch

    torch.set_num_threads(1)
    sys.path.insert(0, str(ROOT / "scripts"))
    from package_pretrained import INTERVALS
    from train_frontier_agents import SUPPRESS_KW, frontier_effort, suppress_metrics
    from stable_baselines3 import PPO

    from agents.controllers import build_agent
    from agents.evaluate import evaluate, format_table
    from agents.pretrained import write_card
    from dwo_env import OscillatorParams

    run = Path(args.run)
    cfg = json.loads((run / "config.json").read_text())
    P = OscillatorParams(mu=SUPPRESS_KW["mu"])
    model = PPO.load(run / "model.zip", device="cpu")
    agent = build_agent(model, P, SUPPRESS_KW["u_max"], cfg["locks"])
    ekw = dict(SUPPRESS_KW)
    res = evaluate(agent, "suppress", env_kwargs=ekw, name=NAME, n=32, periods=500, seed=1000)
    ns = argparse.Namespace(eval_n=32, eval_periods_suppress=500, eval_seed=1000)
    m = suppress_metrics(agent, ekw, ns, NAME)
    pts = frontier_points(args.frontier)
    t = m["capture_time_strict_median"]
    stair, interp = frontier_effort(pts, t)
    stair_d, interp_d = frontier_effort(pts, m["capture_time_median"], "default")
    targets = {"captured_strict >= 0.95": m["captured_strict"] >= 0.95,
               "capture_time_strict_median <= 5": t <= 5,
               "force -> 0 after capture (max |u| over the last 100 periods <= 1e-4)": m["u_abs_steady_max"] <= 1e-4,
               "effort <= 1.25 x frontier effort at its strict time (staircase)": m["effort_median"] <= 1.25 * stair}
    for k, v in targets.items():
        print(f"{'MET   ' if v else 'MISSED'} {k}")
    print(f"agent: {m}\nfrontier effort at t = {t:g}: staircase {stair:.3g}, interpolated {interp:.3g}; "
          f"ratio {m['effort_median'] / stair:.3f} / {m['effort_median'] / interp:.3f}")
    if not all(targets.values()) and not args.force:
        print("not shipped: a target is missed")
        return 1
    ratio = m["effort_median"] / stair
    ratio_i = m["effort_median"] / interp
    teacher = cfg["teacher"]
    per_start = {k: [float(x) if math.isfinite(x) else None for x in np.asarray(v, dtype=float)]
                 for k, v in res.per_ic.items() if np.ndim(v) == 1 and len(v) == 32}
    frontier_rows = sorted(pts, key=lambda p: (p["locks"], -p["effort_weight"]))
    lines = [f"| {p['locks']} | {p['effort_weight']:g} | {p['captured_strict']:.2f} | {p['capture_time_strict_median']:g} | "
             f"{p['capture_time_median']:g} | {p['effort_median']:.3g} |" for p in frontier_rows]
    grid = cfg.get("phase_grid")
    n_params = sum(int(p.numel()) for p in model.policy.parameters())
    student = (f"PPO's MlpPolicy, actor {cfg['net_arch']} ({cfg.get('activation', 'tanh')})"
               + ("" if grid is None else
                  f" behind agents.features.PhaseGridFeatures(nodes={grid['nodes']}, features={grid['features']}): "
                  f"learned {grid['nodes']}x{grid['nodes']} feature grids over (x, v), one per control phase "
                  f"(tile coding with learned entries), read bilinearly, next to x, v, cos, sin")
               + f"; {n_params:,} parameters (critic included), the fit's learning rate "
               f"{cfg['dagger']['lr']:g} ({cfg['dagger'].get('lr_schedule', 'constant')}) in minibatches of "
               f"{cfg['dagger']['batch_size']}, {cfg['dagger']['epochs']} epochs per iteration.")
    history = (f"Imitation of the DP, no RL: DAgger (agents.imitation.dagger, {cfg['dagger']['iterations']} "
               f"iterations of {cfg['dagger']['n_envs']} envs x {cfg['dagger']['periods']:g} periods; the first "
               f"rolls out the teacher, the others the student; {cfg['dagger']['samples']:,} labelled states, "
               f"each with its point reflection) on the approach of agents.controllers.MinimumEffort(P, 0.1, "
               f"effort_weight={teacher['effort_weight']:g}, task='suppress', grid={teacher['grid']}) with OGY "
               f"locks on the 8 UPOs of period <= 2 at radius {cfg['locks'][0]['radius']:g} and LQR weight "
               f"R = {cfg['locks'][0]['R']:g} (fast locks: closed-loop multipliers <= 7e-4 per period, "
               f"against 0.41 for the tuned R = 1000). The learner acts outside the locks' neighbourhoods "
               f"only; inside them the locks act, and the force vanishes on the orbit. "
               f"The student: {student} "
               f"Agreement with the teacher on the student's own states, per iteration: "
               + ", ".join(f"{h['agreement']:.2f}" for h in cfg["dagger"]["history"]) + ".")
    meta = {"algo": "ppo", "kind": "ogy_lock", "task": "suppress", "name": NAME,
            "env_kwargs": {"task": "suppress", **SUPPRESS_KW}, "locks": cfg["locks"],
            "hyperparams": {"method": "dagger", "teacher": teacher, "net_arch": cfg["net_arch"],
                            "activation": cfg.get("activation", "tanh"), "phase_grid": grid,
                            "log_std_init": cfg["log_std_init"], "dagger": cfg["dagger"]},
            "n_timesteps": 0, "seed": cfg["seed"], "wall_s": float(sum(cfg["wall_s"].values())),
            "reproduce": f"python {cfg['command']} && python scripts/package_suppress_fast.py {run}",
            "source_run": str(run), "history": history,
            "evaluation": {"env_kwargs": ekw, "n": 32, "periods": 500, "seed": 1000,
                           "metrics": {k: (None if isinstance(v, float) and math.isnan(v) else v)
                                       for k, v in res.metrics.items()},
                           "per_start": per_start,
                           "intervals": INTERVALS},
            "frontier": {"evaluation": {"env_kwargs": ekw, "n": 32, "periods": 500, "seed": 1000},
                         "agent": m, "source": f"{args.frontier} (part b: the sweeps of both lock sets together)",
                         "rule": "strict capture (strobe repeat within 1e-5, |u| <= 1e-4 from then on); "
                                 "frontier effort at time t: the least median effort of a frontier point "
                                 "with strict median capture time <= t (staircase), and linear in t "
                                 "between frontier points (interpolated)",
                         "frontier_effort_at_agent_time": {"staircase": stair, "interpolated": interp},
                         "effort_over_frontier": {"staircase": ratio, "interpolated": ratio_i,
                                                  "default_rule_staircase": m["effort_median"] / stair_d},
                         "points": pts, "targets": targets}}
    table = format_table([res])
    OUT.mkdir(parents=True, exist_ok=True)
    shutil.copy(run / "model.zip", OUT / f"{NAME}.zip")
    card = [f"# Pretrained `{NAME}` agent (PPO approach by imitation of the DP + fast OGY locks, task `suppress`)", "",
            "* Task: `suppress` at mu = 0.24, u_max = 0.1: capture the chaotic oscillator on an unstable "
            "periodic orbit fast, at little effort, and leave it there with no force (non-invasive);",
            f"  env_kwargs = `{meta['env_kwargs']}`",
            f"* Method: imitation of the DP policy (DAgger on `MinimumEffort` at the price of time lam = "
            f"{teacher['effort_weight']:g}), no RL fine-tuning; `{meta['reproduce']}`",
            f"* Load: `pretrained.load(\"{NAME}\")` returns the model wrapped with its OGY locks "
            "(`agents.controllers.build_agent`)", "",
            "## Evaluation (unshaped task, 32 initial conditions, 500 forcing periods, seed 1000)", "",
            "```", table, "```", "",
            "## Distance to the frontier", "",
            f"Under the strict capture rule (strobe repeat within 1e-5, |u| <= 1e-4 from then on), on the "
            f"same 32 starts: captured {m['captured_strict']:.2f}, median capture time {t:g} periods "
            f"({m['capture_time_median']:g} under the kit's 1e-4 rule), median effort "
            f"{m['effort_median']:.3g}, max |u| over the last 100 periods {m['u_abs_steady_max']:.1e}. "
            f"The frontier (part b of `scripts/optimal_frontier.py`: `MinimumEffort` swept over lam, and "
            f"`MinimumTime`, with the agent's fast locks and with the tuned ones) spends {stair:.3g} at that time (the cheapest DP point "
            f"no slower): the agent spends **{ratio:.2f}x** (target <= 1.25), {ratio_i:.2f}x against the "
            f"frontier interpolated in time. The frontier:", "",
            "| locks | lam | captured (strict) | median time, strict | median time, 1e-4 | effort |",
            "|---|---|---|---|---|---|", *lines, "",
            "## How it was obtained", "", history, ""]
    (OUT / f"{NAME}.md").write_text("\n".join(card))
    write_card(NAME, meta, model, directory=OUT)
    print(table)
    print(f"wrote {OUT}/{NAME}.zip, .json, .md")
    return 0


if __name__ == "__main__":
    sys.exit(main())
