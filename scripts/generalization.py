"""Re-evaluate the pretrained suppress agent at other points without retraining.

    python scripts/generalization.py [--out runs/generalization]

Points: mu in {0.21, 0.24, 0.3, 0.35} of the paper's case, and the Duffing case q = 4, p = 1
(gamma = q) at mu = 0.24; each next to the uncontrolled system and the tuned Pyragas controller.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--out", default="runs/generalization")
    ap.add_argument("--n", type=int, default=32)
    args = ap.parse_args(argv)
    from agents import controllers as C
    from agents import pretrained
    from agents.evaluate import evaluate, format_table

    base = {k: v for k, v in pretrained.env_kwargs("suppress").items() if k != "task"}
    model = pretrained.load("suppress")
    pyr = pretrained.card("suppress")["baselines"]["pyragas"]
    points = [("mu=0.21", {"mu": 0.21}), ("mu=0.24", {"mu": 0.24}), ("mu=0.30", {"mu": 0.30}),
              ("mu=0.35", {"mu": 0.35}), ("Duffing q=4 p=1 mu=0.24", {"mu": 0.24, "q": 4.0, "p": 1.0})]
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    report, rows = [], {}
    for label, change in points:
        kw = dict(base, **change)
        u_max = kw.get("u_max", 0.1)
        res = [evaluate(model, "suppress", env_kwargs=kw, name="agent", n=args.n, seed=1000),
               evaluate(C.ZeroControl(u_max), "suppress", env_kwargs=kw, name="uncontrolled", n=args.n, seed=1000),
               evaluate(C.DelayedFeedback(u_max, pyr["K"], pyr["Kv"]), "suppress", env_kwargs=kw,
                        name=f"Pyragas K={pyr['K']} Kv={pyr['Kv']}", n=args.n, seed=1000)]
        table = format_table(res)
        report.append(f"## {label}\n\n```\n{table}\n```\n")
        rows[label] = [r.row() for r in res]
        print(f"== {label}\n{table}\n", flush=True)
    (out / "generalization.md").write_text("\n".join(report))
    (out / "generalization.json").write_text(json.dumps(rows, indent=2, default=float))


if __name__ == "__main__":
    main()
