"""Benchmark of the box-graph lower bound (analysis._lower_bound.graph_lower_bound).

The case: the jump task at mu = 0.05 (the paper's oscillator otherwise), u_max = 0.1, target the
right well, domain x in [-1.8, 1.8], v in [-1.5, 1.5], ``--boxes`` per axis (301) x 20 phase
slices, 3 x 3 state samples x 3 control samples per box, 10 RK4 substeps per control interval,
horizon 200 control steps (10 periods).

Measured in the same run (medians of ``--repeats``, interleaved; warm: compile excluded):

1. the bare flow-map kernel (``dwo_env.dynamics.batch_kernel``) on as many lanes as the bound
   maps (boxes * slices * samples), in the same chunks: the floor of the enclosure stage;
2. ``graph_lower_bound`` end to end (samples, maps, enclosures, Bellman sweeps), with its own
   split into enclosures and sweeps;
3. ``adaptive_lower_bound`` refined at the left well's bottom (slice 0): a ``--base`` grid (101)
   quartered along the bound's near-optimal paths, depth ``--depth`` (5), up to
   ``--adaptive-boxes`` leaves over the 20 slices; its time, boxes and bound next to the
   uniform one's (same-run ratios), with its split into enclosures, sweeps and path search.

Serial (no numba threads); the machine is shared, so expect the ratio to scatter by +-0.1.

    python benchmarks/bench_lower_bound.py [--repeats 3] [--boxes 301] [--margin chord]
        [--base 101] [--depth 5] [--adaptive-boxes 400000] [--u-max 0.1]
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

from dwo_env import OscillatorParams, dynamics

from analysis._lower_bound import CHUNK_LANES, adaptive_lower_bound, graph_lower_bound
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
    ap.add_argument("--base", type=int, default=101)
    ap.add_argument("--depth", type=int, default=5)
    ap.add_argument("--adaptive-boxes", type=int, default=400_000)
    ap.add_argument("--u-max", type=float, default=0.1)
    a = ap.parse_args()
    P = OscillatorParams(mu=0.05)
    M, sub, n = 20, 10, a.boxes
    lanes = M * n * n * 27
    kw = dict(domain=(-1.8, 1.8, -1.5, 1.5), boxes=(n, n), horizon_steps=200, control_margin=a.margin)
    xb = P.well_bottom
    akw = dict(kw, boxes=(a.base, a.base), queries=[(-xb, 0.0, 0)], max_depth=a.depth,
               max_leaves=a.adaptive_boxes)
    graph_lower_bound(P, a.u_max, right_well(P), **dict(kw, boxes=(5, 5)))   # compile
    adaptive_lower_bound(P, a.u_max, right_well(P), **dict(akw, boxes=(7, 7), max_depth=2))
    bare(P, 1000, P.period / M / sub, sub)
    tb, tg, enc, sw, ta = [], [], [], [], []
    for _ in range(a.repeats):
        tb.append(bare(P, lanes, P.period / M / sub, sub))
        t0 = time.perf_counter()
        B = graph_lower_bound(P, a.u_max, right_well(P), **kw)
        tg.append(time.perf_counter() - t0)
        enc.append(B.seconds["enclosures"])
        sw.append(B.seconds["sweeps"])
        t0 = time.perf_counter()
        A = adaptive_lower_bound(P, a.u_max, right_well(P), **akw)
        ta.append(time.perf_counter() - t0)
    mb, mg = statistics.median(tb), statistics.median(tg)
    print(f"{n}^2 boxes x {M} slices, {lanes / 1e6:.1f} M sampled maps of {sub} RK4 steps, margin {a.margin}")
    print(f"bare flow-map kernel      {mb:7.2f} s")
    print(f"graph_lower_bound         {mg:7.2f} s  (enclosures {statistics.median(enc):.2f} s, "
          f"sweeps {statistics.median(sw):.2f} s, {B.sweeps} passes)")
    print(f"ratio bound / bare kernel {mg / mb:7.2f}")
    ub, ab = int(B.steps_at(-xb, 0.0, 0)), int(A.steps_at(-xb, 0.0, 0))
    print(f"u_max = {a.u_max:g}; bound from the left well's bottom at slice 0: {ub} steps "
          f"= {ub / M:.2f} periods")
    ma = statistics.median(ta)
    sp = A.rounds[-1]["split"]
    print(f"adaptive_lower_bound      {ma:7.2f} s  ({a.base}^2 base, depth {a.depth}, {A.leaves} leaves "
          f"over {M} slices = {A.leaves / (M * n * n):.2f} x the uniform's {M * n * n}; {len(A.rounds)} rounds: "
          f"enclosures {sp['enclosures']:.1f} s, sweeps {sp['sweeps']:.1f} s, paths {sp['paths']:.1f} s; "
          f"stop: {A.stop})")
    print(f"  its bound from the left well's bottom: {ab} steps = {ab / M:.2f} periods")
    print(f"ratio adaptive / uniform: time {ma / mg:.2f}, boxes {A.leaves / (M * n * n):.2f}, "
          f"bound {ab / max(ub, 1):.2f}")


if __name__ == "__main__":
    main()
