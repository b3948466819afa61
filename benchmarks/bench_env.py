"""Env throughput benchmark: prints one table, every ratio against a baseline measured in this run.

    python benchmarks/bench_env.py [--repeats 7] [--quick]

Rows: single-env ``step`` of DoubleWell-v0 vs Gymnasium's Pendulum-v1 (both through ``gym.make``
with its default wrappers, same loop, same pre-drawn actions); the native vector env's env-steps/s
at N = 16, 256, 4096 vs ``gym.make_vec(..., vectorization_mode="sync")`` of DoubleWell-v0, vs
EnvPool's Pendulum-v1 (when EnvPool is installed) and vs the raw batched RK4 kernel (the ceiling:
10 RK4 steps per env step); at N = 256 also the domain-randomized vector env (per-env
parameters drawn at each reset) against the fixed-parameter one; ``render()`` frames/s in
``rgb_array`` mode against the 30 frames/s target. Medians of ``--repeats`` runs; the two cores here are shared and noisy.
"""

from __future__ import annotations

import argparse
import time

import numpy as np


def _median_time(fn, repeats):
    ts = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t0)
    return float(np.median(ts))


def single_env_step_us(env_id, n_steps, repeats, **kw):
    import gymnasium as gym

    env = gym.make(env_id, **kw)
    env.reset(seed=0)
    acts = np.random.default_rng(0).uniform(-1, 1, size=(n_steps, 1)).astype(np.float32)
    if env_id == "Pendulum-v1":
        acts *= 2.0
    step = env.step
    reset = env.reset

    def run():
        for a in acts:
            _, _, term, trunc, _ = step(a)
            if term or trunc:
                reset()

    run()  # warm-up (compilation, passive checker)
    return _median_time(run, repeats) / n_steps * 1e6


def render_fps(n_frames, repeats):
    """Frames/s of ``step`` + ``render()`` of DoubleWell-v0 in ``rgb_array`` mode (320x320)."""
    import gymnasium as gym

    env = gym.make("DoubleWell-v0", render_mode="rgb_array")
    env.reset(seed=0)
    acts = np.random.default_rng(0).uniform(-1, 1, size=(n_frames, 1)).astype(np.float32)

    def run():
        for a in acts:
            _, _, term, trunc, _ = env.step(a)
            if term or trunc:
                env.reset()
            env.render()

    run()  # warm-up: the figure and the glyph cache are built once
    return n_frames / _median_time(run, repeats)


def vector_steps_per_s(make, N, n_steps, repeats, act_scale=1.0):
    envs = make(N)
    envs.reset(seed=0)
    acts = (np.random.default_rng(0).uniform(-1, 1, size=(n_steps, N, 1)) * act_scale).astype(np.float32)

    def run():
        for a in acts:
            envs.step(a)

    run()
    t = _median_time(run, repeats)
    envs.close()
    return N * n_steps / t


def kernel_steps_per_s(N, n_steps, repeats):
    from dwo_env import OscillatorParams
    from dwo_env import dynamics as d

    P = OscillatorParams().as_array()
    pm, qm = d.modes(P)
    k = d.batch_kernel(pm, qm)
    rng = np.random.default_rng(0)
    x, v = rng.uniform(-1, 1, N), rng.uniform(-1, 1, N)
    c, s, u = np.ones(N), np.zeros(N), np.zeros(N)
    h = P[6] and (2 * np.pi / P[6]) / 200

    def run():
        for _ in range(n_steps):
            k(x, v, c, s, u, h, 10, P, pm, qm)

    run()
    return N * n_steps / _median_time(run, repeats)  # env-steps (of 10 RK4 steps) per second


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--quick", action="store_true", help="fewer steps (smoke run)")
    args = ap.parse_args(argv)
    R = args.repeats
    q = 10 if args.quick else 1
    import gymnasium as gym

    import dwo_env  # noqa: F401
    from dwo_env.vector_env import DoubleWellVectorEnv

    rows = []
    t_dw = single_env_step_us("DoubleWell-v0", 20000 // q, R)
    t_pe = single_env_step_us("Pendulum-v1", 20000 // q, R)
    rows.append(("single env step (us)", "DoubleWell-v0", f"{t_dw:.2f}", "Pendulum-v1", f"{t_pe:.2f}",
                 f"{t_dw / t_pe:.2f}x time (target <= 0.3)"))
    fps = render_fps(max(20, 300 // q), max(3, R // 2))
    rows.append(("render rgb_array (frames/s)", "DoubleWell-v0 step+render", f"{fps:.0f}",
                 "target", "30", f"{fps / 30:.1f}x target (>= 1)"))
    try:
        import envpool
    except ImportError:
        envpool = None
    sync = {}
    for N in (16, 256, 4096):
        n = max(20, (400000 // N) // q)
        native = vector_steps_per_s(lambda N: DoubleWellVectorEnv(N), N, n, R)
        ceiling = kernel_steps_per_s(N, n, R)
        if N <= 256:
            ns = max(5, (20000 // N) // q)
            sync[N] = vector_steps_per_s(
                lambda N: gym.make_vec("DoubleWell-v0", num_envs=N, vectorization_mode="sync"), N, ns, max(3, R // 2))
            rows.append((f"vector N={N} (steps/s)", "native", f"{native:.3g}", "sync DoubleWell-v0",
                         f"{sync[N]:.3g}", f"{native / sync[N]:.0f}x"))
        if N == 4096:
            rows.append((f"vector N={N} (steps/s)", "native", f"{native:.3g}", "sync DoubleWell-v0 N=256",
                         f"{sync[256]:.3g}", f"{native / sync[256]:.0f}x (target >= 100)"))
        if envpool is not None:
            def make_ep(N):
                return envpool.make_gymnasium("Pendulum-v1", num_envs=N, batch_size=N, seed=0)

            try:
                ep = vector_steps_per_s(make_ep, N, n, R, act_scale=2.0)
                rows.append((f"vector N={N} (steps/s)", "native", f"{native:.3g}", "EnvPool Pendulum-v1",
                             f"{ep:.3g}", f"{native / ep:.2f}x" + (" (target >= 2)" if N == 4096 else "")))
            except Exception as exc:  # pragma: no cover - EnvPool build differences
                rows.append((f"vector N={N}", "native", f"{native:.3g}", "EnvPool Pendulum-v1", "error", str(exc)[:40]))
        rows.append((f"vector N={N} (steps/s)", "native", f"{native:.3g}", "raw RK4 kernel (10 substeps)",
                     f"{ceiling:.3g}", f"{native / ceiling:.2f} of ceiling" + (" (target >= 0.5)" if N == 4096 else "")))
        rows.append(("", "", "", "raw kernel RK4 steps/s", f"{ceiling * 10:.3g}", ""))
        if N == 256:
            # domain randomization: per-env parameter rows (per-row RK4 kernel, generic powers)
            rnd = vector_steps_per_s(lambda N: DoubleWellVectorEnv(
                N, randomize={"mu": (0.2, 0.36), "p": (0.3, 1.0), "q": (2.3, 3.0)}), N, n, R)
            rows.append((f"vector N={N} (steps/s)", "randomized", f"{rnd:.3g}", "native, fixed params",
                         f"{native:.3g}", f"{rnd / native:.2f}x"))
    widths = [max(len(r[i]) for r in rows) for i in range(6)]
    head = ("measure", "ours", "value", "baseline", "value", "ratio")
    widths = [max(w, len(h)) for w, h in zip(widths, head)]
    line = "  ".join(h.ljust(w) for h, w in zip(head, widths))
    print(line)
    print("-" * len(line))
    for r in rows:
        print("  ".join(c.ljust(w) for c, w in zip(r, widths)))
    print(f"(medians of {R} repeats; EnvPool {'present' if envpool else 'not installed'})")


if __name__ == "__main__":
    main()
