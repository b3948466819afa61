"""``dwo``: train, evaluate, reproduce, figures, bench.

    dwo train --algo ppo --task suppress --seed 0 [--timesteps 4e6] [--env-kwargs mu:0.24 ...]
    dwo train --task suppress --seeds 0-4 --timesteps 1e6       # one run folder per seed
    dwo train --resume runs/ppo_suppress_s0_...  [--timesteps 6e6]  # from its latest checkpoint
    dwo evaluate --task suppress --policy pretrained zero cancellation pyragas [--n 32] [--out DIR]
    dwo evaluate --task suppress --policy pretrained:suppress_dr pyragas --env-kwargs mu:0.35
    dwo evaluate --task suppress --policy run:runs/my_run        # your own run folder
    dwo evaluate --task suppress --policy "runs:runs/ppo_suppress_*/s*"   # across seeds: IQM
    dwo reproduce suppress                                       # retrain a shipped agent, check its card
    dwo aggregate runs/*/evaluation.npz                          # re-aggregate saved per-start arrays
    dwo figures [--out figures] [--only fig4 fig5 fig6 fig_maps fig_orbits]
    dwo bench
    dwo --version

Policies: pretrained (the task's shipped agent), pretrained:NAME (a shipped agent by name),
run:DIR (a run folder of dwo train), runs:GLOB (several run folders, aggregated across seeds
with the IQM, the mean and stratified-bootstrap 95% intervals), zero, cancellation, pyragas,
ogy (the tuned OGY of agents/hyperparams/ogy.yml), ogy-all (OGY locks on every UPO of period
<= 2), pump, pump-coast, feedback; NAME+coast wraps a jump policy in the coasting hold.
Every row of one evaluation is scored under one reward (the task's, or the reward weights of
--env-kwargs), stated in the table's header.
Evaluation seed: 1000 by default, here and in agents.evaluate.evaluate (the model cards' too).
"""

from __future__ import annotations

import argparse
import ast
import hashlib
import json
import math
import runpy
import sys
import time
from pathlib import Path

from .policy_names import POLICY_NAMES, UsageError, _tuned_pyragas, build_policies  # noqa: F401 (re-exported)


def _kv(items, option: str = "--env-kwargs") -> dict:
    out = {}
    for item in items or []:
        if ":" not in item:
            raise UsageError(f"{option} {item!r}: expected key:value (e.g. mu:0.24)")
        k, v = item.split(":", 1)
        try:
            out[k] = ast.literal_eval(v)
        except (ValueError, SyntaxError):
            out[k] = v
    return out


def _count(low: int = 0, what: str = "an integer"):
    """An argparse type: an integer count written as ``4000000``, ``4e6`` or ``1_000``, >= ``low``."""

    def parse(text: str) -> int:
        try:
            value = float(str(text).replace("_", ""))
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not a number: allowed {what} >= {low} "
                                             "(e.g. 1000000 or 1e6)") from None
        if not math.isfinite(value) or value != int(value) or value < low:
            raise argparse.ArgumentTypeError(f"{text!r}: allowed {what} >= {low}")
        return int(value)

    parse.__name__ = "count"  # argparse names the type in "invalid count value"
    return parse


def _int_at_least(low: int, high: int | None = None):
    """An argparse type: an integer in [low, high]."""

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            value = None
        if value is None or value < low or (high is not None and value > high):
            rng = f">= {low}" if high is None else f"{low} <= value <= {high}"
            raise argparse.ArgumentTypeError(f"{text!r}: allowed an integer {rng}")
        return value

    parse.__name__ = "integer"
    return parse


def _positive_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not (math.isfinite(value) and value > 0):
        raise argparse.ArgumentTypeError(f"{text!r}: allowed a finite number > 0")
    return value


_positive_float.__name__ = "number"

#: The smallest number of bootstrap samples (agents.stats.stratified_bootstrap).
MIN_BOOT = 100

#: Optional dependencies -> the extra that installs them (for the install hint of main).
EXTRAS = {"stable_baselines3": "agents", "torch": "agents", "yaml": "agents", "rich": "agents",
          "tensorboard": "agents", "dask": "dist", "distributed": "dist", "xarray": "dist",
          "zarr": "dist", "h5netcdf": "dist", "h5py": "dist", "rl_zoo3": "dev", "mkdocs": "docs"}


def _check_env_kwargs(task: str, env_kwargs: dict, option: str = "--env-kwargs") -> dict:
    """``env_kwargs`` validated against DoubleWell-v0's arguments (a bad key or value is a
    usage error naming the argument and its allowed range)."""
    from dwo_env.settings import make_settings  # lazy: keeps the CLI's start fast

    try:
        make_settings(**{**env_kwargs, "task": task})
    except (TypeError, ValueError) as exc:
        raise UsageError(f"{option}: {exc}") from None
    return env_kwargs


def _trained_algos() -> tuple[str, ...]:
    """The SB3 algorithms with a hyperparameter file (agents/hyperparams/{algo}.yml)."""
    root = Path(__file__).parent / "hyperparams"
    return tuple(a for a in ("ppo", "sac", "td3", "a2c", "ddpg") if (root / f"{a}.yml").exists())


def _shipped_agents() -> list[str]:
    from . import pretrained  # lazy: keeps the CLI's start fast

    try:
        return pretrained.available()
    except OSError:
        return []


def _check_horizon(ap, periods, transient, flag="--periods"):
    if transient < 0:
        ap.error(f"--transient {transient}: allowed an integer >= 0")
    if periods != int(periods):
        ap.error(f"{flag} {periods:g}: allowed a whole number of forcing periods (the evaluation's "
                 "closed-loop run covers whole periods)")
    if periods - transient < 50:
        ap.error(f"{flag} {periods:g} with --transient {transient}: the 0-1 test needs "
                 f"periods - transient >= 50 stroboscopic samples (e.g. --transient {max(0, int(periods) - 50)}"
                 f" or --periods {transient + 50})")


def scores_of(res) -> dict:
    """Per-start arrays of an EvalResult for aggregation across runs: every per-start metric
    (``per_ic``), ``regular`` (suppress: 1 where lambda1 < 0 and K < 0.1) and, for jump, ``met``
    (one value per run: the fraction of switch commands met)."""
    import numpy as np  # lazy: keeps the CLI's start fast

    out = {k: np.asarray(v, dtype=float) for k, v in res.per_ic.items()
           if np.ndim(v) == 1 and len(v) == res.n}
    if res.task == "suppress" and "lambda1" in res.per_ic:
        out["regular"] = ((res.per_ic["lambda1"] < 0) & (res.per_ic["K"] < 0.1)).astype(float)
    if "met" in res.metrics:
        out["met"] = np.array([res.metrics["met"]], dtype=float)
    return out


def _save_result(res, folder: Path, stem: str = "evaluation"):
    from .evaluate import format_table  # lazy: keeps the CLI's start fast
    from .stats import save_scores  # lazy: keeps the CLI's start fast

    table = format_table([res])
    (folder / f"{stem}.txt").write_text(table + "\n")
    (folder / f"{stem}.json").write_text(json.dumps(res.row(), indent=2, default=float))
    policies = [policy_id(folder)] if (folder / "config.yml").exists() else [res.name]
    save_scores(folder / f"{stem}.npz", {k: v[None, :] for k, v in scores_of(res).items()}, runs=[res.name],
                task=res.task, n=res.n, periods=res.periods, seed=res.seed, reward=res.reward,
                policies=policies)
    return table


def aggregate_results(results, label: str, out: Path | None = None, **meta) -> str:
    """The across-runs table (IQM and mean with stratified-bootstrap intervals) of EvalResults of
    the same task and starts; with ``out``, the per-run, per-start arrays go to
    ``out/scores.npz`` and the table to ``out/aggregate.txt``."""
    import numpy as np  # lazy: keeps the CLI's start fast

    from .stats import aggregate, format_aggregate, save_scores  # lazy: keeps the CLI's start fast

    per = [scores_of(r) for r in results]
    keys = [k for k in per[0] if all(k in p for p in per)]
    scores = {k: np.stack([p[k] for p in per]) for k in keys}
    order = ["return", "u_rms", "u_peak", "saturation", "in_target", "K", "lambda1", "regular", "met"]
    keys = [k for k in order if k in scores] + [k for k in scores if k not in order]
    text = format_aggregate(aggregate(scores), label, metrics=keys)
    if out is not None:
        out.mkdir(parents=True, exist_ok=True)
        save_scores(out / "scores.npz", scores, runs=[r.name for r in results], task=results[0].task,
                    n=results[0].n, periods=results[0].periods, **meta)
        (out / "aggregate.txt").write_text(text + "\n")
    return text


def cmd_train(args):
    from .evaluate import evaluate, evaluation_kwargs  # lazy: keeps the CLI's start fast
    from .train import algo_class, checked_log_std, parse_seeds, train  # lazy: keeps the CLI's start fast

    if args.final_eval:
        _check_horizon(args._parser, args.final_periods, args.transient, "--final-periods")
    if int(float(args.eval_freq)):
        _check_horizon(args._parser, args.eval_periods, args.transient, "--eval-periods")
    env_kwargs = _kv(args.env_kwargs)
    if not args.resume:
        _check_env_kwargs(args.task, env_kwargs)
    if args.init_model is not None:
        if args.resume:
            args._parser.error("--init-model and --resume exclude each other (a resumed run keeps its own start)")
        if not Path(args.init_model).is_file():
            args._parser.error(f"--init-model {args.init_model}: no such file (a model saved by SB3, e.g. a run's "
                               "best_model.zip)")
    params = _kv(args.params, "--params")
    if "init_log_std" in params and not args.resume:
        if args.init_model is None:
            args._parser.error("--params init_log_std: only with --init-model (a fresh model takes "
                               "policy_kwargs' log_std_init)")
        try:
            checked_log_std(params["init_log_std"])
        except ValueError as exc:
            args._parser.error(f"--params {exc}")
    if args.shaping:
        env_kwargs["shaping"] = True
    common = dict(timesteps=int(float(args.timesteps)) if args.timesteps else None,
                  tensorboard=args.tensorboard, progress_bar=not args.no_progress,
                  command="dwo " + " ".join(args._argv), eval_freq=int(float(args.eval_freq)),
                  eval_n=args.eval_n, eval_periods=args.eval_periods, eval_transient=args.transient,
                  checkpoint_freq=int(float(args.checkpoint_freq)))
    if args.resume:
        runs = [train(resume=args.resume, **common)]
        group = None
    else:
        try:
            seeds = parse_seeds(args.seeds) if args.seeds is not None else [args.seed]
        except ValueError as exc:
            args._parser.error(str(exc).replace("seeds=", "--seeds "))
        base = dict(common, algo=args.algo, task=args.task, env_kwargs=env_kwargs,
                    hyperparams=params, init_model=args.init_model)
        if args.seeds is None:
            group = None
            configs = [dict(base, seed=args.seed, out=args.out)]
        else:
            group = Path(args.out) / f"{args.algo}_{args.task}_seeds_{time.strftime('%Y%m%d-%H%M%S')}"
            configs = [dict(base, seed=s, out=str(group), name=f"s{s}") for s in seeds]
        if args.dask:
            from .distributed import train_many  # lazy: keeps the CLI's start fast

            runs = train_many([dict(c, progress_bar=False) for c in configs], client=args.dask)
        else:
            runs = [train(**c) for c in configs]
    results = []
    for run in runs:
        print(f"run folder: {run}")
        if not args.final_eval:
            continue
        import yaml  # lazy: keeps the CLI's start fast

        cfg = yaml.safe_load((Path(run) / "config.yml").read_text())
        ekw = {k: v for k, v in evaluation_kwargs(cfg["env_kwargs"]).items() if k != "task"}
        model = algo_class(cfg["algo"]).load(Path(run) / "model.zip", device="cpu")
        res = evaluate(model, cfg["task"], env_kwargs=ekw, name=Path(run).name, n=args.final_n,
                       periods=args.final_periods, transient=args.transient, seed=args.eval_seed)
        print(f"final evaluation ({args.final_n} starts, {args.final_periods:g} periods, seed {args.eval_seed}):")
        print(_save_result(res, Path(run)))
        results.append(res)
    if group is not None and len(results) > 1:
        print(aggregate_results(results, f"across {len(results)} seeds (IQM and mean, stratified "
                                         "bootstrap 95% CI):", group,
                                policies=[policy_id(r) for r in runs]))
        print(f"wrote {group}/aggregate.txt, scores.npz")
    return 0


def _expand_runs(pattern: str) -> list[Path]:
    import glob  # lazy: keeps the CLI's start fast

    runs = sorted(Path(p) for p in glob.glob(pattern) if (Path(p) / "config.yml").exists())
    if not runs:
        raise UsageError(f"runs:{pattern}: no run folders (with config.yml) match")
    return runs


def task_point(task: str) -> dict:
    """The default env arguments of ``dwo evaluate --task TASK``: the physical point and task
    settings of the task's shipped agent's card evaluation (suppress: mu = 0.24, u_max = 0.1;
    jump: mu = 0.05, u_max = 0.1, command_periods = 10), without its reward weights, its
    observation layout or its episode length; the same whichever policies are listed."""
    from . import pretrained  # lazy: keeps the CLI's start fast
    from .evaluate import REWARD_KEYS, evaluation_kwargs  # lazy: keeps the CLI's start fast

    try:
        kw = evaluation_kwargs(pretrained.card(task)["evaluation"]["env_kwargs"])
    except (ValueError, KeyError, OSError):
        return {}
    return {k: v for k, v in kw.items() if k not in REWARD_KEYS and k not in ("observe_params", "max_periods")}


def _unique(labels) -> list[str]:
    out, seen = [], {}
    for label in labels:
        seen[label] = seen.get(label, 0) + 1
        out.append(label if seen[label] == 1 else f"{label} ({seen[label]})")
    return out


def cmd_evaluate(args):
    from .evaluate import REWARD_KEYS, evaluate, format_table  # lazy: keeps the CLI's start fast

    _check_horizon(args._parser, args.periods, args.transient)
    given = _check_env_kwargs(args.task, _kv(args.env_kwargs))
    # one evaluation: the task's point (the same whichever policies are listed) with the given
    # arguments on top, and one reward for every row (the task's, or the given weights)
    physical = {k: v for k, v in given.items() if k not in REWARD_KEYS}
    point = {**task_point(args.task), **physical}  # run:DIR rows: their training point + physical
    reward = {k: v for k, v in given.items() if k in REWARD_KEYS}
    ev = dict(n=args.n, periods=args.periods, transient=args.transient, seed=args.seed)
    entries, groups, ids = [], [], []
    for spec in args.policy:
        if spec.startswith("runs:"):
            dirs = _expand_runs(spec[5:])
            group = build_policies([f"run:{r}" for r in dirs], args.task, point, physical)
            groups.append((spec, len(entries), len(group)))
            entries += group
            ids += [policy_id(r) for r in dirs]
        else:
            got = build_policies([spec], args.task, point, physical)
            entries += got
            ids += ([policy_id(spec[4:])] if spec.startswith("run:") else [None]) * len(got)
    labels = _unique(label for label, _, _ in entries)
    ids = [label if i is None else i for label, i in zip(labels, ids)]
    results = []
    for i, (label, (_, pol, kw)) in enumerate(zip(labels, entries)):
        kw = {**{k: v for k, v in kw.items() if k not in REWARD_KEYS}, **reward}
        if not args.no_progress:
            print(f"[{i + 1}/{len(entries)}] {label}", file=sys.stderr, flush=True)
        results.append(evaluate(pol, args.task, env_kwargs=kw, name=label, progress=not args.no_progress, **ev))
    table = format_table(results, point=point)
    print(table)
    out = Path(args.out) if args.out else None
    aggregates = []
    for k, (spec, start, size) in enumerate(groups):
        group = results[start:start + size]
        mixed = list(dict.fromkeys(ids[start:start + size]))
        if len(mixed) > 1:
            print(f"WARNING: {spec} matches runs of {len(mixed)} different configurations ({'; '.join(mixed)}): "
                  "the table across them pools different policies as seeds", file=sys.stderr)
        text = aggregate_results(group, f"{spec}: {len(group)} runs x {args.n} starts (IQM and mean, "
                                        "stratified bootstrap 95% CI)",
                                 out / f"runs{k}" if out else None, pattern=spec, seed=args.seed,
                                 policies=ids[start:start + size], reward=group[0].reward)
        print("\n" + text)
        aggregates.append(text)
    if out:
        import numpy as np  # lazy: keeps the CLI's start fast

        from .stats import save_scores  # lazy: keeps the CLI's start fast

        out.mkdir(parents=True, exist_ok=True)
        (out / "evaluation.txt").write_text("\n\n".join([table] + aggregates) + "\n")
        doc = {"task": args.task, "reward": results[0].reward, "env_kwargs": point, **ev,
               "command": "dwo " + " ".join(args._argv), "rows": [r.row() for r in results]}
        (out / "evaluation.json").write_text(json.dumps(doc, indent=2, default=float))
        save_scores(out / "per_start.npz", {f"{r.name}/{k}": np.asarray(v)
                                            for r in results for k, v in scores_of(r).items()},
                    runs=[r.name for r in results], task=args.task, reward=results[0].reward,
                    policies=ids, **ev)
        from .plots import plot_comparison  # lazy: keeps the CLI's start fast

        plot_comparison(results, out / "comparison.png")
        print(f"wrote {out}/evaluation.txt, evaluation.json, per_start.npz, comparison.png"
              + (", runs*/scores.npz" if groups else ""))
    return 0


def compare_to_card(card_metrics: dict, new_metrics: dict) -> tuple[list, bool]:
    """Rows ``(metric, card, new, verdict)`` and whether every checked metric is inside the
    card's 95% interval (``verdict``: "ok", "OUTSIDE", or "-" where the card gives no interval)."""
    from .stats import format_estimate  # lazy: keeps the CLI's start fast

    rows, ok = [], True
    for key, val in card_metrics.items():
        if key.endswith(("_lo", "_hi")) or not isinstance(val, (int, float)) or key not in new_metrics:
            continue
        lo, hi = card_metrics.get(key + "_lo", math.nan), card_metrics.get(key + "_hi", math.nan)
        new = new_metrics[key]
        nlo, nhi = new_metrics.get(key + "_lo", math.nan), new_metrics.get(key + "_hi", math.nan)
        if lo is not None and hi is not None and math.isfinite(lo) and math.isfinite(hi):
            tol = 1e-9 * max(1.0, abs(lo), abs(hi))
            inside = math.isfinite(new) and lo - tol <= new <= hi + tol
            ok &= inside
            verdict = "ok" if inside else "OUTSIDE"
        else:
            verdict = "-"
        rows.append((key, format_estimate(val, lo if lo is not None else math.nan, hi if hi is not None else math.nan),
                     format_estimate(new, nlo, nhi), verdict))
    return rows, ok


def _warm_start(card: dict, name: str):
    """The card's warm-start model (``hyperparams.init_model``, a path from the repository root),
    checked against the card's ``init_model_sha256``; None when the card has no warm start. A
    file that is missing or is not the one the agent was trained from is an error (exit 2) that
    says how to get the original."""
    init = card["hyperparams"].get("init_model")
    if init is None:
        return None
    path = Path(__file__).resolve().parents[1] / init
    want = card.get("init_model_sha256")
    got = hashlib.sha256(path.read_bytes()).hexdigest() if path.exists() else None
    if got is None or (want is not None and got != want):
        what = "is missing" if got is None else f"has sha256 {got[:16]}..., not the card's {want[:16]}..."
        raise UsageError(f"{name} was warm-started from {init}, which {what}: restore that file "
                         f"from the repository's history (git log -- {init}; the card records "
                         f"sha256 {want}) to reproduce it")
    return path


def _recorded_training(rec: dict) -> tuple[int, dict]:
    """``(budget, periodic-evaluation kwargs)`` of a recorded run (a card or its
    ``warm_start_run``): the budget its config gave (``hyperparams.n_timesteps``; a linear
    learning-rate schedule runs over it, so it, not the steps SB3 ended at, retrains the same
    model) and, for a ``best_model.zip``, the evaluation that chose it (``selection``)."""
    budget = int(float(rec["hyperparams"].get("n_timesteps", rec["n_timesteps"])))
    sel = rec.get("selection")
    eval_kw = {k: sel[k] for k in ("eval_freq", "eval_n", "eval_periods", "eval_transient")} if sel else {}
    return budget, eval_kw


def _retrain_warm_start(ws: dict, args):
    """Retrain the run a fine-tuned card started from (its ``warm_start_run``: seed,
    hyperparameters, budget and periodic evaluation; ``--steps`` shortens it too) and return
    ``(model file, steps == its budget)``. Says whether the rebuilt weights are bitwise the
    recorded ones ([`parameters_sha256`][agents.train.parameters_sha256])."""
    from .train import algo_class, parameters_sha256, train  # lazy: keeps the CLI's start fast

    budget, eval_kw = _recorded_training(ws)
    steps = int(float(args.steps)) if args.steps else budget
    print(f"retraining the run {args.name} was warm-started from ({ws['source_run']}): {ws['algo'].upper()} "
          f"task {ws['task']}, seed {ws['seed']}, {steps:,} steps (card: {budget:,}; it took "
          f"{ws.get('wall_s', float('nan')):.0f} s), then fine-tuning from its {ws['model']}")
    config = dict(ws["hyperparams"], env_kwargs=dict(ws["env_kwargs"]))
    run = Path(train(ws["algo"], ws["task"], int(ws["seed"]), config=config, timesteps=steps, out=args.out,
                     name=f"reproduce_{args.name}_warm_start_{time.strftime('%Y%m%d-%H%M%S')}",
                     progress_bar=not args.no_progress, command="dwo " + " ".join(args._argv), **eval_kw))
    path = run / ws["model"]
    if not path.exists():
        print(f"NOTE: the warm start was that run's {ws['model']}; this run has none (no evaluation ran), so "
              "its final model.zip is the start")
        path = run / "model.zip"
    got = parameters_sha256(algo_class(ws["algo"]).load(path, device="cpu"))
    if got == ws.get("parameters_sha256"):
        print(f"warm start rebuilt bitwise: its weights' sha256 is the card's ({got[:16]}...)")
    else:
        print(f"NOTE: the rebuilt warm start's weights differ from the card's (sha256 {got[:16]}... against "
              f"{str(ws.get('parameters_sha256'))[:16]}...): the fine-tuning starts elsewhere")
    return path, steps == budget


def cmd_reproduce(args):
    from . import pretrained  # lazy: keeps the CLI's start fast
    from .evaluate import evaluate  # lazy: keeps the CLI's start fast
    from .train import algo_class, train  # lazy: keeps the CLI's start fast

    if args.name not in pretrained.available():
        args._parser.error(f"no shipped agent {args.name!r}; available: {', '.join(pretrained.available())}")
    card = pretrained.card(args.name)
    if "reproduce" in card:  # not trained by `dwo train` (e.g. imitation of the DP controllers)
        print(f"{args.name} was not trained by `dwo train`; it is reproduced by:\n  {card['reproduce']}")
        return 2
    # the card's budget and, for a card shipped from best_model.zip, the periodic evaluation that chose it
    budget, eval_kw = _recorded_training(card)
    steps = int(float(args.steps)) if args.steps else budget
    ev = card["evaluation"]
    n, periods = args.n or ev["n"], args.periods or ev["periods"]
    _check_horizon(args._parser, periods, args.transient)
    sel = card.get("selection")
    model_file = sel["model"] if sel else "model.zip"
    same_config = True
    if args.run:
        import yaml  # lazy: keeps the CLI's start fast

        run = Path(args.run)
        if not (run / "config.yml").exists():
            args._parser.error(f"--run {args.run}: not a run folder (no config.yml)")
        cfg = yaml.safe_load((run / "config.yml").read_text())
        info = json.loads((run / "args.json").read_text())
        steps = int(float(cfg.get("n_timesteps", info["n_timesteps"])))
        hp = {k: v for k, v in cfg.items() if k not in ("algo", "task", "env_kwargs", "n_timesteps")}
        # a fine-tuned card's init_model names its warm-start run, not the path the run was given
        skip = ("n_timesteps", "init_model") if "warm_start_run" in card else ("n_timesteps",)
        hp = {k: v for k, v in hp.items() if k not in skip}
        card_hp = {k: v for k, v in card["hyperparams"].items() if k not in skip}
        same_config = (cfg["algo"] == card["algo"] and cfg["task"] == card["task"] and info["seed"] == card["seed"]
                       and hp == card_hp and cfg["env_kwargs"] == card["env_kwargs"]
                       and info.get("eval", {}) == eval_kw)
        if not same_config:
            print(f"NOTE: {run} was not trained with the card's algo, seed, hyperparameters, env_kwargs "
                  "and periodic evaluation")
    exact = same_config and steps == budget and n == ev["n"] and periods == ev["periods"]
    if not args.run:
        hp = dict(card["hyperparams"], env_kwargs=dict(card["env_kwargs"]))
        if "warm_start_run" in card:  # fine-tuned from another run's model: retrain that run first
            init_model, ws_exact = _retrain_warm_start(card["warm_start_run"], args)
            exact = exact and ws_exact
        else:
            init_model = _warm_start(card, args.name)
        hp.pop("init_model", None)
        print(f"retraining {args.name}: {card['algo'].upper()} task {card['task']}, seed {card['seed']}, "
              f"{steps:,} steps (card: {budget:,}; the card's run took "
              f"{card.get('wall_s', float('nan')):.0f} s)")
        run = train(card["algo"], card["task"], int(card["seed"]), config=hp, timesteps=steps, out=args.out,
                    name=f"reproduce_{args.name}_{time.strftime('%Y%m%d-%H%M%S')}",
                    progress_bar=not args.no_progress, command="dwo " + " ".join(args._argv),
                    init_model=init_model, **eval_kw)
    if sel and not (Path(run) / model_file).exists():
        print(f"NOTE: the card's model is the run's {model_file} (the best of evaluations every "
              f"{sel['eval_freq']:,} steps); this run has none, so its final model.zip is checked")
        exact, model_file = False, "model.zip"
    model = algo_class(card["algo"]).load(Path(run) / model_file, device="cpu")
    res = evaluate(model, card["task"], env_kwargs=ev["env_kwargs"], name=f"reproduced {args.name}",
                   n=n, periods=periods, transient=args.transient, seed=ev["seed"])
    _save_result(res, run, "reproduce")
    rows, ok = compare_to_card(ev["metrics"], res.metrics)
    head = ("metric", "card [95% CI]", "reproduced [95% CI]", "inside card CI")
    w = [max(len(str(r[i])) for r in [head] + rows) for i in range(4)]
    print(f"run folder: {run}")
    print(f"evaluation: {n} starts, {periods:g} periods, seed {ev['seed']}, env_kwargs {ev['env_kwargs']}")
    for r in [head, tuple("-" * k for k in w)] + rows:
        print("  ".join(str(c).ljust(k) for c, k in zip(r, w)))
    if not exact:
        print("NOTE: the training or the evaluation differs from the card's (steps "
              f"{steps:,} vs {budget:,}, n {n} vs {ev['n']}, periods {periods:g} vs "
              f"{ev['periods']:g}): the card's intervals do not apply; this is a quick check, not a "
              "reproduction (exit status 0 either way)")
        return 0
    print("reproduced: every checked metric is inside the card's interval" if ok else
          "NOT reproduced: some metrics fall outside the card's intervals")
    return 0 if ok else 1


def policy_id(run) -> str:
    """What makes the runs of one policy: a run folder's algorithm, task and configuration
    (``config.yml`` without ``n_timesteps``; the seed lives in ``args.json``), as
    ``"ppo suppress config 1a2b3c4d"``. Runs of one ``dwo train --seeds`` share it."""
    import yaml  # lazy: keeps the CLI's start fast

    cfg = yaml.safe_load((Path(run) / "config.yml").read_text()) or {}
    cfg.pop("n_timesteps", None)
    digest = hashlib.sha1(json.dumps(cfg, sort_keys=True, default=str).encode()).hexdigest()[:8]
    return f"{cfg.get('algo')} {cfg.get('task')} config {digest}"


def load_runs_scores(paths) -> tuple[dict, list, list]:
    """``({metric: (runs, strata)}, run names, run policies)`` joined from saved per-start
    files: a run's ``evaluation.npz`` (dwo train), ``scores.npz`` (dwo train --seeds, dwo
    evaluate runs:GLOB) or ``per_start.npz`` (dwo evaluate: one run per policy label). Metrics
    missing from a file are dropped. A run's policy is the ``policies`` the file saved (the run
    folder's [`policy_id`][agents.cli.policy_id], or a controller's label), else for a dwo evaluate table its row
    label, else for a run's ``evaluation.npz`` its folder's configuration, else the file itself.

    Raises
    ------
    UsageError
        A file is missing or not a saved per-start file, or no metric is shared by every run.
    """
    import numpy as np  # lazy: keeps the CLI's start fast

    from .stats import load_scores  # lazy: keeps the CLI's start fast

    rows, names, policies = {}, [], []
    for path in paths:
        path = Path(path)
        if not path.is_file():
            raise UsageError(f"{str(path)!r}: no such file (expected an .npz written by dwo train or "
                             "dwo evaluate: evaluation.npz, scores.npz, per_start.npz)")
        try:
            sc, runs, meta = load_scores(path)
        except (OSError, ValueError, KeyError) as exc:
            raise UsageError(f"{str(path)!r}: not a per-start file of dwo train / dwo evaluate "
                             f"({type(exc).__name__}: {exc})") from None
        saved = meta.get("policies")
        if isinstance(saved, list) and len(saved) == len(runs):
            ids = [str(x) for x in saved]
        elif any("/" in k for k in sc):
            ids = list(runs)  # a dwo evaluate table: one policy per row
        elif path.name == "evaluation.npz" and (path.parent / "config.yml").exists():
            ids = [policy_id(path.parent)] * len(runs)
        else:
            ids = [f"the runs of {path}"] * len(runs)
        policies += ids
        if any("/" in k for k in sc):  # per_start.npz: "label/metric" -> (n,)
            for r in runs:
                names.append(r)
                for k, v in sc.items():
                    label, metric = k.rsplit("/", 1)
                    if label == r:
                        rows.setdefault(metric, []).append(np.atleast_1d(v))
        else:  # metric -> (runs, n)
            names += runs
            for k, v in sc.items():
                rows.setdefault(k, []).extend(list(np.atleast_2d(v)))
    shapes = {k: {np.shape(x) for x in v} for k, v in rows.items()}
    scores = {k: np.stack(v) for k, v in rows.items() if len(v) == len(names) and len(shapes[k]) == 1}
    if not scores:
        raise UsageError("no metric is present, with the same starts, in every run of "
                         f"{[str(p) for p in paths]}")
    return scores, names, policies


def cmd_aggregate(args):
    from .stats import aggregate, format_aggregate, save_scores  # lazy: keeps the CLI's start fast

    scores, names, policies = load_runs_scores(args.files)
    distinct = list(dict.fromkeys(policies))
    if len(distinct) > 1:
        groups = {p: [n for n, q in zip(names, policies) if q == p] for p in distinct}
        which = "; ".join(p if g == [p] else f"{p}: {', '.join(g)}" for p, g in groups.items())
        msg = (f"the {len(names)} runs belong to {len(distinct)} different policies ({which}); the IQM "
               "and its stratified-bootstrap interval treat the runs as training seeds of one policy")
        if not args.mixed:
            raise UsageError(msg + ": aggregate each policy's runs apart, or pass --mixed to pool them anyway")
        print(f"WARNING: {msg} (--mixed: the table mixes policies)", file=sys.stderr)
    order = ["return", "u_rms", "u_peak", "saturation", "in_target", "K", "lambda1", "regular", "met"]
    keys = [k for k in order if k in scores] + [k for k in scores if k not in order]
    strata = {scores[k].shape[1] for k in keys if scores[k].shape[1] > 1}
    text = format_aggregate(aggregate(scores, n_boot=args.n_boot, seed=args.seed),
                            f"{len(names)} runs x {', '.join(map(str, sorted(strata))) or 1} starts "
                            "(IQM and mean, stratified bootstrap 95% CI): " + ", ".join(names), metrics=keys)
    print(text)
    if args.out:
        save_scores(args.out, scores, runs=names, combined_from=[str(f) for f in args.files],
                    policies=policies)
        print(f"wrote {args.out}")
    return 0


def cmd_figures(args):
    # analysis.figures ships in the wheel: the figures are recomputed from scratch (fig5's sweep
    # and the chaos maps take minutes), nothing is read from a checkout
    from analysis.figures.__main__ import main as figures_main  # lazy: keeps the CLI's start fast

    figures_main(["--out", args.out, "--only", *args.only] + (["--quick"] if args.quick else []))
    print(f"figures written to {Path(args.out).resolve()}")


def _benchmarks_dir() -> Path | None:
    """benchmarks/ of a source checkout: the current directory's, else the one next to the
    installed package (an editable install); None from a wheel run outside a checkout."""
    for root in (Path.cwd() / "benchmarks", Path(__file__).resolve().parents[1] / "benchmarks"):
        if any(root.glob("bench_*.py")):
            return root
    return None


def cmd_bench(args):
    root = _benchmarks_dir()
    if root is None:
        raise SystemExit("dwo bench runs the scripts benchmarks/bench_*.py of a source checkout, which "
                         "the wheel does not ship: run `dwo bench` (or `python benchmarks/bench_env.py`) "
                         "from the root of a dwo-env checkout")
    for script in sorted(root.glob("bench_*.py")):
        print(f"== {script.name}")
        sys.argv = [str(script)]
        runpy.run_path(str(script), run_name="__main__")


class _Formatter(argparse.ArgumentDefaultsHelpFormatter, argparse.RawDescriptionHelpFormatter):
    """Shows the defaults and keeps the description's layout."""


def _missing_extra(exc: ModuleNotFoundError) -> str | None:
    """The install hint for a missing optional dependency, None for any other missing module."""
    top = (exc.name or "").split(".")[0]
    extra = EXTRAS.get(top)
    if extra is None:
        return None
    return (f"this command needs {top!r}, which comes with the {extra!r} extra: "
            f"pip install 'dwo-env[{extra}]' (from a checkout: pip install -e '.[{extra}]')")


def build_parser() -> tuple[argparse.ArgumentParser, dict]:
    """The ``dwo`` parser and its subcommand parsers by name."""
    from dwo_env import __version__  # lazy: keeps the CLI's start fast

    from analysis.figures.__main__ import FIGURES  # lazy: keeps the CLI's start fast

    from .evaluate import EVAL_SEED  # lazy: keeps the CLI's start fast

    agents = _shipped_agents()
    shipped = ("Shipped agents (pretrained:NAME): " + ", ".join(agents) + ".") if agents else ""
    ap = argparse.ArgumentParser(prog="dwo", description=__doc__ + ("\n" + shipped if shipped else ""),
                                 formatter_class=_Formatter)
    ap.add_argument("--version", action="version", version=f"dwo-env {__version__}")
    sub = ap.add_subparsers(dest="cmd", required=True)
    t = sub.add_parser("train", help="train an SB3 agent (or one per seed)", formatter_class=_Formatter,
                       description="Train with agents/hyperparams/{algo}.yml; periodic evaluation keeps "
                                   "best_model.zip,\ncheckpoints allow --resume, a final evaluation is printed.")
    t.add_argument("--algo", default="ppo", choices=_trained_algos(),
                   help="SB3 algorithm (those with a file agents/hyperparams/{algo}.yml)")
    t.add_argument("--task", default="suppress", choices=("suppress", "jump"), help="control task")
    t.add_argument("--seed", type=int, default=0, help="training seed (SB3 and the envs)")
    t.add_argument("--seeds", default=None, help="several seeds, e.g. 0-4 or 0,2,5: one run folder each "
                   "under OUT/{algo}_{task}_seeds_{time}/s{seed}, then the table across seeds")
    t.add_argument("--dask", default=None, metavar="ADDR", help="train the seeds on this Dask scheduler "
                   "(agents.distributed.train_many); default: one after the other here")
    t.add_argument("--timesteps", type=_count(1, "a step count"), default=None,
                   help="total steps, e.g. 1e6; None: the config's n_timesteps")
    t.add_argument("--env-kwargs", nargs="*", default=[], help="key:value pairs (DoubleWell-v0 arguments)")
    t.add_argument("--params", nargs="*", default=[], help="key:value hyperparameter overrides")
    t.add_argument("--shaping", action="store_true", help="Melnikov potential-based shaping")
    t.add_argument("--tensorboard", action="store_true", help="TensorBoard logs in RUN/tb")
    t.add_argument("--no-progress", action="store_true", help="no progress bar")
    t.add_argument("--eval-freq", type=_count(0, "a step count"), default="500000",
                   help="steps between evaluations (best_model.zip); 0: none")
    t.add_argument("--eval-n", type=_int_at_least(1), default=8, help="starts of the periodic evaluation")
    t.add_argument("--eval-periods", type=_positive_float, default=200, help="periods of the periodic evaluation")
    t.add_argument("--checkpoint-freq", type=_count(0, "a step count"), default="500000",
                   help="steps between checkpoints; 0: none")
    t.add_argument("--init-model", default=None, metavar="ZIP", help="warm start: begin from this saved "
                   "model's weights and optimizer state (e.g. a run's best_model.zip; fine-tuning with other "
                   "--params); recorded in config.yml, and a card shipped from the run records the run it came "
                   "from (dwo reproduce retrains both)")
    t.add_argument("--resume", default=None, metavar="RUN", help="continue RUN from its latest checkpoint "
                   "(its config and seed) to --timesteps in total")
    t.add_argument("--final-eval", action=argparse.BooleanOptionalAction, default=True,
                   help="evaluate the final model (evaluation.txt/.json/.npz in the run folder)")
    t.add_argument("--final-n", type=_int_at_least(1), default=32, help="starts of the final evaluation")
    t.add_argument("--final-periods", type=_positive_float, default=500, help="periods of the final evaluation")
    t.add_argument("--transient", type=int, default=100, help="periods excluded from lambda1 and the 0-1 test")
    t.add_argument("--eval-seed", type=int, default=EVAL_SEED, help="seed of the final evaluation's starts")
    t.add_argument("--out", default="runs", help="folder for the run folders")
    t.set_defaults(func=cmd_train)
    e = sub.add_parser("evaluate", help="evaluate policies (table with confidence intervals)",
                       formatter_class=_Formatter,
                       description="Policies: " + ", ".join(POLICY_NAMES) + ".\nrun:DIR evaluates a run "
                       "folder of dwo train; runs:GLOB (quote it) evaluates every matching\nrun folder and "
                       "adds the table across them (IQM, mean, stratified-bootstrap 95% CI).\n"
                       + (shipped + "\n" if shipped else "")
                       + "Every row is scored under one reward: the task's default weights, or those given "
                       "in\n--env-kwargs (effort_weight, hold_effort_weight, guide_weight, "
                       "termination_penalty);\nthe table's header states it and evaluation.json saves it.")
    e.add_argument("--task", default="suppress", choices=("suppress", "jump"), help="control task")
    e.add_argument("--policy", nargs="+", default=["pretrained", "zero"],
                   help="policy names: " + ", ".join(POLICY_NAMES)
                   + (" (NAME: " + ", ".join(agents) + ")" if agents else ""))
    e.add_argument("--env-kwargs", nargs="*", default=[], help="key:value pairs (DoubleWell-v0 arguments)")
    e.add_argument("--n", type=_int_at_least(1), default=32, help="initial conditions (>= 1)")
    e.add_argument("--periods", type=_positive_float, default=500, help="horizon in forcing periods")
    e.add_argument("--transient", type=int, default=100,
                   help="periods excluded from lambda1 and the 0-1 test (periods - transient >= 50)")
    e.add_argument("--seed", type=int, default=EVAL_SEED, help="evaluation seed (env i gets seed + i)")
    e.add_argument("--no-progress", action="store_true", help="no progress bars")
    e.add_argument("--out", default=None, help="folder for evaluation.txt/.json, per_start.npz, comparison.png")
    e.set_defaults(func=cmd_evaluate)
    r = sub.add_parser("reproduce", help="retrain a shipped agent from its model card and check the card",
                       formatter_class=_Formatter,
                       description="Retrains agents/pretrained/NAME with the card's seed, hyperparameters "
                       "and steps,\nre-runs the card's evaluation, prints both side by side and exits 1 "
                       "when a metric\nfalls outside the card's 95% interval. A card fine-tuned from\n"
                       "another run's model (warm_start_run) retrains that run first. With --steps, --n or\n"
                       "--periods differing from the card it is a quick check only (exit 0)."
                       + ("\n" + shipped if shipped else ""))
    r.add_argument("name", help="a shipped agent (agents/pretrained/NAME.json)"
                   + (": " + ", ".join(agents) if agents else ""))
    r.add_argument("--steps", type=_count(1, "a step count"), default=None,
                   help="override the card's steps (quick check; the card's intervals then do not apply)")
    r.add_argument("--n", type=_int_at_least(1), default=None, help="override the card's evaluation starts")
    r.add_argument("--periods", type=_positive_float, default=None, help="override the card's evaluation periods")
    r.add_argument("--transient", type=int, default=100, help="periods excluded from lambda1 and the 0-1 test")
    r.add_argument("--run", default=None, help="skip training: check this run folder's model.zip (its "
                   "steps and config count)")
    r.add_argument("--no-progress", action="store_true", help="no progress bar")
    r.add_argument("--out", default="runs", help="folder for the run folder")
    r.set_defaults(func=cmd_reproduce)
    g = sub.add_parser("aggregate", help="re-aggregate saved per-start arrays across runs",
                       formatter_class=_Formatter,
                       description="The table across runs (IQM, mean, stratified-bootstrap 95% CI) from "
                       "saved per-start\narrays: evaluation.npz (dwo train), scores.npz (dwo train --seeds, "
                       "dwo evaluate runs:GLOB),\nper_start.npz (dwo evaluate); the runs must share their "
                       "starts (evaluation seed, n, periods).\nThe runs are pooled as training seeds of one "
                       "policy: files that hold different policies\n(e.g. one dwo evaluate table) are refused "
                       "unless --mixed.")
    g.add_argument("files", nargs="+", help=".npz files written by dwo train / dwo evaluate")
    g.add_argument("--n-boot", type=_int_at_least(MIN_BOOT), default=2000,
                   help=f"bootstrap samples (>= {MIN_BOOT})")
    g.add_argument("--seed", type=int, default=0, help="seed of the resampling")
    g.add_argument("--mixed", action="store_true", help="pool runs of different policies anyway (the "
                   "intervals then mix policies, not training seeds)")
    g.add_argument("--out", default=None, help="write the joined arrays to this .npz")
    g.set_defaults(func=cmd_aggregate)
    f = sub.add_parser("figures", help="regenerate the paper's figures, the chaos maps and the orbit catalogue",
                       formatter_class=_Formatter,
                       description="Recomputes the figures from scratch: fig4 (mu_c), fig5 (lambda_1 and "
                       "bifurcation sweep, minutes),\nfig6 (Melnikov curve, portraits, sections), fig_maps "
                       "(chaos maps over (mu, omega) and (p, q);\nneeds the dist extra, ~2 min), fig_orbits "
                       "(the periodic-orbit catalogue, into OUT/orbits).")
    f.add_argument("--out", default="figures", help="output folder")
    f.add_argument("--only", nargs="+", choices=FIGURES, default=list(FIGURES), metavar="FIG",
                   help="figures to build: " + ", ".join(FIGURES))
    f.add_argument("--quick", action="store_true", help="coarse grids where a figure has them (fig_maps)")
    f.set_defaults(func=cmd_figures)
    b = sub.add_parser("bench", help="run the benchmarks", formatter_class=_Formatter)
    b.set_defaults(func=cmd_bench)
    return ap, {"train": t, "evaluate": e, "reproduce": r, "aggregate": g, "figures": f, "bench": b}


def main(argv=None) -> int:
    """Run ``dwo`` with ``argv`` (default ``sys.argv[1:]``); returns the exit status.

    Bad input is a usage error (exit status 2, the message naming the option and what it
    allows); a missing optional dependency says which extra installs it (exit status 1)."""
    argv = list(sys.argv[1:] if argv is None else argv)
    ap, parsers = build_parser()
    args = ap.parse_args(argv)
    args._argv = argv
    args._parser = parsers[args.cmd]
    try:
        return int(args.func(args) or 0)
    except UsageError as exc:
        args._parser.error(str(exc))
    except ModuleNotFoundError as exc:
        hint = _missing_extra(exc)
        if hint is None:
            raise
        print(f"dwo {args.cmd}: {hint}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    raise SystemExit(main())
