"""``dwo``: train, evaluate, figures, bench.

    dwo train --algo ppo --task suppress --seed 0 [--timesteps 4e6] [--env-kwargs mu:0.24 ...]
    dwo evaluate --task suppress --policy pretrained zero cancellation pyragas [--n 32] [--out DIR]
    dwo evaluate --task suppress --policy pretrained:suppress_dr pyragas --env-kwargs mu:0.35
    dwo figures [--out figures]
    dwo bench
"""

from __future__ import annotations

import argparse
import ast
import json
import sys
from pathlib import Path


def _kv(items) -> dict:
    out = {}
    for item in items or []:
        if ":" not in item:
            raise SystemExit(f"expected key:value, got {item!r}")
        k, v = item.split(":", 1)
        try:
            out[k] = ast.literal_eval(v)
        except (ValueError, SyntaxError):
            out[k] = v
    return out


def cmd_train(args):
    from .train import train

    env_kwargs = _kv(args.env_kwargs)
    if args.shaping:
        env_kwargs["shaping"] = True
    run = train(args.algo, args.task, args.seed, timesteps=int(float(args.timesteps)) if args.timesteps else None,
                env_kwargs=env_kwargs, hyperparams=_kv(args.params), out=args.out,
                tensorboard=args.tensorboard, progress_bar=not args.no_progress,
                command="dwo " + " ".join(sys.argv[1:]))
    print(f"run folder: {run}")
    if args.evaluate:
        from .evaluate import evaluate, evaluation_kwargs, format_table
        from .train import algo_class, load_hyperparams

        hp = load_hyperparams(args.algo, args.task)
        hp["env_kwargs"].update(env_kwargs)
        model = algo_class(args.algo).load(run / "model.zip", device="cpu")
        res = evaluate(model, args.task, env_kwargs=evaluation_kwargs(hp["env_kwargs"]), name=run.name)
        table = format_table([res])
        print(table)
        (run / "evaluation.txt").write_text(table + "\n")
        (run / "evaluation.json").write_text(json.dumps(res.row(), indent=2, default=float))


def _tuned_pyragas() -> tuple[float, float]:
    from . import pretrained

    try:
        g = pretrained.card("suppress").get("baselines", {}).get("pyragas", {})
    except ValueError:
        g = {}
    return g.get("K", 0.05), g.get("Kv", 0.1)


def build_policies(names, task, env_kwargs):
    """``[(label, policy, env_kwargs)]`` by name: pretrained, pretrained:NAME, zero, cancellation,
    pyragas, pump, pump-coast, feedback, run:DIR; a jump name with ``+coast`` appended is wrapped
    in :class:`~agents.controllers.CoastingHold`. ``pyragas`` uses the gains tuned for the shipped
    suppress agent's card (``agents.tuning``), falling back to K = 0.05, Kv = 0.1."""
    from dwo_env.env import make_settings

    from . import controllers as C
    from .evaluate import evaluation_kwargs

    st = make_settings(task=task, **env_kwargs)
    P, u_max = st.params, st.u_max
    out = []
    for name in names:
        if name.endswith("+coast"):
            if task != "jump":
                raise SystemExit(f"{name!r}: the coasting hold is for task jump")
            for label, pol, kw in build_policies([name[: -len("+coast")]], task, env_kwargs):
                st_kw = make_settings(task=task, **kw)
                out.append((f"{label} + coasting hold", C.CoastingHold(pol, st_kw.params, st_kw.u_max), kw))
            continue
        if name == "pretrained" or name.startswith("pretrained:"):
            from . import pretrained

            # a shipped agent (the task's, or a named one such as suppress_dr) on the unshaped
            # task at the requested point
            which = task if name == "pretrained" else name.split(":", 1)[1]
            label = f"pretrained {pretrained.card(which)['algo'].upper()}" if name == "pretrained" else which
            kw = evaluation_kwargs(pretrained.env_kwargs(which), **env_kwargs)
            out.append((f"agent ({label})", pretrained.load(which), kw))
        elif name.startswith("run:"):
            from .distributed import load_run

            model, run_kw, label = load_run(name[4:])
            # the run's observation layout (observe_params), evaluated at the requested point
            obs_kw = {k: v for k, v in run_kw.items() if k == "observe_params"}
            out.append((label, model, {**env_kwargs, **obs_kw}))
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
        elif name == "feedback":
            out.append(("linear feedback", C.LinearFeedback(P, u_max), env_kwargs))
        else:
            raise SystemExit(f"unknown policy {name!r}")
    return out


def cmd_evaluate(args):
    from .evaluate import evaluate, evaluation_kwargs, format_table

    env_kwargs = _kv(args.env_kwargs)
    if "pretrained" in args.policy and not env_kwargs:
        from . import pretrained

        env_kwargs = evaluation_kwargs(pretrained.env_kwargs(args.task))
    results = []
    for label, pol, kw in build_policies(args.policy, args.task, env_kwargs):
        results.append(evaluate(pol, args.task, env_kwargs=kw, name=label, n=args.n,
                                periods=args.periods, seed=args.seed))
    table = format_table(results)
    print(table)
    if args.out:
        out = Path(args.out)
        out.mkdir(parents=True, exist_ok=True)
        (out / "evaluation.txt").write_text(table + "\n")
        (out / "evaluation.json").write_text(json.dumps([r.row() for r in results], indent=2, default=float))
        from .plots import plot_comparison

        plot_comparison(results, out / "comparison.png")
        print(f"wrote {out}/evaluation.txt, evaluation.json, comparison.png")


def cmd_figures(args):
    # analysis.figures ships in the wheel: the figures are recomputed from scratch (fig5's sweep
    # takes minutes), nothing is read from a checkout
    from analysis.figures.__main__ import main as figures_main

    figures_main(["--out", args.out])
    print(f"figures written to {Path(args.out).resolve()}")


def _benchmarks_dir() -> Path | None:
    """benchmarks/ of a source checkout: the current directory's, else the one next to the
    installed package (an editable install); None from a wheel run outside a checkout."""
    for root in (Path.cwd() / "benchmarks", Path(__file__).resolve().parents[1] / "benchmarks"):
        if any(root.glob("bench_*.py")):
            return root
    return None


def cmd_bench(args):
    import runpy

    root = _benchmarks_dir()
    if root is None:
        raise SystemExit("dwo bench runs the scripts benchmarks/bench_*.py of a source checkout, which "
                         "the wheel does not ship: run `dwo bench` (or `python benchmarks/bench_env.py`) "
                         "from the root of a dwo-env checkout")
    for script in sorted(root.glob("bench_*.py")):
        print(f"== {script.name}")
        sys.argv = [str(script)]
        runpy.run_path(str(script), run_name="__main__")


def main(argv=None):
    ap = argparse.ArgumentParser(prog="dwo", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = ap.add_subparsers(dest="cmd", required=True)
    t = sub.add_parser("train", help="train an SB3 agent")
    t.add_argument("--algo", default="ppo", choices=("ppo", "sac", "td3"))
    t.add_argument("--task", default="suppress", choices=("suppress", "jump"))
    t.add_argument("--seed", type=int, default=0)
    t.add_argument("--timesteps", default=None)
    t.add_argument("--env-kwargs", nargs="*", default=[], help="key:value pairs (DoubleWell-v0 arguments)")
    t.add_argument("--params", nargs="*", default=[], help="key:value hyperparameter overrides")
    t.add_argument("--shaping", action="store_true", help="Melnikov potential-based shaping")
    t.add_argument("--tensorboard", action="store_true")
    t.add_argument("--no-progress", action="store_true")
    t.add_argument("--evaluate", action="store_true", help="evaluate the trained agent afterwards")
    t.add_argument("--out", default="runs")
    t.set_defaults(func=cmd_train)
    e = sub.add_parser("evaluate", help="evaluate policies (table with confidence intervals)")
    e.add_argument("--task", default="suppress", choices=("suppress", "jump"))
    e.add_argument("--policy", nargs="+", default=["pretrained", "zero"])
    e.add_argument("--env-kwargs", nargs="*", default=[])
    e.add_argument("--n", type=int, default=32)
    e.add_argument("--periods", type=float, default=500)
    e.add_argument("--seed", type=int, default=1000)
    e.add_argument("--out", default=None)
    e.set_defaults(func=cmd_evaluate)
    f = sub.add_parser("figures", help="regenerate the paper's figures")
    f.add_argument("--out", default="figures")
    f.set_defaults(func=cmd_figures)
    b = sub.add_parser("bench", help="run the benchmarks")
    b.set_defaults(func=cmd_bench)
    args = ap.parse_args(argv)
    args.func(args)


if __name__ == "__main__":
    main()
