"""Domain-randomized suppress agents across their training box, side by side.

    python scripts/dr_box.py [--models pretrained:suppress_dr [RUN/best_model.zip ...]]
                             [--n 16] [--periods 300] [--mus ...] [--pq ...] [--out runs/dr_box]

Each model is evaluated ([`agents.evaluate.evaluate`][agents.evaluate.evaluate], the unshaped task, seed 1000) at
the points ``--mus`` x ``--pq``, by default the 25 points mu in {0.2, 0.24, 0.28, 0.32, 0.36} x (p,
q) in {(0.5, 2.5), (0.4, 2.4), (0.6, 2.6), (0.4, 2.6), (0.6, 2.4)} with gamma = q, the corners and
the centre of the ``suppress_dr`` box (~5 min for two models on two cores); the
agent observes each point's (mu, p, q) (``observe_params``). Prints, per point, the share of
regular starts and the mean RMS u of every model, then the mean share and the number of points
with at least 90% regular; writes the same as ``dr_box.md`` and ``dr_box.json`` in ``--out``.
Every model must observe (mu, p, q) as ``suppress_dr`` does (its card's env_kwargs are used).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

MUS = (0.2, 0.24, 0.28, 0.32, 0.36)
PQ = ((0.5, 2.5), (0.4, 2.4), (0.6, 2.6), (0.4, 2.6), (0.6, 2.4))


class _HelpFormatter(argparse.ArgumentDefaultsHelpFormatter, argparse.RawDescriptionHelpFormatter):
    """--help shows every option's default and keeps the description's layout."""


def _load(spec: str):
    """The policy of ``spec``: a policy name of ``dwo evaluate`` (``pretrained:NAME``, ``run:DIR``;
    [`agents.policy_names.build_policies`][agents.policy_names]) or a saved PPO zip."""
    if spec.startswith(("pretrained:", "run:")):
        from agents.policy_names import UsageError, build_policies

        try:
            return build_policies([spec], "suppress", {})[0][1]
        except UsageError as exc:
            raise SystemExit(f"--models: {exc}") from None
    from stable_baselines3 import PPO

    if not Path(spec).is_file():
        raise SystemExit(f"--models: {spec} is neither pretrained:NAME, run:DIR nor a model file")
    return PPO.load(spec, device="cpu")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=_HelpFormatter)
    ap.add_argument("--models", nargs="+", default=["pretrained:suppress_dr"],
                    help="pretrained:NAME, run:DIR or PPO model files (they observe mu, p, q)")
    ap.add_argument("--n", type=int, default=16, help="initial conditions per point (>= 1)")
    ap.add_argument("--periods", type=int, default=300,
                    help="forcing periods per start (>= 150: the 100-period transient and the 0-1 "
                         "test's 50 samples after it)")
    ap.add_argument("--mus", nargs="+", type=float, default=list(MUS), help="forcing amplitudes")
    ap.add_argument("--pq", nargs="+", default=[f"{p}:{q}" for p, q in PQ],
                    help="(p, q) pairs as p:q (gamma = q at each)")
    ap.add_argument("--out", default="runs/dr_box", help="output folder (dr_box.md, dr_box.json)")
    args = ap.parse_args(argv)
    if args.n < 1:
        ap.error(f"--n must be >= 1, got {args.n}")
    if args.periods < 150:
        ap.error(f"--periods must be >= 150 (the 100-period transient and the 0-1 test's 50 samples "
                 f"after it), got {args.periods}")

    try:
        pq = [tuple(float(x) for x in s.split(":")) for s in args.pq]
    except ValueError:
        pq = []
    if not pq or any(len(t) != 2 for t in pq):
        ap.error(f"--pq: pairs p:q of numbers, got {args.pq}")
    from tqdm import tqdm

    from agents import pretrained
    from agents.evaluate import evaluate, evaluation_kwargs

    base = pretrained.env_kwargs("suppress_dr")
    points = [(mu, p, q, f"{mu} {p} {q}") for p, q in pq for mu in args.mus]  # key: the JSON's
    res = {m: {} for m in args.models}
    with tqdm(total=len(points) * len(args.models), desc="dr_box") as bar:
        for spec in args.models:
            model = _load(spec)
            for mu, p, q, key in points:
                ekw = evaluation_kwargs(base, mu=mu, p=p, q=q, gamma=q)
                r = evaluate(model, "suppress", env_kwargs=ekw, name=spec, n=args.n, periods=args.periods)
                res[spec][key] = {"regular": r.metrics["regular"], "u_rms": r.metrics["u_rms"]}
                bar.update()
    head = "| mu | p | q | " + " | ".join(f"{m}: regular / RMS u" for m in args.models) + " |"
    lines = [head, "|" + "---|" * (3 + len(args.models))]
    for mu, p, q, key in points:
        cells = [f"{res[m][key]['regular']:.2f} / {res[m][key]['u_rms']:.4f}" for m in args.models]
        lines.append(f"| {mu} | {p} | {q} | " + " | ".join(cells) + " |")
    lines.append("")
    for m in args.models:
        reg = [v["regular"] for v in res[m].values()]
        lines.append(f"* {m}: mean share regular {sum(reg) / len(reg):.3f}; "
                     f"{sum(x >= 0.9 for x in reg)} of {len(reg)} points >= 90% regular")
    table = "\n".join(lines)
    print(table)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "dr_box.md").write_text(f"{args.n} starts (seed 1000), {args.periods} periods per point\n\n{table}\n")
    (out / "dr_box.json").write_text(json.dumps({"n": args.n, "periods": args.periods, "results": res}, indent=1))
    print(f"wrote {out}/dr_box.md, dr_box.json")


if __name__ == "__main__":
    main()
