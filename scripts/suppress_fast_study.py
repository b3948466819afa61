"""Why no learned ``suppress_fast`` is shipped (issue 18): is the frontier's approach policy
fragile, hard to learn, or replaceable by a simpler one?

    python scripts/suppress_fast_study.py [--parts robust learn simple] [--out runs/suppress_fast_study]

Task: suppress at mu = 0.24, u_max = 0.1, the fast OGY locks of ``suppress_fast`` (every UPO of
period <= 2, radius 0.02, R = 0.1; `scripts/train_frontier_agents.py`), evaluated on the kit's
protocol (32 starts, 500 periods, seed 1000) with the strict capture rule (the strobe repeats
within 1e-5 and |u| <= 1e-4 from then on), against the published frontier of part (b) of
``scripts/optimal_frontier.py`` (``figures/optimal/frontier.json``, staircase rule).

Three parts:

* ``robust``: the frontier's DP controller at ``--lam`` (MinimumEffort, 17 levels), with its
  approach action perturbed, outside the locks, by Gaussian noise (normalized units) or by a
  random flip to a neighbouring level with a given probability per control step. If the
  closed loop keeps its time and effort, a student need not copy the actions precisely.
* ``learn``: how well a network fits that policy. The teacher's approach states of
  ``--n-envs`` rollouts of 15 periods (the states the locks do not handle, with their point
  reflections), split 80/20; MLPs of the given widths fitted by cross-entropy over the 17
  levels (a classifier: it can output every level exactly, including 0), Adam with a cosine
  schedule. Reported on the held-out states: the share of exact levels, the mean action
  error, and the DP's one-step cost-to-go regret of the fitted level relative to the teacher's
  cost-to-go (`agents.imitation.dp_costs`).
* ``simple``: minimum-time DP controllers with three levels ``-a, 0, +a`` (policies of three
  classes, easier to fit), and their distance to the frontier.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "scripts"))


def _log(msg):
    print(msg, flush=True)


def _metrics(policy, args):
    from train_frontier_agents import SUPPRESS_KW, suppress_metrics

    ns = argparse.Namespace(eval_n=32, eval_periods_suppress=500, eval_seed=1000)
    m = suppress_metrics(policy, SUPPRESS_KW, ns, "study")
    return {k: m[k] for k in ("captured_strict", "capture_time_strict_median", "effort_median",
                              "u_abs_steady_max")}


def _ratio(m, pts):
    from train_frontier_agents import frontier_effort

    stair, _ = frontier_effort(pts, m["capture_time_strict_median"])
    return m["effort_median"] / stair if stair == stair else math.nan


def robust(teacher, locks, args, pts):
    """Part ``robust``: rows of (perturbation, metrics, effort / frontier)."""
    from agents.controllers import OGYLock

    dp = teacher.value[0].policy
    lv = np.sort(np.asarray(teacher.value[0].control.levels, dtype=np.float64))
    rows = []

    def noisy(sig, rng):
        def f(obs):
            a = np.asarray(dp(obs), dtype=np.float64)
            return np.clip(a + sig * rng.standard_normal(a.shape), -1, 1).astype(np.float32)
        return f

    def flip(p, rng):
        def f(obs):
            a = np.asarray(dp(obs), dtype=np.float64)[:, 0]
            j = np.argmin(np.abs(a[:, None] - lv[None]), 1)
            jj = np.clip(j + rng.choice([-1, 1], a.shape), 0, lv.size - 1)
            return np.where(rng.random(a.shape) < p, lv[jj], lv[j])[:, None].astype(np.float32)
        return f

    cases = [("none", teacher)]
    for s in args.noise:
        cases.append((f"noise sigma={s:g}", OGYLock(noisy(s, np.random.default_rng(0)), locks)))
    for p in args.flip:
        cases.append((f"flip p={p:g}", OGYLock(flip(p, np.random.default_rng(0)), locks)))
    for name, pol in cases:
        m = _metrics(pol, args)
        rows.append({"perturbation": name, **m, "effort_over_frontier": _ratio(m, pts)})
        _log(f"robust {rows[-1]}")
    return rows


def learn(teacher, locks, args):
    """Part ``learn``: rows of (width, held-out fit scores)."""
    import torch
    from torch import nn

    from agents.controllers import OGYLock
    from agents.imitation import collect, dp_costs, point_reflection

    vf = teacher.value[0]
    lv = np.sort(np.asarray(vf.control.levels, dtype=np.float64))
    lock = OGYLock(None, locks)

    class Zero:  # collect() needs a student; beta = 1 never uses it
        def predict(self, obs, deterministic=True):
            return np.zeros((len(obs), 1), np.float32), None

    kw = {"task": "suppress", "mu": 0.24, "u_max": 0.1}
    obs, a_t, _ = collect(teacher, Zero(), kw, beta=1.0, n_envs=args.n_envs, periods=15.0, seed=10000,
                          learner_states=lambda o: ~lock.lock_force(o)[1])
    mo = point_reflection(obs).astype(np.float32)
    a_m = np.asarray(vf.policy(mo), dtype=np.float64).ravel()
    X = np.concatenate([obs, mo]).astype(np.float32)
    A = np.concatenate([a_t, a_m])
    J = np.argmin(np.abs(A[:, None] - lv[None]), 1)
    rng = np.random.default_rng(0)
    perm = rng.permutation(len(X))
    tr, te = perm[: int(0.8 * len(X))], perm[int(0.8 * len(X)):]
    lvs, Q = dp_costs(vf)(X[te])
    best = Q.min(1)
    _log(f"learn: {len(X)} labelled states ({len(obs)} visited + mirrors), {np.mean(A != 0):.2f} with u != 0")
    rows = []
    for arch in args.widths:
        torch.manual_seed(0)
        layers, i = [], X.shape[1]
        for w in arch:
            layers += [nn.Linear(i, w), nn.ReLU()]
            i = w
        net = nn.Sequential(*layers, nn.Linear(i, lv.size))
        opt = torch.optim.Adam(net.parameters(), lr=1e-3)
        bs = 512
        steps = args.epochs * math.ceil(len(tr) / bs)
        sch = torch.optim.lr_scheduler.CosineAnnealingLR(opt, steps)
        Xt, Jt = torch.as_tensor(X), torch.as_tensor(J)
        t0 = time.perf_counter()
        from tqdm.auto import tqdm

        for _ in tqdm(range(args.epochs), desc=f"fit {'x'.join(map(str, arch))}", unit="epoch"):
            order = rng.permutation(tr)
            for k in range(0, len(order), bs):
                b = order[k:k + bs]
                loss = nn.functional.cross_entropy(net(Xt[b]), Jt[b])
                opt.zero_grad()
                loss.backward()
                opt.step()
                sch.step()
        with torch.no_grad():
            pte = net(Xt[te]).argmax(1).numpy()
            ptr = net(Xt[tr[:len(te)]]).argmax(1).numpy()
        # the fitted level's cost-to-go regret (levels ascending in both lv and dp_costs' order)
        reg = Q[np.arange(len(te)), pte] - best
        fin = np.isfinite(best) & np.isfinite(reg)
        rel = reg[fin] / np.maximum(best[fin], 1e-300)
        rows.append({"widths": list(arch), "params": int(sum(p.numel() for p in net.parameters())),
                     "train_exact": float(np.mean(ptr == J[tr[:len(te)]])),
                     "test_exact": float(np.mean(pte == J[te])),
                     "test_mean_abs_action_error": float(np.mean(np.abs(lv[pte] - lv[J[te]]))),
                     "test_regret_rel_median": float(np.median(rel)),
                     "test_regret_rel_mean": float(np.mean(rel)),
                     "test_mean_abs_teacher_action": float(np.mean(np.abs(lv[J[te]]))),
                     "fit_s": time.perf_counter() - t0})
        _log(f"learn {rows[-1]}")
    return rows


def simple(P, u_max, locks, args, pts):
    """Part ``simple``: rows of (amplitude, metrics, effort / frontier)."""
    from agents.controllers import MinimumTime

    rows = []
    for a in args.amplitudes:
        t0 = time.perf_counter()
        ctrl = MinimumTime(P, u_max, "suppress", grid=301, horizon_periods=30, locks=locks, levels=(-a, 0.0, a))
        solve = time.perf_counter() - t0
        m = _metrics(ctrl, args)
        rows.append({"amplitude": a, "u": a * u_max, **m, "effort_over_frontier": _ratio(m, pts), "solve_s": solve})
        _log(f"simple {rows[-1]}")
    return rows


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    ap.add_argument("--parts", nargs="+", default=["robust", "learn", "simple"],
                    choices=("robust", "learn", "simple"), help="which parts to run (module docstring)")
    ap.add_argument("--lam", type=float, default=1e-4, help="the teacher's price of time (MinimumEffort)")
    ap.add_argument("--noise", type=float, nargs="*", default=[0.002, 0.0075, 0.03], help="robust: noise sigmas")
    ap.add_argument("--flip", type=float, nargs="*", default=[0.02, 0.1], help="robust: flip probabilities")
    ap.add_argument("--n-envs", type=int, default=2048, help="learn: teacher rollouts")
    ap.add_argument("--epochs", type=int, default=30, help="learn: fit epochs")
    ap.add_argument("--widths", nargs="*", default=["64x64", "256x256", "512x512x512"],
                    help="learn: MLP widths")
    ap.add_argument("--amplitudes", type=float, nargs="*", default=[1.0, 0.5, 0.25, 0.125, 0.0625],
                    help="simple: three-level amplitudes a (normalized)")
    ap.add_argument("--frontier", default=str(ROOT / "figures" / "optimal" / "frontier.json"),
                    help="part (b)'s frontier.json (scripts/optimal_frontier.py)")
    ap.add_argument("--out", default="runs/suppress_fast_study", help="output folder (study.json)")
    args = ap.parse_args(argv)
    args.widths = [[int(w) for w in s.split("x")] for s in args.widths]
    import torch

    torch.set_num_threads(1)
    from package_suppress_fast import frontier_points
    from train_frontier_agents import FAST_LOCKS, SUPPRESS_KW

    from agents.controllers import MinimumEffort, upo_locks
    from dwo_env import OscillatorParams

    P = OscillatorParams(mu=SUPPRESS_KW["mu"])
    u_max = SUPPRESS_KW["u_max"]
    locks = upo_locks(P, u_max, max_period=2, radius=FAST_LOCKS["radius"], R=FAST_LOCKS["R"])
    pts = frontier_points(args.frontier)
    out = {"lam": args.lam, "locks": FAST_LOCKS, "command": " ".join(sys.argv)}
    teacher = None
    if {"robust", "learn"} & set(args.parts):
        teacher = MinimumEffort(P, u_max, args.lam, "suppress", grid=301, horizon_periods=60, locks=locks)
    if "robust" in args.parts:
        out["robust"] = robust(teacher, locks, args, pts)
    if "learn" in args.parts:
        out["learn"] = learn(teacher, locks, args)
    if "simple" in args.parts:
        out["simple"] = simple(P, u_max, locks, args, pts)
    d = Path(args.out)
    d.mkdir(parents=True, exist_ok=True)
    (d / "study.json").write_text(json.dumps(out, indent=1, default=float))
    for part in ("robust", "simple"):
        for r in out.get(part, []):
            key = r.get("perturbation", r.get("amplitude"))
            print(f"{part:7s} {key!s:18s} captured {r['captured_strict']:.2f}  strict median "
                  f"{r['capture_time_strict_median']:5.1f}  effort {r['effort_median']:.3g}  "
                  f"x frontier {r['effort_over_frontier']:.2f}")
    for r in out.get("learn", []):
        print(f"learn   {'x'.join(map(str, r['widths'])):12s} {r['params']:8d} params  exact level "
              f"{r['test_exact']:.3f} (train {r['train_exact']:.3f})  |da| {r['test_mean_abs_action_error']:.4f} "
              f"(|a| {r['test_mean_abs_teacher_action']:.4f})  rel. regret median {r['test_regret_rel_median']:.3g}")


if __name__ == "__main__":
    main()
