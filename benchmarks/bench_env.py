"""Env throughput benchmark: prints one table, every ratio against a baseline measured in this run.

    python benchmarks/bench_env.py [--repeats 7] [--quick]

Rows: single-env ``step`` of DoubleWell-v0 vs Gymnasium's Pendulum-v1 (both through ``gym.make``
with its default wrappers, same loop, pre-drawn actions, timed in alternating blocks); the native vector env's env-steps/s
at N = 16, 256, 4096 vs ``gym.make_vec(..., vectorization_mode="sync")`` of DoubleWell-v0, vs
EnvPool's Pendulum-v1 (when EnvPool is installed), vs a bare batched RK4 kernel written here (the
ceiling, below) and, for information, vs the project's own batched kernel
(``dwo_env.dynamics.batch_kernel``); at N = 256 also the domain-randomized vector env (per-env
parameters drawn at each reset) against the fixed-parameter one; ``render()`` frames/s in
``rgb_array`` mode against the 30 frames/s target; the first env's creation
(``gym.make``, ``reset``, one ``step``) in a fresh interpreter from a warm numba cache, next to
the time of ``import dwo_env`` (``--first-env-only`` prints that row alone); the Fig. 5 sweep (``analysis.figures.fig5``:
lambda_1 and the bifurcation diagram over 201 mu values, at fewer periods than the paper's) vs the
bare kernel doing the same RK4 steps. Medians of ``--repeats`` runs; the two cores here are
shared and noisy. Ends with the three ratios of issue 11 and their targets.

The bare kernel (`bare_env_steps`, `bare_lanes`) is the same work at its limit:
``@njit(fastmath=True, cache=True)``, structure of arrays (x, v), the default physics with the
powers specialised (p = 0.5: damping ``copysign(sqrt|v|, v)``; q = 2.5: restoring
``x*sqrt|x|``), the forcing cosine computed once per RK4 stage time for the whole batch (all
trajectories share t), a zero-order-hold control per trajectory and env step, the env's
``settings.substeps`` RK4 steps of ``settings.h`` per env step; no observations, rewards,
termination, Lyapunov renormalisation or section records. It is checked against the project's
kernel before it is timed.
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np
from numba import njit


def _median_time(fn, repeats):
    ts = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t0)
    return float(np.median(ts))


def paired_single_step_us(n_steps, repeats):
    """``(DoubleWell-v0 us, Pendulum-v1 us, median ratio)`` per step, both through ``gym.make``,
    timed in alternating blocks of ``n_steps`` (``repeats`` pairs): the noise of the shared
    cores hits both alike, and the ratio is the median of the per-pair ratios."""
    import gymnasium as gym

    rng = np.random.default_rng(0)
    runs = {}
    for env_id, scale in (("DoubleWell-v0", 1.0), ("Pendulum-v1", 2.0)):
        env = gym.make(env_id)
        env.reset(seed=0)
        acts = (scale * rng.uniform(-1, 1, size=(n_steps, 1))).astype(np.float32)

        def run(step=env.step, reset=env.reset, acts=acts):
            for a in acts:
                _, _, term, trunc, _ = step(a)
                if term or trunc:
                    reset()

        run()  # warm-up (compilation, passive checker)
        runs[env_id] = run
    t_dw, t_pe = [], []
    for _ in range(repeats):
        for env_id, ts in (("DoubleWell-v0", t_dw), ("Pendulum-v1", t_pe)):
            t0 = time.perf_counter()
            runs[env_id]()
            ts.append(time.perf_counter() - t0)
    ratio = float(np.median(np.array(t_dw) / np.array(t_pe)))
    return float(np.median(t_dw)) / n_steps * 1e6, float(np.median(t_pe)) / n_steps * 1e6, ratio


_FIRST_ENV = (
    "import time; t0 = time.perf_counter(); import numpy as np, gymnasium as gym, dwo_env; "
    "t1 = time.perf_counter(); env = gym.make('DoubleWell-v0'); env.reset(seed=0); "
    "env.step(np.zeros(1, dtype=np.float32)); t2 = time.perf_counter(); print(t1 - t0, t2 - t1)")


def first_env_s(repeats):
    """``(import s, first env s)``: medians over fresh interpreters (subprocesses) of the time of
    ``import dwo_env`` (with NumPy and Gymnasium) and then of ``gym.make("DoubleWell-v0")``,
    ``reset`` and one ``step``, from a warm numba cache (one untimed run first compiles and
    caches every kernel it needs). The subprocesses inherit this environment (``PYTHONPATH``)."""
    import subprocess
    import sys

    def once():
        out = subprocess.run([sys.executable, "-c", _FIRST_ENV], check=True, capture_output=True,
                             text=True).stdout.split()
        return float(out[-2]), float(out[-1])

    once()  # warm the cache
    runs = np.array([once() for _ in range(repeats)])
    return float(np.median(runs[:, 0])), float(np.median(runs[:, 1]))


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


def project_kernel_steps_per_s(st, N, n_steps, repeats):
    """Env-steps/s of the project's batched RK4 kernel (``dynamics.batch_kernel``) alone."""
    from dwo_env import dynamics as d

    P = d.physics_record(st.params)
    k = d.batch_kernel(P["p_mode"][0], P["q_mode"][0])
    rng = np.random.default_rng(0)
    x, v = rng.uniform(-1, 1, N), rng.uniform(-1, 1, N)
    c, s, u = np.ones(N), np.zeros(N), np.zeros(N)

    def run():
        for _ in range(n_steps):
            k(x, v, c, s, u, st.h, st.substeps, P)

    run()
    return N * n_steps / _median_time(run, repeats)


# ------------------------------------------------------------------ the bare kernel (ceiling)
@njit(cache=True, inline="always")
def _bare_rk4(x, v, f1, f2, f4, h, alpha, delta, gamma):
    """One RK4 step, p = 0.5 and q = 2.5 specialised; ``f1, f2, f4`` = forcing + control at the
    stage times t, t + h/2, t + h."""
    hh = 0.5 * h
    k1x = v
    k1v = -alpha * math.copysign(math.sqrt(abs(v)), v) - delta * x - gamma * x * math.sqrt(abs(x)) + f1
    x2 = x + hh * k1x
    k2x = v + hh * k1v
    k2v = -alpha * math.copysign(math.sqrt(abs(k2x)), k2x) - delta * x2 - gamma * x2 * math.sqrt(abs(x2)) + f2
    x3 = x + hh * k2x
    k3x = v + hh * k2v
    k3v = -alpha * math.copysign(math.sqrt(abs(k3x)), k3x) - delta * x3 - gamma * x3 * math.sqrt(abs(x3)) + f2
    x4 = x + h * k3x
    k4x = v + h * k3v
    k4v = -alpha * math.copysign(math.sqrt(abs(k4x)), k4x) - delta * x4 - gamma * x4 * math.sqrt(abs(x4)) + f4
    h6 = h / 6.0
    return x + h6 * (k1x + 2.0 * (k2x + k3x) + k4x), v + h6 * (k1v + 2.0 * (k2v + k3v) + k4v)


def _make_bare(fastmath):
    # One body per kernel, compiled with and without fastmath: _bare_rk4 is inlined into the
    # numba IR of each, so it takes the caller's flags. The closure over ``fastmath`` keys the
    # on-disk cache apart (numba's cache key holds the code and closure values, not the flags).
    def bare_env_steps(x, v, u, t0, h, substeps, alpha, delta, gamma, mu, omega):
        _fast = fastmath  # noqa: F841 (part of the cache key)
        n_steps, N = u.shape
        for k in range(n_steps):
            for j in range(substeps):
                t = t0 + (k * substeps + j) * h
                c1 = mu * math.cos(omega * t)
                c2 = mu * math.cos(omega * (t + 0.5 * h))
                c4 = mu * math.cos(omega * (t + h))
                for i in range(N):
                    ui = u[k, i]
                    xi, vi = _bare_rk4(x[i], v[i], c1 + ui, c2 + ui, c4 + ui, h, alpha, delta,
                                       gamma)
                    x[i] = xi
                    v[i] = vi

    def bare_lanes(x, v, mu, n, h, alpha, delta, gamma, omega):
        _fast = fastmath  # noqa: F841
        N = x.shape[0]
        for k in range(n):
            t = k * h
            c1 = math.cos(omega * t)
            c2 = math.cos(omega * (t + 0.5 * h))
            c4 = math.cos(omega * (t + h))
            for i in range(N):
                m = mu[i]
                xi, vi = _bare_rk4(x[i], v[i], m * c1, m * c2, m * c4, h, alpha, delta, gamma)
                x[i] = xi
                v[i] = vi

    bare_env_steps.__doc__ = """``u.shape[0]`` env steps of all trajectories in place: ``substeps``
    RK4 steps each with the force ``u[k, i]`` held (zero-order hold); one shared time, cosines
    once per stage time."""
    bare_lanes.__doc__ = """``n`` RK4 steps (u = 0) of trajectories with their own forcing
    amplitude ``mu[i]`` from t = 0 (the lanes of a mu sweep); one shared time, cosines once per
    stage time."""
    jit = njit(fastmath=fastmath, cache=True)
    return jit(bare_env_steps), jit(bare_lanes)


bare_env_steps, bare_lanes = _make_bare(True)
# The same kernels without fastmath (IEEE arithmetic, the project's own rule: no FMA
# contraction or reassociation, so results are bitwise reproducible and NaN checks hold).
# Informative rows: they separate what fastmath buys from what the project's code costs.
bare_env_steps_ieee, bare_lanes_ieee = _make_bare(False)


def paired_env_vs_bare(st, N, n_steps, repeats):
    """Env-steps/s of the native vector env and of the bare kernels (fastmath and IEEE) at
    ``N``, measured interleaved (env, bare, bare IEEE, env, ...): the shared cores' load
    changes hit all alike. Returns medians ``(native, bare, bare_ieee)``."""
    from dwo_env.vector_env import DoubleWellVectorEnv

    envs = DoubleWellVectorEnv(N)
    envs.reset(seed=0)
    rng = np.random.default_rng(0)
    acts = rng.uniform(-1, 1, size=(n_steps, N, 1)).astype(np.float32)
    P = st.params
    x0, v0 = rng.uniform(-1, 1, N), rng.uniform(-1, 1, N)
    u = st.u_max * acts[:, :, 0].astype(np.float64)
    x, v = x0.copy(), v0.copy()

    def env_run():
        for a in acts:
            envs.step(a)

    def bare_run(kernel):
        x[:] = x0
        v[:] = v0
        kernel(x, v, u, 0.0, st.h, st.substeps, P.alpha, P.delta, P.gamma, P.mu, P.omega)

    env_run()
    bare_run(bare_env_steps)
    bare_run(bare_env_steps_ieee)
    te, tb, ti = [], [], []
    for _ in range(repeats):
        te.append(_median_time(env_run, 1))
        tb.append(_median_time(lambda: bare_run(bare_env_steps), 1))
        ti.append(_median_time(lambda: bare_run(bare_env_steps_ieee), 1))
    envs.close()
    w = N * n_steps
    return w / float(np.median(te)), w / float(np.median(tb)), w / float(np.median(ti))


def _check_bare(st):
    """The bare kernel must integrate what the project's kernel integrates (to rounding)."""
    from dwo_env import dynamics as d

    P = st.params
    if (P.p, P.q) != (0.5, 2.5):
        raise SystemExit(f"the bare kernel is specialised for p = 0.5, q = 2.5; the env has p = {P.p}, q = {P.q}")
    A = d.physics_record(P)
    rng = np.random.default_rng(1)
    N, n = 64, 20
    x, v = rng.uniform(-1.5, 1.5, N), rng.uniform(-1, 1, N)
    u = rng.uniform(-0.1, 0.1, (n, N))
    xb, vb = x.copy(), v.copy()
    bare_env_steps(xb, vb, u, 0.0, st.h, st.substeps, P.alpha, P.delta, P.gamma, P.mu, P.omega)
    c, s = np.ones(N), np.zeros(N)
    for k in range(n):
        d.rk4_batch(x, v, c, s, u[k].copy(), st.h, st.substeps, A)
    assert np.allclose(xb, x, rtol=0, atol=1e-9) and np.allclose(vb, v, rtol=0, atol=1e-9), \
        (np.abs(xb - x).max(), np.abs(vb - v).max())
    mu = np.linspace(0.0, 0.5, N)
    xl, vl = np.full(N, 0.45), np.full(N, 0.1)
    bare_lanes(xl, vl, mu, 200, P.period / 200, P.alpha, P.delta, P.gamma, P.omega)
    for i in (0, N // 2, N - 1):
        Ai = d.physics_record(P.replace(mu=float(mu[i])))
        xr, vr = np.array([0.45]), np.array([0.1])
        d.rk4_batch(xr, vr, np.ones(1), np.zeros(1), np.zeros(1), P.period / 200, 200, Ai)
        assert abs(xr[0] - xl[i]) < 1e-9 and abs(vr[0] - vl[i]) < 1e-9, (i, xr[0] - xl[i], vr[0] - vl[i])


def bare_steps_per_s(st, N, n_steps, repeats, kernel=None):
    """Env-steps/s of the bare kernel (all ``n_steps`` env steps in one call)."""
    kernel = bare_env_steps if kernel is None else kernel
    P = st.params
    rng = np.random.default_rng(0)
    x0, v0 = rng.uniform(-1, 1, N), rng.uniform(-1, 1, N)
    u = st.u_max * rng.uniform(-1, 1, (n_steps, N))
    x, v = x0.copy(), v0.copy()

    def run():
        x[:] = x0
        v[:] = v0
        kernel(x, v, u, 0.0, st.h, st.substeps, P.alpha, P.delta, P.gamma, P.mu, P.omega)

    run()
    return N * n_steps / _median_time(run, repeats)


def fig5_vs_bare(transient, periods, repeats):
    """Seconds of ``analysis.figures.fig5.compute`` (201 mu values, ``transient + periods``
    periods, 200 RK4 steps per period, lambda_1 on) and of the bare kernel doing its RK4 steps
    (2 trajectories per mu value), both on one numba thread; and the number of RK4 steps."""
    from numba import get_num_threads, set_num_threads

    from analysis.figures import fig5

    P = fig5.PARAMS
    spp = fig5.SPP
    mu2 = np.repeat(fig5.MU, 2)  # reference and perturbed trajectory of each lane
    n = (transient + periods) * spp
    x, v = np.empty(mu2.size), np.empty(mu2.size)

    def bare():
        x[:] = fig5.X0
        v[:] = fig5.V0
        bare_lanes(x, v, mu2, n, P.period / spp, P.alpha, P.delta, P.gamma, P.omega)

    def sweep():
        fig5.compute(transient=transient, periods=periods, progress=False)

    def bare_ieee():
        x[:] = fig5.X0
        v[:] = fig5.V0
        bare_lanes_ieee(x, v, mu2, n, P.period / spp, P.alpha, P.delta, P.gamma, P.omega)

    threads = get_num_threads()
    set_num_threads(1)  # serial, as the bare kernel (the sweep would use prange otherwise)
    try:
        sweep()
        bare()
        bare_ieee()
        ts, tb, ti = [], [], []
        for _ in range(repeats):  # interleaved: load changes on the shared cores hit both alike
            ts.append(_median_time(sweep, 1))
            tb.append(_median_time(bare, 1))
            ti.append(_median_time(bare_ieee, 1))
    finally:
        set_num_threads(threads)
    return float(np.median(ts)), float(np.median(tb)), mu2.size * n, float(np.median(ti))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--quick", action="store_true", help="fewer steps (smoke run)")
    ap.add_argument("--first-env-only", action="store_true",
                    help="only the first-env creation time from a warm cache (subprocesses)")
    args = ap.parse_args(argv)
    R = args.repeats
    t_imp, t_env = first_env_s(max(3, R))
    first_row = ("first env from a warm cache (s)", "make+reset+step", f"{t_env:.3f}",
                 "import dwo_env", f"{t_imp:.3f}", f"median of {max(3, R)} fresh interpreters")
    if args.first_env_only:
        print("  ".join(first_row))
        return
    q = 10 if args.quick else 1
    import gymnasium as gym

    import dwo_env  # noqa: F401
    from dwo_env.vector_env import DoubleWellVectorEnv

    st = DoubleWellVectorEnv(1).settings  # the env's defaults: physics, substeps, h, u_max
    _check_bare(st)
    rows = [first_row]
    t_dw, t_pe, r_single = paired_single_step_us(2000 // q, 10 * R)
    rows.append(("single env step (us)", "DoubleWell-v0", f"{t_dw:.2f}", "Pendulum-v1", f"{t_pe:.2f}",
                 f"{r_single:.2f}x time (target <= 0.25; paired)"))
    fps = render_fps(max(20, 300 // q), max(3, R // 2))
    rows.append(("render rgb_array (frames/s)", "DoubleWell-v0 step+render", f"{fps:.0f}",
                 "target", "30", f"{fps / 30:.1f}x target (>= 1)"))
    try:
        import envpool
    except ImportError:
        envpool = None
    sync = {}
    r_bare = ns_bare = None
    for N in (16, 256, 4096):
        n = max(20, (400000 // N) // q)
        if N == 4096:
            native, bare, bare_ieee = paired_env_vs_bare(st, N, n, R)
        else:
            native = vector_steps_per_s(lambda N: DoubleWellVectorEnv(N), N, n, R)
            bare = bare_steps_per_s(st, N, n, R)
        own = project_kernel_steps_per_s(st, N, n, R)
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
        rows.append((f"vector N={N} (steps/s)", "native", f"{native:.3g}",
                     f"bare RK4 kernel ({st.substeps} substeps)", f"{bare:.3g}",
                     f"{native / bare:.2f} of ceiling" + (" (target >= 0.5)" if N == 4096 else "")))
        ns_step = 1e9 / (bare * st.substeps)
        rows.append(("", "", "", "bare kernel ns/trajectory-RK4-step", f"{ns_step:.2f}", ""))
        rows.append(("", "", "", "project's batch_kernel (info)", f"{own:.3g}",
                     f"{native / own:.2f}; bare / project {bare / own:.2f}"))
        if N == 4096:
            r_bare, ns_bare = native / bare, ns_step
            rows.append(("", "", "", "bare kernel, IEEE (no fastmath)", f"{bare_ieee:.3g}",
                         f"{native / bare_ieee:.2f} (info)"))
        if N == 256:
            # domain randomization: per-env parameter rows (per-row RK4 kernel, generic powers)
            rnd = vector_steps_per_s(lambda N: DoubleWellVectorEnv(
                N, randomize={"mu": (0.2, 0.36), "p": (0.3, 1.0), "q": (2.3, 3.0)}), N, n, R)
            rows.append((f"vector N={N} (steps/s)", "randomized", f"{rnd:.3g}", "native, fixed params",
                         f"{native:.3g}", f"{rnd / native:.2f}x"))
    tr5, per5 = (3, 12) if args.quick else (30, 150)
    t_f5, t_f5_bare, steps_f5, t_f5_ieee = fig5_vs_bare(tr5, per5, max(3, R // 2))
    r_f5 = t_f5 / t_f5_bare
    rows.append((f"Fig. 5 sweep, 201 mu x {tr5}+{per5} periods (s)", "fig5.compute, 1 thread", f"{t_f5:.3f}",
                 "bare RK4 kernel, same steps", f"{t_f5_bare:.3f}", f"{r_f5:.2f}x time (target <= 1.1)"))
    rows.append(("", f"{t_f5 / steps_f5 * 1e9:.2f} ns/RK4 step", "", f"{steps_f5:.3g} RK4 steps",
                 f"{t_f5_bare / steps_f5 * 1e9:.2f} ns/step", ""))
    rows.append(("", "", "", "bare kernel, IEEE (no fastmath)", f"{t_f5_ieee:.3f}",
                 f"{t_f5 / t_f5_ieee:.2f}x time (info)"))
    widths = [max(len(r[i]) for r in rows) for i in range(6)]
    head = ("measure", "ours", "value", "baseline", "value", "ratio")
    widths = [max(w, len(h)) for w, h in zip(widths, head)]
    line = "  ".join(h.ljust(w) for h, w in zip(head, widths))
    print(line)
    print("-" * len(line))
    for r in rows:
        print("  ".join(c.ljust(w) for c, w in zip(r, widths)))
    print(f"(medians of {R} repeats; EnvPool {'present' if envpool else 'not installed'}; "
          f"physics {st.params}, {st.substeps} RK4 substeps of h = {st.h:.5g})")
    print()
    print("issue 11 ratios:")
    print(f"  1. native vector env / bare RK4 kernel, env-steps/s at N=4096: {r_bare:.2f} (target >= 0.5); "
          f"bare kernel {ns_bare:.2f} ns per trajectory-RK4-step")
    print(f"  2. single env step, DoubleWell-v0 / Pendulum-v1 time: {r_single:.2f} (target <= 0.25)")
    print(f"  3. Fig. 5 sweep / bare RK4 kernel, time: {r_f5:.2f} (target <= 1.1)")


if __name__ == "__main__":
    main()
