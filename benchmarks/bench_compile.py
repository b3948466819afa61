"""Cold numba compile time of the kernels every run of the default physics needs first.

    python benchmarks/bench_compile.py [--repeats 3] [--p 0.5 --q 2.5]

Each repeat runs a fresh interpreter with an empty ``NUMBA_CACHE_DIR`` (nothing cached) and
times the first call of:

* ``env``: ``gym.make("DoubleWell-v0")``, reset and one step (the env's step kernel);
* ``vector``: a 64-env ``DoubleWellVectorEnv``, reset and one step (the same kernel, loaded);
* ``batch``: ``dynamics.rk4_batch`` (the batched RK4 factory's specialisation);
* ``probed``: ``max_lyapunov_batch`` with a policy (the diagnostics' probed closed-loop kernel);
* ``bare``: a bare RK4 batch kernel written here (the same ODE, the physics as constants, one
  loop): the least a kernel for this work costs to compile, measured in the same interpreter.

The table gives medians over the repeats and each kernel's ratio to ``bare``. This is what a
fresh clone's test run and a user's first env pay once (the on-disk cache serves later runs).
The two cores here are shared: compare ratios of one run.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

_CHILD = r'''
import json, math, sys, time
import numpy as np
p, q = float(sys.argv[1]), float(sys.argv[2])
import gymnasium as gym
import dwo_env  # noqa: F401
from numba import njit
from dwo_env import OscillatorParams, dynamics
from dwo_env.vector_env import DoubleWellVectorEnv
from analysis.lyapunov import max_lyapunov_batch

out = {}
P = OscillatorParams(p=p, q=q)
a = time.perf_counter(); e = gym.make("DoubleWell-v0", p=p, q=q); e.reset(seed=0)
e.step(np.zeros(1, np.float32)); out["env"] = time.perf_counter() - a
a = time.perf_counter(); ve = DoubleWellVectorEnv(64, p=p, q=q); ve.reset(seed=0)
ve.step(np.zeros((64, 1), np.float32)); out["vector"] = time.perf_counter() - a
x = np.zeros(8)
a = time.perf_counter()
dynamics.rk4_batch(x, x.copy(), np.ones(8), np.zeros(8), np.zeros(8), 0.01, 2, dynamics.physics_record(P))
out["batch"] = time.perf_counter() - a
a = time.perf_counter()
max_lyapunov_batch(P, [0.1], [0.0], 1, 1, policy=lambda o: np.zeros((len(o), 1), np.float32), progress=False)
out["probed"] = time.perf_counter() - a
al, de, ga, mu, w = P.alpha, P.delta, P.gamma, P.mu, P.omega


@njit(cache=True)
def bare(x, v, c, s, u, h, n):
    ch = math.cos(0.5 * w * h); sh = math.sin(0.5 * w * h)
    for _ in range(n):
        for i in range(x.shape[0]):
            xi, vi, ci, si = x[i], v[i], c[i], s[i]
            cm = ci * ch - si * sh; sm = si * ch + ci * sh
            ce = cm * ch - sm * sh; se = sm * ch + cm * sh

            def f(xx, vv, cc):
                return (-al * math.copysign(abs(vv) ** p, vv) - de * xx
                        - ga * math.copysign(abs(xx) ** (q - 1.0), xx) + mu * cc + u[i])
            k1x = vi; k1v = f(xi, vi, ci)
            k2x = vi + 0.5 * h * k1v; k2v = f(xi + 0.5 * h * k1x, k2x, cm)
            k3x = vi + 0.5 * h * k2v; k3v = f(xi + 0.5 * h * k2x, k3x, cm)
            k4x = vi + h * k3v; k4v = f(xi + h * k3x, k4x, ce)
            x[i] = xi + h / 6.0 * (k1x + 2.0 * (k2x + k3x) + k4x)
            v[i] = vi + h / 6.0 * (k1v + 2.0 * (k2v + k3v) + k4v)
            c[i] = ce; s[i] = se


a = time.perf_counter(); bare(x, x.copy(), np.ones(8), np.zeros(8), np.zeros(8), 0.01, 2)
out["bare"] = time.perf_counter() - a
print(json.dumps(out))
'''

KEYS = ("env", "vector", "batch", "probed", "bare")


def one_run(p: float, q: float) -> dict:
    """One fresh interpreter on an empty numba cache: the first-call seconds of each kernel."""
    with tempfile.TemporaryDirectory() as cache, tempfile.TemporaryDirectory() as tmp:
        child = Path(tmp) / "child.py"
        child.write_text(_CHILD)
        env = {**os.environ, "NUMBA_CACHE_DIR": cache,
               "PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")])}
        res = subprocess.run([sys.executable, str(child), str(p), str(q)], capture_output=True, text=True,
                             env=env, cwd=str(ROOT), check=True)
        return json.loads(res.stdout.strip().splitlines()[-1])


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeats", type=int, default=3, help="fresh interpreters (cold caches) to take medians of")
    ap.add_argument("--p", type=float, default=0.5, help="damping exponent of the physics compiled for")
    ap.add_argument("--q", type=float, default=2.5, help="restoring exponent of the physics compiled for")
    args = ap.parse_args(argv)
    if args.repeats < 1:
        ap.error(f"--repeats {args.repeats}: allowed >= 1")
    from tqdm.auto import tqdm

    runs = [one_run(args.p, args.q) for _ in tqdm(range(args.repeats), desc="cold interpreters", unit="run")]
    med = {k: statistics.median(r[k] for r in runs) for k in KEYS}
    print(f"cold compile, p = {args.p:g}, q = {args.q:g}, medians of {args.repeats} fresh interpreters "
          f"(load {os.getloadavg()[0]:.2f})")
    print(f"{'kernel (first call)':<22}{'seconds':>10}{'x bare':>9}")
    for k in KEYS:
        print(f"{k:<22}{med[k]:>10.2f}{med[k] / med['bare']:>9.1f}")
    tot = sum(med[k] for k in KEYS[:-1])
    print(f"{'env+vector+batch+probed':<22}{tot:>10.2f}{tot / med['bare']:>9.1f}")


if __name__ == "__main__":
    main()
