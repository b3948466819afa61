"""Benchmark of the chaos-map engine (analysis.sweep.chaos_map): local blocks and Dask.

The map: the paper's case (alpha=0.1, p=0.5, q=gamma=2.5, delta=-2) on a (mu, omega) grid of
100 x 100 = 10,000 points (mu in [0, 0.5], omega in [0.6, 1.8]), every point from (0.45, 0.1),
a short horizon of 20 transient + 80 averaged periods at 200 RK4 steps per period (two
trajectories per point for lambda_1): 10,000 * 100 * 200 * 2 = 4e8 RK4 steps per map.

Measured in the same run (medians of ``--repeats``, interleaved; warm: compile and worker start
excluded). On a shared machine the other jobs' load comes and goes within seconds: numba's
``prange`` splits a block statically over the threads, so a preempted thread stalls the whole
call (big call and local alike), while Dask hands blocks to whichever worker is free; expect
ratios to scatter by +-0.1 or more unless the machine is quiet.

1. baseline "one big call": ``analysis._drivers.run_open`` on all 10,000 lanes at once
   (numba-parallel), what ``lyapunov_sweep`` / ``max_lyapunov_batch`` do for their lanes;
   with the default measures also the stroboscopic record and one batched 0-1 test call;
2. ``chaos_map`` local backend (blocks of 512 points, numba-parallel inside each block);
3. ``chaos_map`` on a 2-worker ``LocalCluster`` (processes, 1 thread each, serial kernels),
   results streamed back and assembled; optionally with a zarr store written per block.

Targets: local / big call >= 0.9; Dask (2 workers) / local >= 0.8.

    python benchmarks/bench_sweep.py [--repeats 5] [--n 100]
"""

from __future__ import annotations

import argparse
import os
import shutil
import statistics
import tempfile
import time

import numpy as np

from dwo_env import OscillatorParams

from analysis._drivers import run_open
from analysis.sweep import DEFAULT_MEASURES, MapSpec, chaos_map
from analysis.zero_one import zero_one_batch

P = OscillatorParams(alpha=0.1, p=0.5, q=2.5, delta=-2.0, gamma=2.5, omega=1.1)
TR, PER, SPP = 20, 80, 200


def _axes(n):
    return {"mu": np.linspace(0.0, 0.5, n), "omega": np.linspace(0.6, 1.8, n)}


def big_call(axes, measures):
    """All lanes in one run_open call (the diagnostics' single-call throughput)."""
    spec = MapSpec(params=P, dims=tuple(axes), values=tuple(np.asarray(v) for v in axes.values()),
                   measures=tuple(measures), x0=0.45, v0=0.1, transient=TR, periods=PER, spp=SPP,
                   d0=1e-8, R=SPP, block_size=1, gamma_equals_q=False, n_c=100, zo_seed=0,
                   zo_tol=1e-9)
    n = spec.n_points
    lp = spec.lanes(0, n)
    strobe = "zero_one" in measures
    run = run_open(lp, np.full(n, 0.45), np.full(n, 0.1), transient=TR, periods=PER, spp=SPP,
                     lyap=True, n_strobe=PER if strobe else 0, progress=False, parallel=True)
    lam = run.lam
    if strobe:
        zero_one_batch(run.sx, parallel=True)
    return lam


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--n", type=int, default=100, help="grid points per axis (n*n points)")
    ap.add_argument("--block-size", type=int, default=None)
    args = ap.parse_args(argv)
    from distributed import Client, LocalCluster
    from numba import get_num_threads

    axes = _axes(args.n)
    npts = args.n * args.n
    lane_periods = npts * (TR + PER)
    steps = lane_periods * SPP * 2
    kw = dict(transient_periods=TR, periods=PER, steps_per_period=SPP, progress=False,
              block_size=args.block_size)
    print(f"load before: {os.getloadavg()}  (numba threads {get_num_threads()}, {os.cpu_count()} CPUs)")
    print(f"map: {args.n}x{args.n} = {npts} points, {TR}+{PER} periods x {SPP} steps, "
          f"{steps:.3g} RK4 steps per map; medians of {args.repeats}")
    cluster = LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                           dashboard_address=None, host="127.0.0.1")
    client = Client(cluster)
    tmp = tempfile.mkdtemp()
    rows = []
    try:
        for label, measures in (("lyapunov", ("lyapunov",)), ("default", DEFAULT_MEASURES)):
            # warm-up: compile here and in the workers (not timed)
            small = _axes(8)
            big_call(small, measures)
            chaos_map(P, small, measures, **kw)
            chaos_map(P, small, measures, client=client, **kw)

            def store_run(backend):
                path = os.path.join(tmp, f"{label}-{backend}.zarr")
                shutil.rmtree(path, ignore_errors=True)
                return chaos_map(P, axes, measures, store=path,
                                 client=client if backend == "dask" else None, **kw)

            cases = {
                "big call": lambda: big_call(axes, measures),
                "local": lambda: chaos_map(P, axes, measures, **kw),
                "dask 2 workers": lambda: chaos_map(P, axes, measures, client=client, **kw),
                "local + store": lambda: store_run("local"),
                "dask + store": lambda: store_run("dask"),
            }
            times = {k: [] for k in cases}
            for _ in range(args.repeats):       # interleaved, so load changes hit all alike
                for k, f in cases.items():
                    t = time.perf_counter()
                    f()
                    times[k].append(time.perf_counter() - t)
            med = {k: statistics.median(v) for k, v in times.items()}
            for k in cases:
                ref = {"big call": None, "local": "big call", "dask 2 workers": "local",
                       "local + store": "big call", "dask + store": "local"}[k]
                rows.append((label, k, med[k], min(times[k]), lane_periods / med[k],
                             steps / med[k], med[ref] / med[k] if ref else None, ref))
    finally:
        client.close()
        cluster.close()
        shutil.rmtree(tmp, ignore_errors=True)
    print()
    head = (f"{'measures':<9} {'backend':<15} {'median s':>9} {'min s':>7} {'lane-periods/s':>15} "
            f"{'RK4 steps/s':>12}  ratio of medians")
    print(head)
    print("-" * (len(head) + 22))
    for label, k, t, tmin, lp, st, ratio, ref in rows:
        r = f"{ratio:.2f} vs {ref}" if ratio is not None else ""
        print(f"{label:<9} {k:<15} {t:>9.3f} {tmin:>7.3f} {lp:>15.3g} {st:>12.3g}  {r}")
    print(f"\nload after: {os.getloadavg()}")
    print("targets: local / big call >= 0.9; dask 2 workers / local >= 0.8")


if __name__ == "__main__":
    main()
