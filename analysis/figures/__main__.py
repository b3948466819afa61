"""Regenerate the paper's figures: ``python -m analysis.figures --out figures [--only fig4 fig5]``."""

from __future__ import annotations

import argparse
import importlib

FIGURES = ("fig4", "fig5", "fig6")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--out", default="figures")
    ap.add_argument("--only", nargs="*", choices=FIGURES, default=list(FIGURES))
    args = ap.parse_args(argv)
    for name in args.only:
        mod = importlib.import_module(f"analysis.figures.{name}")
        print(f"== {name}")
        mod.main(["--out", args.out])


if __name__ == "__main__":
    main()
