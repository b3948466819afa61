"""Bitwise dumps of the env, the vector env, the SB3 adapter and the diagnostics.

A refactor that claims "behaviour unchanged" runs this before and after and compares::

    python scripts/dump_outputs.py --out before.npz          # on the old tree
    python scripts/dump_outputs.py --out after.npz           # on the new tree
    python scripts/dump_outputs.py --compare before.npz after.npz

``--compare`` prints every array that differs (with the first differing index and the largest
difference) and exits 1 if any does; equal means ``np.array_equal`` with NaN equal to NaN, and the
same dtype and shape. The cases cover the three damping regimes (p < 1, p = 1, p = 2, and the
integer/general exponent modes of q), both tasks, the observation options, the autoreset modes and
the open- and closed-loop diagnostics.
"""
from __future__ import annotations

import argparse
import sys

import numpy as np

PHYSICS = {
    "paper": dict(alpha=0.1, p=0.5, q=2.5, delta=-2.0, gamma=2.5, mu=0.24, omega=1.1),
    "viscous_q4": dict(alpha=0.1, p=1.0, q=4.0, delta=-1.0, gamma=1.0, mu=0.3, omega=1.2),
    "turbulent_q3": dict(alpha=0.2, p=2.0, q=3.0, delta=-1.5, gamma=2.0, mu=0.21, omega=1.0),
    "dry_q35": dict(alpha=0.05, p=0.1, q=3.5, delta=-2.0, gamma=2.5, mu=0.36, omega=1.1),
}


def _policy(n_act: int = 1):
    """A deterministic, state-dependent policy (saturates sometimes, so the clip is exercised)."""
    def pi(obs):
        obs = np.asarray(obs, dtype=np.float64)
        a = np.tanh(3.0 * obs[..., :1] - 2.0 * obs[..., 1:2]) * 1.3
        return a.astype(np.float32)
    return pi


def _env_case(out: dict, tag: str, steps: int = 300, **kw) -> None:
    import gymnasium as gym
    import dwo_env  # noqa: F401  (registers the IDs)
    env = gym.make("DoubleWell-v0", **kw)
    pi = _policy()
    obs, info = env.reset(seed=123)
    rec = {"obs": [obs], "rew": [], "term": [], "trunc": []}
    infos = {}
    for k in range(steps):
        a = pi(obs[None])[0]
        if k % 37 == 5:
            a = np.array([7.5], dtype=np.float32)        # out of range: clipped
        obs, r, te, tr, info = env.step(a)
        rec["obs"].append(obs)
        rec["rew"].append(r)
        rec["term"].append(te)
        rec["trunc"].append(tr)
        for key, val in info.items():
            if isinstance(val, (int, float, bool, np.number, np.bool_)):
                infos.setdefault(key, []).append(float(val))
        if te or tr:
            obs, info = env.reset(seed=k)
            rec["obs"].append(obs)
    for key, val in rec.items():
        out[f"env/{tag}/{key}"] = np.asarray(val)
    for key, val in infos.items():
        out[f"env/{tag}/info/{key}"] = np.asarray(val)
    env.close()


def _vector_case(out: dict, tag: str, num_envs: int = 16, steps: int = 200, **kw) -> None:
    import gymnasium as gym
    import dwo_env  # noqa: F401
    envs = gym.make_vec("DoubleWell-v0", num_envs=num_envs, vectorization_mode="vector_entry_point", **kw)
    pi = _policy()
    obs, info = envs.reset(seed=7)
    rows = {"obs": [obs], "rew": [], "term": [], "trunc": []}
    infos = {}
    for k in range(steps):
        a = pi(obs)
        a[k % num_envs] = 4.0
        obs, r, te, tr, info = envs.step(a)
        rows["obs"].append(obs)
        rows["rew"].append(r)
        rows["term"].append(te)
        rows["trunc"].append(tr)
        for key, val in info.items():
            if isinstance(val, np.ndarray) and val.dtype != object and not key.startswith("_"):
                infos.setdefault(key, []).append(np.array(val, dtype=np.float64))
    for key, val in rows.items():
        out[f"vec/{tag}/{key}"] = np.asarray(val)
    for key, val in infos.items():
        try:
            out[f"vec/{tag}/info/{key}"] = np.asarray(val)
        except ValueError:
            pass
    envs.close()


def _sb3_case(out: dict, tag: str, steps: int = 150, **kw) -> None:
    from dwo_env.vector_env import make_sb3_vec_env
    venv = make_sb3_vec_env(num_envs=8, seed=3, **kw)
    pi = _policy()
    obs = venv.reset()
    rows = {"obs": [obs], "rew": [], "done": []}
    for _ in range(steps):
        obs, r, done, infos = venv.step(pi(obs))
        rows["obs"].append(obs)
        rows["rew"].append(r)
        rows["done"].append(done)
    for key, val in rows.items():
        out[f"sb3/{tag}/{key}"] = np.asarray(val)
    venv.close()


def _batch(out: dict, key: str, lb) -> None:
    for name in ("lam", "stderr", "u_rms", "u_abs_max", "saturation", "clipped", "x_min", "x_max", "history"):
        val = getattr(lb, name, None)
        if val is not None:
            out[f"{key}/{name}"] = np.asarray(val)


def _diagnostics(out: dict, tag: str, phys: dict) -> None:
    from dwo_env import OscillatorParams, simulate
    from analysis.lyapunov import max_lyapunov_batch, lyapunov_spectrum
    from analysis.poincare import poincare_section
    from analysis.bifurcation import bifurcation_diagram
    from analysis.periodic_orbits import period_map, period_map_jacobian
    P = OscillatorParams(**phys)
    t, x, v = simulate(P, x0=0.45, v0=0.1, t_end=40.0, dt=0.01)
    out[f"diag/{tag}/simulate"] = np.stack([t, x, v])
    x0s = np.linspace(-1.0, 1.0, 5)
    v0s = np.linspace(0.3, -0.3, 5)
    for par in (False, True):
        lb = max_lyapunov_batch(P, x0s, v0s, 20, 60, progress=False, parallel=par)
        _batch(out, f"diag/{tag}/lyap_open_par{int(par)}", lb)
    lb = max_lyapunov_batch(P, x0s, v0s, 10, 30, policy=_policy(), progress=False)
    _batch(out, f"diag/{tag}/lyap_closed", lb)
    if phys["p"] >= 1.0:
        out[f"diag/{tag}/spectrum"] = np.asarray(lyapunov_spectrum(P, 0.45, 0.1, 20, 60))
    for par in (False, True):
        sec = poincare_section(P, x0s, v0s, 20, 30, progress=False, parallel=par)
        out[f"diag/{tag}/poincare_par{int(par)}"] = np.stack([sec.x, sec.v])
    sec = poincare_section(P, x0s, v0s, 10, 20, policy=_policy(), progress=False)
    out[f"diag/{tag}/poincare_closed"] = np.stack([sec.x, sec.v])
    bd = bifurcation_diagram(P, "mu", np.linspace(0.1, 0.4, 4), x0=0.45, v0=0.1, transient_periods=20,
                             periods=20, lyapunov=True, progress=False)
    for name in ("x", "v", "x_min", "x_max", "lyapunov"):
        if hasattr(bd, name):
            out[f"diag/{tag}/bif_{name}"] = np.asarray(getattr(bd, name), dtype=np.float64)
    z = np.array([[0.45, 0.1], [-0.8, 0.2]])
    out[f"diag/{tag}/period_map"] = np.asarray(period_map(P, z, 1))
    for i, part in enumerate(period_map_jacobian(P, z[0], 1)):
        out[f"diag/{tag}/period_map_jac{i}"] = np.asarray(part)


def dump(path: str) -> None:
    out: dict = {}
    for tag, phys in PHYSICS.items():
        _env_case(out, f"{tag}_suppress", task="suppress", **phys)
        _vector_case(out, f"{tag}_suppress", task="suppress", **phys)
        _diagnostics(out, tag, phys)
    _env_case(out, "jump", task="jump", mu=0.05, u_max=0.1)
    _env_case(out, "jump_paper", task="jump")
    _env_case(out, "shaped", task="suppress", shaping=True, effort_weight=0.5, max_periods=4.0)
    _env_case(out, "jump_shaped", task="jump", shaping=True, guide_weight=0.3, hold_effort_weight=0.2)
    _env_case(out, "randomized", task="suppress", randomize={"mu": (0.2, 0.3)}, observe_params=("mu",))
    _env_case(out, "bounded", task="suppress", x_bound=1.6, v_bound=1.2, init_x=1.2, init_v=0.8, mu=0.36)
    _vector_case(out, "jump", task="jump", mu=0.05)
    _vector_case(out, "jump_nextstep", task="jump", autoreset_mode="NextStep")
    _vector_case(out, "suppress_short", task="suppress", max_periods=3.0, shaping=True)
    _vector_case(out, "randomized", task="suppress", randomize={"mu": (0.2, 0.3)}, observe_params=("mu",))
    _vector_case(out, "bounded", task="suppress", x_bound=1.6, v_bound=1.2, init_x=1.2, init_v=0.8, mu=0.36)
    _sb3_case(out, "suppress", task="suppress")
    _sb3_case(out, "jump", task="jump")
    _optimal(out)
    np.savez_compressed(path, **out)
    print(f"wrote {len(out)} arrays to {path}")


def _optimal(out: dict) -> None:
    from dwo_env import OscillatorParams
    from analysis.optimal_control import min_time, Well, StateGrid
    P = OscillatorParams(mu=0.05)
    grid = StateGrid(-1.8, 1.8, -1.5, 1.5, 61, 61)
    vf = min_time(P, 0.1, target=Well(+1), grid=grid, horizon_periods=10)
    xs = np.linspace(-1.5, 1.5, 9)
    out["opt/periods"] = np.asarray(vf.periods(xs, 0.0 * xs, phase=0.0))


def compare(a_path: str, b_path: str) -> int:
    a, b = np.load(a_path), np.load(b_path)
    bad = 0
    for key in sorted(set(a.files) | set(b.files)):
        if key not in a.files or key not in b.files:
            print(f"MISSING {key}: only in {'before' if key in a.files else 'after'}")
            bad += 1
            continue
        x, y = a[key], b[key]
        if x.shape != y.shape or x.dtype != y.dtype:
            print(f"DIFF {key}: shape/dtype {x.shape} {x.dtype} vs {y.shape} {y.dtype}")
            bad += 1
        elif not np.array_equal(x, y, equal_nan=x.dtype.kind in "fc"):
            idx = np.argwhere(~((x == y) | (np.isnan(x) & np.isnan(y)) if x.dtype.kind in "fc" else x == y))
            diff = np.nanmax(np.abs(x.astype(np.float64) - y.astype(np.float64)))
            print(f"DIFF {key}: first at {tuple(idx[0])}, max |diff| {diff:.3g}")
            bad += 1
    n = len(set(a.files) | set(b.files))
    print(f"{n - bad} of {n} arrays bitwise equal")
    return 1 if bad else 0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0],
                                 formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    ap.add_argument("--out", default=None, help="write the dump to this .npz")
    ap.add_argument("--compare", nargs=2, default=None, metavar=("BEFORE", "AFTER"),
                    help="compare two dumps; exit 1 if any array differs")
    args = ap.parse_args(argv)
    if args.compare:
        return compare(*args.compare)
    if not args.out:
        ap.error("give --out PATH or --compare BEFORE AFTER")
    dump(args.out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
