"""Regenerate the figures: ``python -m analysis.figures --out figures [--only fig4 fig5 ...]``.

``fig4`` (mu_c / alpha against omega, p and q), ``fig5`` (lambda_1 and the bifurcation diagram
against mu: minutes), ``fig6`` (Melnikov curve, phase portraits, Poincare maps), ``fig_maps``
(chaos maps over (mu, omega) and (p, q); needs the ``dist`` extra (xarray), the longest; ``--quick``
for coarse grids) and ``fig_orbits`` (the periodic-orbit catalogue, written into
``OUT/orbits``, where the repository keeps it). All by default.
"""

from __future__ import annotations

import argparse
import importlib
import pathlib

FIGURES = ("fig4", "fig5", "fig6", "fig_maps", "fig_orbits")
#: A figure's folder under --out (default: --out itself).
SUBFOLDER = {"fig_orbits": "orbits"}
#: Figures that take --quick.
QUICK = ("fig_maps",)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", default="figures", help="output folder (default: figures)")
    ap.add_argument("--only", nargs="+", choices=FIGURES, default=list(FIGURES), metavar="FIG",
                    help="figures to build (default: all): " + ", ".join(FIGURES))
    ap.add_argument("--quick", action="store_true", help="coarse grids where a figure has them (fig_maps)")
    args = ap.parse_args(argv)
    for name in args.only:
        mod = importlib.import_module(f"analysis.figures.{name}")
        out = pathlib.Path(args.out) / SUBFOLDER.get(name, "")
        print(f"== {name} -> {out}")
        mod.main(["--out", str(out)] + (["--quick"] if args.quick and name in QUICK else []))


if __name__ == "__main__":
    main()
