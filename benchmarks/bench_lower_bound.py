"""Benchmark of the box-graph lower bound (analysis._lower_bound.graph_lower_bound).

The case: the jump task at mu = 0.05 (the paper's oscillator otherwise), u_max = 0.1, target the
right well, domain x in [-1.8, 1.8], v in [-1.5, 1.5], ``--boxes`` per axis (301) x 20 phase
slices, 3 x 3 state samples x 3 control samples per box, 10 RK4 substeps per control interval,
horizon 200 control steps (10 periods).

Measured in the same run (medians of ``--repeats``, interleaved; warm: compile excluded):

1. the bare flow-map kernel (``dwo_env.dynamics.batch_kernel``) on as many lanes as the bound
   maps (boxes * slices * samples), in the same chunks: the floor of the enclosure stage;
2. ``graph_lower_bound`` end to end (samples, maps, enclosures, Bellman sweeps), with its own
   split into enclosures and sweeps.

Serial (no numba threads); the machine is shared, so expect the ratio to scatter by +-0.1.

    python benchmarks/bench_lower_bound.py [--repeats 3] [--boxes 301] [--margin chord]
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

from dwo_env import OscillatorParams, dynamics

from analysis._lower_bound import CHUNK_LANES, graph_lower_bound
from analysis.optimal_control import Well


def right_well(P):
    """Boxes meeting the right well ``{x > 0, H < 0}``: ``Well(+1).box_mask`` (exact minimum of
    H over the box's part x >= 0), in `graph_lower_bound`'s signature."""
    return lambda xlo, xhi, vlo, vhi, k: Well(+1).box_mask(P, xlo, xhi, vlo, vhi)


def bare(P, n_lanes, h, substeps):
    A = dynamics.physics_record(P)
    kernel = dynamics.batch_kernel(A["p_mode"][0], A["q_mode"][0])
    rng = np.random.default_rng(0)
    t0 = time.perf_counter()
    left = n_lanes
    while left > 0:
        n = min(left, CHUNK_LANES)
        x = rng.uniform(-1.8, 1.8, n)
        v = rng.uniform(-1.5, 1.5, n)
        kernel(x, v, np.ones(n), np.zeros(n), np.zeros(n), h, substeps, A)
        left -= n
    return time.perf_counter() - t0


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--boxes", type=int, default=301)
    ap.add_argument("--margin", default="chord", choices=["lipschitz", "chord"])
    a = ap.parse_args()
    P = OscillatorParams(mu=0.05)
    M, sub, n = 20, 10, a.boxes
    lanes = M * n * n * 27
    kw = dict(domain=(-1.8, 1.8, -1.5, 1.5), boxes=(n, n), horizon_steps=200, control_margin=a.margin)
    graph_lower_bound(P, 0.1, right_well(P), **dict(kw, boxes=(5, 5)))   # compile
    bare(P, 1000, P.period / M / sub, sub)
    tb, tg, enc, sw = [], [], [], []
    for _ in range(a.repeats):
        tb.append(bare(P, lanes, P.period / M / sub, sub))
        t0 = time.perf_counter()
        B = graph_lower_bound(P, 0.1, right_well(P), **kw)
        tg.append(time.perf_counter() - t0)
        enc.append(B.seconds["enclosures"])
        sw.append(B.seconds["sweeps"])
    mb, mg = statistics.median(tb), statistics.median(tg)
    print(f"{n}^2 boxes x {M} slices, {lanes / 1e6:.1f} M sampled maps of {sub} RK4 steps, margin {a.margin}")
    print(f"bare flow-map kernel      {mb:7.2f} s")
    print(f"graph_lower_bound         {mg:7.2f} s  (enclosures {statistics.median(enc):.2f} s, "
          f"sweeps {statistics.median(sw):.2f} s, {B.sweeps} passes)")
    print(f"ratio bound / bare kernel {mg / mb:7.2f}")
    xb = P.well_bottom
    print(f"bound from the left well's bottom at slice 0: {int(B.steps_at(-xb, 0.0, 0))} steps "
          f"= {float(B.periods_at(-xb, 0.0)):.2f} periods")


if __name__ == "__main__":
    main()
