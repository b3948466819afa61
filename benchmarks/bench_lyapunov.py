"""Benchmark of the Fig. 5 lambda_1 sweep (analysis.bifurcation.lyapunov_sweep).

The sweep: mu = 0, 0.0025, ..., 0.5 (201 values), 300 transient + 1500 averaged periods,
200 RK4 steps per period, two trajectories per value: 201*1800*200*2 = 1.45e8 RK4 steps.

Compared in the same run (medians of ``--repeats``, compile excluded):

* the bare batched RK4 kernel ``dwo_env.dynamics.batch_kernel`` doing the same number of
  trajectory-steps (402 trajectories x 360000 steps), no Lyapunov bookkeeping;
* a plain-Python fixed-step RK4 implementation of the same estimator (math module, scalar
  loops) on a few mu values, extrapolated per RK4 step;
* ``scipy.integrate.solve_ivp`` (RK45, rtol = atol = 1e-9, NumPy right-hand side) on the pair,
  restarted at every renormalisation, on a few mu values, extrapolated per forcing period.

    python benchmarks/bench_lyapunov.py [--repeats 5]
"""

from __future__ import annotations

import argparse
import math
import statistics
import sys
import time

import numpy as np

from dwo_env import OscillatorParams
from dwo_env import dynamics

from analysis.bifurcation import lyapunov_sweep

P = OscillatorParams(alpha=0.1, p=0.5, q=2.5, delta=-2.0, gamma=2.5, omega=1.1)
MU = np.round(np.arange(201) * 0.0025, 10)
TR, PER, SPP = 300, 1500, 200
STEPS = MU.size * (TR + PER) * SPP * 2


def _median(f, repeats):
    ts = []
    for _ in range(repeats):
        t = time.perf_counter()
        f()
        ts.append(time.perf_counter() - t)
    return statistics.median(ts), min(ts)


def sweep(parallel):
    return lyapunov_sweep(P, "mu", MU, x0=0.45, v0=0.1, transient_periods=TR, periods=PER,
                          steps_per_period=SPP, progress=False, parallel=parallel)


def bare():
    A = dynamics.physics_record(P)
    k = dynamics.batch_kernel(A["p_mode"][0], A["q_mode"][0])
    n = 2 * MU.size
    x = np.full(n, 0.45)
    v = np.full(n, 0.1)
    c = np.ones(n)
    s = np.zeros(n)
    u = np.zeros(n)
    k(x, v, c, s, u, P.period / SPP, (TR + PER) * SPP, A)


def python_lyapunov(mu, transient, periods, spp=SPP, d0=1e-8):
    """Plain-Python two-trajectory estimator (the same algorithm as the kernels, scalar)."""
    alpha, p, q, delta, gamma, w = P.alpha, P.p, P.q, P.delta, P.gamma, P.omega
    h = 2 * math.pi / w / spp

    def acc(x, v, t):
        return (-alpha * math.copysign(abs(v) ** p, v) - delta * x
                - gamma * math.copysign(abs(x) ** (q - 1), x) + mu * math.cos(w * t))

    def rk4(x, v, t):
        k1x, k1v = v, acc(x, v, t)
        k2x, k2v = v + 0.5 * h * k1v, acc(x + 0.5 * h * k1x, v + 0.5 * h * k1v, t + 0.5 * h)
        k3x, k3v = v + 0.5 * h * k2v, acc(x + 0.5 * h * k2x, v + 0.5 * h * k2v, t + 0.5 * h)
        k4x, k4v = v + h * k3v, acc(x + h * k3x, v + h * k3v, t + h)
        return (x + h / 6 * (k1x + 2 * k2x + 2 * k3x + k4x), v + h / 6 * (k1v + 2 * k2v + 2 * k3v + k4v))

    x, v = 0.45, 0.1
    xp, vp = x + d0 * math.sqrt(0.5), v + d0 * math.sqrt(0.5)
    acc_log = 0.0
    for k in range(transient + periods):
        for j in range(spp):
            t = (k * spp + j) * h
            x, v = rk4(x, v, t)
            xp, vp = rk4(xp, vp, t)
        d = math.hypot(xp - x, vp - v)
        if k >= transient:
            acc_log += math.log(d / d0)
        xp, vp = x + d0 / d * (xp - x), v + d0 / d * (vp - v)
    return acc_log / (periods * spp * h)


def scipy_lyapunov(mu, transient, periods, d0=1e-8):
    """solve_ivp on the 4-dimensional pair, one call per renormalisation (forcing period)."""
    from scipy.integrate import solve_ivp

    Pm = P.replace(mu=mu)
    T = P.period

    def rhs(t, y):
        a = dynamics.double_well_rhs_numpy(t, y[:2], Pm)
        b = dynamics.double_well_rhs_numpy(t, y[2:], Pm)
        return np.concatenate([a, b])

    y = np.array([0.45, 0.1, 0.45 + d0 * math.sqrt(0.5), 0.1 + d0 * math.sqrt(0.5)])
    acc_log = 0.0
    for k in range(transient + periods):
        sol = solve_ivp(rhs, (k * T, (k + 1) * T), y, method="RK45", rtol=1e-9, atol=1e-9)
        y = sol.y[:, -1]
        dz = y[2:] - y[:2]
        d = math.hypot(*dz)
        if k >= transient:
            acc_log += math.log(d / d0)
        y[2:] = y[:2] + d0 / d * dz
    return acc_log / (periods * T)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args(argv)
    from numba import get_num_threads

    # compile (cached on disk after the first run) and warm up
    t0 = time.perf_counter()
    lam_serial = sweep(False)
    lam_par = sweep(True)
    bare()
    t_compile = time.perf_counter() - t0
    assert np.array_equal(lam_serial, lam_par), "serial and parallel sweeps must agree bitwise"

    rows = []
    t_ser, t_ser_min = _median(lambda: sweep(False), args.repeats)
    t_par, t_par_min = _median(lambda: sweep(True), args.repeats)
    t_bare, t_bare_min = _median(bare, args.repeats)

    mus_py = (0.05, 0.24, 0.35)
    tr_py, per_py = 2, 8
    t = time.perf_counter()
    lam_py = [python_lyapunov(m, tr_py, per_py) for m in mus_py]
    t_py = time.perf_counter() - t
    steps_py = len(mus_py) * (tr_py + per_py) * SPP * 2
    t_py_sweep = t_py / steps_py * STEPS

    tr_sp, per_sp = 1, 4
    t = time.perf_counter()
    for m in mus_py:
        scipy_lyapunov(m, tr_sp, per_sp)
    t_sp = time.perf_counter() - t
    periods_sp = len(mus_py) * (tr_sp + per_sp)
    t_sp_sweep = t_sp / periods_sp * MU.size * (TR + PER)

    ns = lambda tt: tt / STEPS * 1e9  # noqa: E731
    rows.append(("lyapunov_sweep, serial", f"{t_ser:.3f}", f"{ns(t_ser):.2f}", "1.00"))
    rows.append((f"lyapunov_sweep, prange ({get_num_threads()} threads)", f"{t_par:.3f}",
                 f"{ns(t_par):.2f}", f"{t_par / t_ser:.2f}"))
    rows.append(("bare dynamics.batch_kernel, same steps", f"{t_bare:.3f}", f"{ns(t_bare):.2f}",
                 f"{t_bare / t_ser:.2f}"))
    rows.append((f"plain Python RK4 (extrapolated from {steps_py} steps)", f"{t_py_sweep:.0f}",
                 f"{ns(t_py_sweep):.0f}", f"{t_py_sweep / t_ser:.0f}"))
    rows.append((f"scipy solve_ivp RK45 (extrap. from {periods_sp} periods)", f"{t_sp_sweep:.0f}",
                 "-", f"{t_sp_sweep / t_ser:.0f}"))

    print(f"Fig. 5 sweep: {MU.size} mu values x ({TR} + {PER}) periods x {SPP} steps x 2 "
          f"trajectories = {STEPS:.3e} RK4 steps; medians of {args.repeats} repeats "
          f"(first call incl. compile/cache load: {t_compile:.1f} s)")
    w = max(len(r[0]) for r in rows)
    print(f"{'implementation':<{w}}  {'time [s]':>9}  {'ns/step':>8}  {'/ sweep':>8}")
    for r in rows:
        print(f"{r[0]:<{w}}  {r[1]:>9}  {r[2]:>8}  {r[3]:>8}")
    print(f"sweep serial / bare kernel = {t_ser / t_bare:.2f} (target <= 2); "
          f"best-of serial {t_ser_min:.3f} s, prange {t_par_min:.3f} s, bare {t_bare_min:.3f} s")
    i05, i24 = int(np.argmin(np.abs(MU - 0.05))), int(np.argmin(np.abs(MU - 0.24)))
    print(f"lambda_1(0.05) = {lam_serial[i05]:+.4f}, lambda_1(0.24) = {lam_serial[i24]:+.4f}; "
          f"plain-Python check on {per_py} periods: {', '.join(f'{x:+.3f}' for x in lam_py)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
