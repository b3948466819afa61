"""Ship a trained run as ``agents/pretrained/{task}.zip`` with its metadata and model card.

    python scripts/package_pretrained.py RUN_DIR --task suppress [--name suppress_dr] [--extra FILE]
    python scripts/package_pretrained.py --recard NAME     # re-record checksums and spaces only
    python scripts/package_pretrained.py --reinterval NAME [NAME ...]   # re-evaluate, new intervals

Copies ``RUN_DIR/model.zip``, evaluates the model with [`agents.evaluate.evaluate`][agents.evaluate.evaluate]
(32 initial conditions, 500 periods, seed 1000) next to the baselines, and writes
``{name}.json`` (algo, env_kwargs, hyperparameters, steps, seed, wall time, evaluation) and the
model card ``{name}.md`` (``name`` defaults to the task). A domain-randomized run is evaluated at
its base parameters (see [`agents.evaluate.evaluation_kwargs`][agents.evaluate.evaluation_kwargs]). The card is written last,
by [`agents.pretrained.write_card`][agents.pretrained.write_card]: it records the sha256 and size of ``{name}.zip`` and
``{name}.md`` and the model's observation and action spaces (checked against
``gym.make("DoubleWell-v0", **env_kwargs)``), which [`agents.pretrained.load`][agents.pretrained.load] verifies.

A run fine-tuned from another run's model (``dwo train --init-model RUN1/best_model.zip``) gets
``warm_start_run`` in its card: RUN1's seed, hyperparameters, env_kwargs, steps, evaluation and
the sha256 of the warm start's weights. ``dwo reproduce`` retrains RUN1 first, then the fine-tune
from its model.

``--recard NAME`` keeps the card's content and re-records the checksums and spaces of the files
now in agents/pretrained and their manifest entry (after an intended edit of ``NAME.md`` or
``NAME.json``; a card without ``kind`` gets ``"sb3"``).

``--reinterval NAME ...`` re-runs each card's own evaluation (its env_kwargs, n, periods, seed:
[`agents.evaluate.evaluate`][agents.evaluate.evaluate], ~2 min per card on two cores) and writes its metrics, whose
intervals are the evaluation's own (Student t for means, Wilson for proportions; an interval
without spread is ``null``), into the card and the table of ``NAME.md``, then re-records. It
prints the largest relative change of a central value against the old card (the evaluation code
moved on since some cards were written; the intervals of the old cards used z = 1.96).
"""

from __future__ import annotations

import argparse
import json
import shutil
from pathlib import Path

import yaml

OUT = Path(__file__).resolve().parents[1] / "agents" / "pretrained"
#: How a card's intervals were computed (``evaluation.intervals``).
INTERVALS = ("95%: Student t for means (agents.stats.t_interval), Wilson for proportions "
             "(agents.evaluate.wilson_interval); null where a column has no spread; "
             "per_start holds the values they were computed from (null: non-finite)")



class _HelpFormatter(argparse.ArgumentDefaultsHelpFormatter, argparse.RawDescriptionHelpFormatter):
    """--help shows every option's default and keeps the description's layout."""


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=_HelpFormatter)
    ap.add_argument("run", nargs="?", help="run folder (config.yml, args.json, model.zip)")
    ap.add_argument("--task", choices=("suppress", "jump"), help="the run's task (required with RUN)")
    ap.add_argument("--recard", default=None, metavar="NAME",
                    help="only re-record the checksums and spaces in NAME.json")
    ap.add_argument("--reinterval", nargs="+", default=None, metavar="NAME",
                    help="re-run the cards' evaluations and record their intervals")
    ap.add_argument("--name", default=None, help="file stem under agents/pretrained (default: the task)")
    ap.add_argument("--model", default="model.zip", choices=("model.zip", "best_model.zip"),
                    help="the run's final model, or the best of its periodic evaluations (dwo train "
                         "--eval-freq; the card records how it was chosen, for dwo reproduce)")
    ap.add_argument("--extra", default=None, help="JSON file merged into the metadata (baselines, history)")
    args = ap.parse_args(argv)
    from agents.pretrained import write_card

    if args.recard:
        meta = _unverified_card(args.recard)
        meta.setdefault("kind", "sb3")
        write_card(args.recard, meta, directory=OUT)
        print(f"re-recorded checksums and spaces in {OUT}/{args.recard}.json and {OUT}/MANIFEST.json")
        return
    if args.reinterval:
        for name in args.reinterval:
            reinterval(name)
        return
    if args.run is None or args.task is None:
        ap.error("RUN and --task are required (or --recard NAME)")
    from agents.evaluate import evaluate, evaluation_kwargs, format_table
    from agents.train import algo_class

    run = Path(args.run)
    name = args.name or args.task
    cfg = yaml.safe_load((run / "config.yml").read_text())
    info = json.loads((run / "args.json").read_text())
    env_kwargs = dict(cfg["env_kwargs"])
    selection = _selection(run, args.model, info)
    model = algo_class(cfg["algo"]).load(run / args.model, device="cpu")
    ekw = evaluation_kwargs(env_kwargs)
    res = evaluate(model, args.task, env_kwargs=ekw, name=f"{cfg['algo']} {args.task}", n=32, periods=500, seed=1000)
    table = format_table([res])
    meta = {**_run_record(run, cfg, info), "kind": "sb3", "task": args.task, "name": name,
            "evaluation": {"env_kwargs": ekw, "n": 32, "periods": 500, "seed": 1000, "metrics": res.metrics}}
    if selection:
        meta["selection"] = selection
    warm = _warm_start_run(cfg.get("init_model"))
    if warm:  # fine-tuned from another run's model: the card records that run, dwo reproduce retrains it
        meta["warm_start_run"] = warm
        meta["hyperparams"]["init_model"] = f"warm_start_run/{warm['model']}"
    if args.extra:
        meta.update(json.loads(Path(args.extra).read_text()))
    OUT.mkdir(parents=True, exist_ok=True)
    shutil.copy(run / args.model, OUT / f"{name}.zip")
    card = [f"# Pretrained `{name}` agent ({cfg['algo'].upper()}, task `{args.task}`)", "",
            f"* Task: `{args.task}`; trained with `gym.make(\"DoubleWell-v0\", **env_kwargs)`,",
            f"  env_kwargs = `{env_kwargs}`",
            f"* Steps: {info['n_timesteps']:,}; seed {info['seed']}; wall time {info['wall_s']:.0f} s "
            f"on the 2-core dev machine (torch single-threaded)",
            f"* Hyperparameters: `{meta['hyperparams']}`",
            f"* Source run: `{run.name}` (config.yml, command.txt, versions.json there)",
            *([f"* Model: the run's `best_model.zip`, the best of its evaluations every "
               f"{selection['eval_freq']:,} steps ({selection['eval_n']} starts, {selection['eval_periods']:g} "
               f"periods; by `{selection['best']['metric']}`, ties by the return), taken at step "
               f"{selection['best']['timesteps']:,}"] if selection else []),
            *([f"* Warm start: the `{warm['model']}` of run `{warm['source_run']}` (seed {warm['seed']}, "
               f"{warm['n_timesteps']:,} steps, {warm['wall_s']:.0f} s, hyperparameters "
               f"`{warm['hyperparams']}`"
               + (f"; the best of its evaluations every {warm['selection']['eval_freq']:,} steps, taken at step "
                  f"{warm['selection']['best']['timesteps']:,}" if warm["selection"] else "") + "); "
               f"`dwo reproduce {name}` retrains that run first"] if warm else []), "",
            "## Evaluation (unshaped task, 32 initial conditions, 500 forcing periods, seed 1000)", "",
            "```", table, "```", ""]
    if "history" in meta:
        card += ["## How it was obtained", "", meta["history"], ""]
    (OUT / f"{name}.md").write_text("\n".join(card))
    write_card(name, meta, model, directory=OUT)      # last: checksums of the zip and the .md
    print(table)
    print(f"wrote {OUT}/{name}.zip, .json, .md")


def _selection(run: Path, model_file: str, info: dict) -> dict | None:
    """How ``model_file`` was chosen: None for the final model; for ``best_model.zip`` the run's
    periodic evaluation (``info``, the run's ``args.json``: its ``eval``) and the winning
    evaluation (``best.json``)."""
    if model_file == "model.zip":
        return None
    if "eval" not in info or not (run / "best.json").exists() or not (run / model_file).exists():
        raise SystemExit(f"{run}: --model {model_file} needs a run trained with --eval-freq (args.json's "
                         "eval, best.json and the file itself)")
    return {"model": model_file, **info["eval"], "best": json.loads((run / "best.json").read_text())}


def _run_record(run: Path, cfg: dict, info: dict) -> dict:
    """What a card records of the run behind it: algo, task, seed, env_kwargs, hyperparameters
    (config.yml without those), steps, wall time and the run folder's name."""
    return {"algo": cfg["algo"], "task": cfg["task"], "seed": info["seed"], "source_run": run.name,
            "env_kwargs": dict(cfg["env_kwargs"]),
            "hyperparams": {k: v for k, v in cfg.items() if k not in ("env_kwargs", "algo", "task")},
            "n_timesteps": info["n_timesteps"], "wall_s": info["wall_s"]}


def _warm_start_run(init_model) -> dict | None:
    """The record of the run a fine-tuned run started from, when ``init_model`` (the run's
    config.yml entry) is a model file of a ``dwo train`` run folder: its algo, task, seed,
    hyperparameters, env_kwargs, steps, wall time, which file (and, for ``best_model.zip``, how it
    was chosen) and the weights' [`parameters_sha256`][agents.train.parameters_sha256]; ``dwo
    reproduce`` retrains it first. None without a warm start or when it is not a run's file (a
    shipped agent's: ``hyperparams.init_model`` names it)."""
    if not init_model:
        return None
    path = Path(init_model)
    run = path.parent
    if not ((run / "config.yml").exists() and (run / "args.json").exists()):
        return None
    from agents.train import algo_class, parameters_sha256

    cfg = yaml.safe_load((run / "config.yml").read_text())
    info = json.loads((run / "args.json").read_text())
    if cfg.get("init_model"):
        raise SystemExit(f"{run}: the warm start was itself warm-started ({cfg['init_model']}); "
                         "only one stage is recorded")
    model = algo_class(cfg["algo"]).load(path, device="cpu")
    return {**_run_record(run, cfg, info), "model": path.name, "selection": _selection(run, path.name, info),
            "parameters_sha256": parameters_sha256(model)}


def _unverified_card(name: str) -> dict:
    """The card's content as it is on disk (an intended edit, before it is re-recorded)."""
    from agents.pretrained import PretrainedError, available

    if name not in available(OUT):
        raise PretrainedError(f"no pretrained agent named {name!r}: allowed {available(OUT)}")
    return json.loads((OUT / f"{name}.json").read_text())


def _json_safe(metrics: dict) -> dict:
    """NaN (an interval without spread) as null: the card stays strict JSON."""
    import math

    return {k: (None if isinstance(v, float) and math.isnan(v) else v) for k, v in metrics.items()}


def reinterval(name: str) -> dict:
    """Re-run the card's evaluation; record its metrics (the evaluation's intervals) in the card
    and the table of the model card; re-record the checksums and the manifest."""
    import math
    import time

    import numpy as np
    import torch

    from agents import pretrained
    from agents.evaluate import evaluate, format_table

    torch.set_num_threads(1)
    meta = pretrained.card(name, OUT)            # verified: the card as shipped
    model = pretrained.load(name, OUT)
    ev = meta["evaluation"]
    t = time.time()
    res = evaluate(model, meta["task"], env_kwargs=ev["env_kwargs"], name=_table_label(name, meta),
                   n=ev["n"], periods=ev["periods"], seed=ev["seed"])
    wall = time.time() - t
    old = ev["metrics"]
    shift = max((abs(res.metrics[k] - v) / max(abs(v), 1e-300) for k, v in old.items()
                 if not k.endswith(("_lo", "_hi")) and isinstance(v, (int, float)) and v
                 and k in res.metrics and math.isfinite(res.metrics[k])), default=0.0)
    per_start = {k: [float(x) if math.isfinite(x) else None for x in np.asarray(v, dtype=float)]
                 for k, v in res.per_ic.items() if np.ndim(v) == 1 and len(v) == ev["n"]}
    ev = dict(ev, metrics=_json_safe(res.metrics), per_start=per_start,
              intervals=INTERVALS)
    meta = dict(meta, evaluation=ev)
    md = OUT / f"{name}.md"
    text = md.read_text()
    head = text.index("## Evaluation")
    lo = text.index("```\n", head) + 4
    hi = text.index("```", lo)
    md.write_text(text[:lo] + format_table([res]) + "\n" + text[hi:])
    pretrained.write_card(name, meta, directory=OUT)
    print(f"{name}: re-evaluated in {wall:.0f} s; largest relative change of a central value "
          f"{shift:.2g}; intervals recorded")
    return meta


def _table_label(name: str, meta: dict) -> str:
    """The policy label of the card's table (its first data row), kept as it was."""
    text = (OUT / f"{name}.md").read_text()
    block = text[text.index("```", text.index("## Evaluation")) + 4:]
    rows = block.split("\n")
    return rows[2].split("  ")[0].strip() if len(rows) > 2 else f"{meta['algo']} {meta['task']}"


if __name__ == "__main__":
    main()
