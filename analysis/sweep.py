"""Chaos maps over one or two OscillatorParams fields, on this machine or on a Dask cluster.

    ds = chaos_map(P, {"mu": np.linspace(0, 0.5, 80), "omega": np.linspace(0.4, 2.0, 80)})
    ds = chaos_map(P, axes, client="tcp://scheduler:8786", store="maps/mu_omega.zarr")
    plot_map(ds, "lyapunov")           # with the Melnikov curve mu_c(omega) over it
    ds = xr.open_zarr("maps/mu_omega.zarr")   # the same Dataset (load_map: verified)

The map engine lives here; the store in [`analysis.map_store`][analysis.map_store], the plots in
[`analysis.map_plot`][analysis.map_plot], the task runner in [`analysis.runner`][analysis.runner] (``load_map``, ``params_of``
and ``plot_map`` are re-exported here).

Every grid point is one lane of the diagnostics' numba kernels (`analysis._lanes`): the
point's parameters are per-lane constants, every point restarts from the same initial condition
``(x0, v0)`` at t0 = 0 (the paper's convention, as [`analysis.bifurcation.lyapunov_sweep`][analysis.bifurcation.lyapunov_sweep]),
and one pass integrates the reference and its companion (Benettin/Wolf lambda_1) and records
the stroboscopic section ``t = kT`` of the ``periods`` averaged periods.

Engine
------
The grid (C order over the axes, first axis slowest) is cut into blocks of at most
``block_size`` consecutive points (whole rows of a 2-D grid, or pieces of one row:
[`analysis.map_store.BlockGrid`][analysis.map_store.BlockGrid]); a block is one call of the lanes kernel over all its
lanes (no Python per point or per step) followed by one batched 0-1 test kernel. Blocks are the
unit of work, run by [`analysis.runner.run_tasks`][analysis.runner.run_tasks]:

* local (``client=None``): blocks run one after the other, each kernel numba-parallel over
  sub-blocks of lanes (``prange``), with a tqdm bar over the points;
* Dask (``client=`` a ``distributed.Client`` or a scheduler address): each block is one task
  (the same function, serial numba by default: one core per task, so run one thread per core),
  results stream back with ``as_completed`` and are written as they arrive.

Lanes do not interact, the power modes (sqrt/integer fast paths) are chosen from the whole axes
and a point's forcing phase is its own whenever omega is an axis, so a point's numbers do not
depend on its block, on the block size or on the backend: local and Dask maps are bitwise equal.

Store and resume
----------------
With ``store=path`` (a zarr v3 directory, [`analysis.map_store`][analysis.map_store]) every finished block is
written at once: one chunk of each measure (2-D arrays over the grid, crc32c-sealed), then its
checksums (a keyed BLAKE2b digest per block and measure, bound to the block's position and the
map's fingerprint), then its chunk of the ``done`` mask. An interruption (Ctrl-C, a crash,
SIGKILL, ``max_blocks``) loses at most the blocks in flight; calling ``chaos_map`` again with the
same arguments verifies every block already written and skips those that verify. A missing,
truncated, corrupted (one flipped bit) or moved/swapped chunk fails verification: the block is
named in a RuntimeWarning and recomputed, never returned as data. The store's attributes hold
the map's settings and a ``fingerprint`` that includes the dwo_env version and a content
identity of the policy ([`policy_identity`][analysis.sweep.policy_identity]); a store made with other settings, another
policy or another dwo_env version is refused (``overwrite=True`` starts afresh).
[`load_map`][analysis.map_store.load_map] reads a store (complete or not) into the same Dataset, verified (damaged
blocks raise [`StoreDamageError`][analysis.map_store.StoreDamageError]), and ``xr.open_zarr(path)`` opens it as that Dataset
too (unverified, but a chunk that fails its crc32c does not decode).

A Dask worker that dies mid-map loses only the tasks it was running (and results not yet fetched):
the scheduler reruns them elsewhere (``distributed.scheduler.allowed-failures`` times, default 3).

Measures (definitions)
----------------------
``lyapunov``
    lambda_1 per unit time, two-trajectory renormalisation every ``renorm_every`` RK4 steps
    (default one period) over the ``periods`` averaged periods (as
    [`analysis.lyapunov.max_lyapunov`][analysis.lyapunov.max_lyapunov], same numbers point by point).
``lyapunov_stderr``
    Its batch-means standard error (10 blocks; NaN below 20 renormalisations).
``zero_one``
    K of the 0-1 test ([`analysis.zero_one.zero_one_test`][analysis.zero_one.zero_one_test], correlation method, ``n_c``
    frequencies from ``seed``) on the stroboscopic series x(kT) of the averaged periods (needs
    ``periods >= 50``), all points of a block in one call of
    [`analysis.zero_one.zero_one_batch`][analysis.zero_one.zero_one_batch] (the same implementation as ``zero_one_test``).
``well_occupancy``
    Fraction of the stroboscopic samples with x > 0 (in the right well's half-plane): 1 or 0 for
    an orbit that stays in one well, near 1/2 for cross-well chaos.
``melnikov_ratio``
    ``mu / mu_c`` with ``mu_c = dwo_env.melnikov.critical_amplitude`` at the point's alpha, p, q,
    delta, gamma, omega (analytic, no integration): > 1 where the Melnikov criterion allows a
    homoclinic tangle. NaN where mu_c is undefined (delta >= 0, gamma <= 0 or q <= 2: no
    homoclinic orbit); +inf for alpha = 0 and mu > 0 (mu_c = 0), NaN for alpha = mu = 0.
``x_min``, ``x_max``
    Extremes of x over every RK4 step of the averaged periods (the attractor's extent).
``u_rms``
    Closed loop only (``policy=``): RMS control force over the averaged periods.

A trajectory that escapes (becomes non-finite) gives NaN for its point (one warning per map).

Closed loop
-----------
With ``policy=`` (a policy callable or SB3 model, see [`dwo_env.policies`][dwo_env.policies]) every point runs
the closed-loop driver of [`analysis.lyapunov.max_lyapunov_batch`][analysis.lyapunov.max_lyapunov_batch] (zero-order hold as the
env, the policy acting on both trajectories, default ``d0 = 1e-4``). That driver takes one set of
parameters per call, so a block loops over its points in Python (one policy call per control
step per point): expect it to be orders of magnitude slower than the open loop. On Dask the
policy is pickled into every task. With ``store=`` the policy must have a content identity
(an SB3 model or torch module: its weights; a controller with ``describe()``: its gains;
[`dwo_env.policies.zero_policy`][dwo_env.policies.zero_policy]) or be named by ``policy_key=``: a plain callable (a
lambda, a closure) is refused, since two of them cannot be told apart.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import os
import warnings
from collections.abc import Mapping

import numpy as np
from numba import get_num_threads

import dwo_env
from dwo_env.defaults import STEPS_PER_PERIOD
from dwo_env.dynamics import power_mode
from dwo_env.melnikov import critical_amplitude
from dwo_env.params import FIELDS, OscillatorParams
from dwo_env.policies import zero_policy, as_policy

from ._checks import (MAX_SAMPLES, check_d0, check_float, check_int, check_params, check_samples,
                      check_schedule, check_stability)
from ._drivers import run_closed, run_open
from ._results import LaneParams
from .lyapunov import DEFAULT_D0_CLOSED, DEFAULT_D0_OPEN
from .map_plot import plot_map
from .map_store import (MEASURES, STORE_VERSION, BlockGrid, MapStore, StoreDamageError, build_dataset,
                        canon, load_map, params_of)
from .control import closed_loop_settings, settings_record
from .runner import connect, run_tasks
from .zero_one import zero_one_batch

__all__ = [
    "chaos_map",
    "load_map",
    "plot_map",
    "params_of",
    "policy_identity",
    "StoreDamageError",
    "MEASURES",
    "DEFAULT_MEASURES",
    "DEFAULT_BLOCK_SIZE",
]

DEFAULT_MEASURES = ("lyapunov", "zero_one", "melnikov_ratio", "well_occupancy")
#: Points per block (one kernel call; one Dask task; one zarr chunk per measure).
DEFAULT_BLOCK_SIZE = 512
_NEEDS_LYAP = {"lyapunov", "lyapunov_stderr"}
_NEEDS_STROBE = {"zero_one", "well_occupancy"}


# =========================================================================== policy identity
def _qualname(obj) -> str:
    inner = getattr(obj, "__wrapped__", obj)
    name = getattr(inner, "__qualname__", None) or type(inner).__qualname__
    return f"{getattr(inner, '__module__', None) or type(inner).__module__}.{name}"


def _hash_arrays(h, named) -> None:
    for name, t in named:
        if hasattr(t, "detach"):
            t = t.detach().cpu().numpy()
        a = np.ascontiguousarray(np.asarray(t))
        h.update(f"{name}|{a.dtype.str}|{a.shape}|".encode())
        h.update(a.tobytes())


def policy_identity(policy, key: str | None = None) -> dict | None:
    """A content identity of a closed-loop policy, or None when it cannot be known.

    Parameters
    ----------
    policy : callable or SB3-style model
        As ``chaos_map``'s ``policy=`` (adapters of [`dwo_env.policies`][dwo_env.policies] are unwrapped).
    key : str, optional
        A user-supplied identity (any string that changes whenever the policy does); used as is.

    Returns
    -------
    dict or None
        ``{"kind", "name", "sha256"}``: ``"weights"`` (sha256 over the names, dtypes, shapes and
        bytes of ``policy.policy.state_dict()`` or ``policy.state_dict()``: SB3 models and torch
        modules), ``"gains"`` (sha256 of the class and ``describe()``, plus ``params`` when it
        has them: the controllers of [`agents.controllers`][agents.controllers]), ``"zero"`` for
        [`dwo_env.policies.zero_policy`][dwo_env.policies.zero_policy], ``"key"`` for a user key. None for any other
        callable (two lambdas, or two closures of one factory, are indistinguishable by name).
    """
    name = _qualname(policy)
    if key is not None:
        if not isinstance(key, str) or not key:
            raise ValueError(f"policy_key={key!r}: allowed a non-empty string naming the policy")
        return {"kind": "key", "name": name, "key": key}
    inner = getattr(policy, "__wrapped__", policy)
    if inner is zero_policy:
        return {"kind": "zero", "name": name}
    h = hashlib.sha256(name.encode())
    sd = None
    for owner in (getattr(inner, "policy", None), inner):
        if owner is not None and callable(getattr(owner, "state_dict", None)):
            sd = owner.state_dict()
            break
    if sd is not None:
        _hash_arrays(h, sorted(sd.items()))
        return {"kind": "weights", "name": name, "sha256": h.hexdigest()}
    if callable(getattr(inner, "describe", None)):
        desc = {"describe": inner.describe()}
        par = getattr(inner, "params", None)
        if dataclasses.is_dataclass(par):
            desc["params"] = dataclasses.asdict(par)
        h.update(json.dumps(desc, sort_keys=True, default=repr).encode())
        return {"kind": "gains", "name": name, "sha256": h.hexdigest()}
    return None


# =========================================================================== the map's spec
@dataclasses.dataclass(frozen=True, eq=False)
class MapSpec:
    """Everything a block needs (picklable; sent with every Dask task)."""

    params: OscillatorParams
    dims: tuple
    values: tuple                 # one float64 array per dim
    measures: tuple
    x0: float
    v0: float
    transient: int
    periods: int
    spp: int
    d0: float
    R: int
    block_size: int
    gamma_equals_q: bool
    n_c: int
    zo_seed: int | None
    zo_tol: float
    policy: object = None
    control: object = None        # dwo_env.settings.EnvSettings (closed loop: closed_loop_settings)
    target_well: float = 1.0      # the closed loop's first commanded well (jump)
    policy_id: object = None      # policy_identity(policy, policy_key): dict or None

    @property
    def shape(self) -> tuple:
        return tuple(v.size for v in self.values)

    @property
    def grid(self) -> BlockGrid:
        return BlockGrid(self.shape, self.block_size)

    @property
    def n_points(self) -> int:
        return int(np.prod(self.shape))

    @property
    def n_blocks(self) -> int:
        return self.grid.n_blocks

    def block_range(self, b: int) -> tuple[int, int]:
        """Flat C-order point range of block ``b`` (see [`analysis.map_store.BlockGrid`][analysis.map_store.BlockGrid])."""
        return self.grid.range(b)

    def columns(self, lo: int, hi: int) -> dict:
        """Per-point values of all fields for the points ``lo..hi-1`` (flat C-order indices)."""
        idx = np.unravel_index(np.arange(lo, hi), self.shape)
        cols = {f: np.full(hi - lo, getattr(self.params, f), dtype=np.float64) for f in FIELDS}
        for d, vals, ix in zip(self.dims, self.values, idx):
            cols[d] = vals[ix].copy()
        if self.gamma_equals_q and "q" in self.dims:
            cols["gamma"] = cols["q"].copy()
        return cols

    def lanes(self, lo: int, hi: int) -> LaneParams:
        cols = self.columns(lo, hi)
        # Modes from the whole map, not the block: a point's arithmetic is then the same in any
        # block (pow path as soon as the exponent varies anywhere on the map).
        pm = 0 if "p" in self.dims else power_mode(self.params.p)
        qm = 0 if "q" in self.dims else power_mode(self.params.q - 1.0)
        return _Lanes(cols["alpha"], cols["p"], cols["q"], cols["delta"], cols["gamma"], cols["mu"],
                      cols["omega"], pm, qm, own="omega" in self.dims)

    def fingerprint(self) -> dict:
        """JSON-able settings that define the map (stored, compared on resume)."""
        pol = None
        if self.policy is not None:
            pol = self.policy_id if self.policy_id is not None else {
                "kind": "unkeyed", "name": _qualname(self.policy)}
        return {
            "version": STORE_VERSION,
            "dwo_env_version": dwo_env.__version__,  # read at call time
            "params": {f: getattr(self.params, f) for f in FIELDS},
            "dims": list(self.dims),
            "values": {d: [float(x) for x in v] for d, v in zip(self.dims, self.values)},
            "measures": list(self.measures),
            "x0": self.x0, "v0": self.v0,
            "transient_periods": self.transient, "periods": self.periods,
            "steps_per_period": self.spp, "d0": self.d0, "renorm_every": self.R,
            "block_size": self.block_size, "gamma_equals_q": self.gamma_equals_q,
            "zero_one": {"n_c": self.n_c, "seed": self.zo_seed, "tol": self.zo_tol},
            "policy": pol,
            "control": (settings_record(self.control, self.target_well)
                        if self.control is not None else None),
        }


@dataclasses.dataclass
class _Lanes(LaneParams):
    """LaneParams whose own-phase flag is set by the map (omega an axis), not by the block."""

    own: bool = False

    @property
    def own_phase(self) -> bool:
        return self.own


# =========================================================================== one block
def melnikov_ratio_of(cols: dict) -> np.ndarray:
    """``mu/mu_c`` for per-point field columns (see the module docstring for NaN/inf)."""
    n = cols["mu"].size
    muc = np.full(n, np.nan)
    key = np.stack([cols[f] for f in ("alpha", "p", "q", "delta", "gamma")], axis=1)
    uniq, inv = np.unique(key, axis=0, return_inverse=True)
    inv = inv.reshape(-1)
    for g, (al, p, q, de, ga) in enumerate(uniq):
        sel = inv == g
        try:
            P = OscillatorParams(alpha=al, p=p, q=q, delta=de, gamma=ga)
            muc[sel] = critical_amplitude(P, omega=cols["omega"][sel])
        except ValueError:
            pass  # no homoclinic orbit (delta >= 0, gamma <= 0, q <= 2): NaN
    with np.errstate(divide="ignore", invalid="ignore"):
        return cols["mu"] / muc


def compute_block(spec: MapSpec, b: int, parallel: bool = False) -> dict:
    """Measures of block ``b``: ``{measure: (n,) float64}`` plus ``"_nonfinite"`` (int)."""
    lo, hi = spec.block_range(b)
    n = hi - lo
    meas = set(spec.measures)
    out: dict = {}
    lyap = bool(meas & _NEEDS_LYAP)
    strobe = bool(meas & _NEEDS_STROBE)
    integrate = bool(meas - {"melnikov_ratio"})
    bad = np.zeros(n, dtype=bool)
    if integrate:
        x0 = np.full(n, spec.x0)
        v0 = np.full(n, spec.v0)
        if spec.policy is None:
            run = run_open(spec.lanes(lo, hi), x0, v0, transient=spec.transient,
                             periods=spec.periods, spp=spec.spp, lyap=lyap, d0=spec.d0, R=spec.R,
                             n_strobe=spec.periods if strobe else 0, progress=False,
                             parallel=bool(parallel))
            lam = run.lam if lyap else None
            err = run.stderr() if "lyapunov_stderr" in meas else None
            sx, xmin, xmax = run.sx, run.x_min, run.x_max
            urms = np.zeros(n)
            xf = run.x + run.v
        else:
            lam, err, sx, xmin, xmax, urms, xf = _closed_block(spec, lo, hi, lyap, strobe)
        bad = ~np.isfinite(xf)
        if "lyapunov" in meas:
            out["lyapunov"] = lam
        if "lyapunov_stderr" in meas:
            out["lyapunov_stderr"] = err
        if "zero_one" in meas:
            out["zero_one"] = zero_one_batch(sx, n_c=spec.n_c, seed=spec.zo_seed, tol=spec.zo_tol,
                                             parallel=parallel)
        if "well_occupancy" in meas:
            with np.errstate(invalid="ignore"):
                occ = np.mean(sx > 0.0, axis=0)
            occ[~np.all(np.isfinite(sx), axis=0)] = np.nan
            out["well_occupancy"] = occ
        if "x_min" in meas:
            out["x_min"] = xmin
        if "x_max" in meas:
            out["x_max"] = xmax
        if "u_rms" in meas:
            out["u_rms"] = urms
        for k in list(out):
            v = np.asarray(out[k], dtype=np.float64).copy()
            v[bad] = np.nan
            out[k] = v
    if "melnikov_ratio" in meas:
        out["melnikov_ratio"] = melnikov_ratio_of(spec.columns(lo, hi))
    out["_nonfinite"] = int(bad.sum())
    return out


def _closed_block(spec: MapSpec, lo: int, hi: int, lyap: bool, strobe: bool):
    """Closed loop: one run of the closed-loop driver per point (it takes one params set)."""
    pol = as_policy(spec.policy)
    cols = spec.columns(lo, hi)
    n = hi - lo
    lam = np.full(n, np.nan)
    err = np.full(n, np.nan)
    sx = np.zeros((spec.periods if strobe else 0, n))
    xmin, xmax, urms, xf = (np.full(n, np.nan) for _ in range(4))
    for i in range(n):
        P = OscillatorParams(**{f: cols[f][i] for f in FIELDS})
        r = run_closed(P, np.array([spec.x0]), np.array([spec.v0]), transient=spec.transient,
                         periods=spec.periods, spp=spec.spp, policy=pol, control=spec.control,
                         lyap=True, target_well=spec.target_well, d0=spec.d0, R=spec.R,
                         n_strobe=spec.periods if strobe else 0, progress=False)
        lam[i] = r.lam[0]
        err[i] = r.stderr()[0]
        if strobe:
            sx[:, i] = r.sx[:, 0]
        xmin[i], xmax[i], urms[i] = r.x_min[0], r.x_max[0], r.u_rms[0]
        xf[i] = r.x[0] + r.v[0]
    return lam, err, sx, xmin, xmax, urms, xf


# =========================================================================== validation
def _check_axes(params: OscillatorParams, axes, gamma_equals_q: bool):
    if not isinstance(axes, Mapping):
        raise ValueError(f"axes must be a dict {{field: values}} of one or two OscillatorParams "
                         f"fields, got {type(axes).__name__}")
    if not 1 <= len(axes) <= 2:
        raise ValueError(f"axes has {len(axes)} fields {list(axes)}: allowed one or two")
    dims, values = [], []
    for name, vals in axes.items():
        if name not in FIELDS:
            raise ValueError(f"unknown field {name!r} in axes: allowed OscillatorParams fields "
                             f"{FIELDS}")
        try:
            arr = np.asarray(vals, dtype=np.float64)
        except (TypeError, ValueError):
            raise ValueError(f"axis {name!r} must be a 1-D array of numbers, got {vals!r}") from None
        if arr.ndim == 0:
            arr = arr.reshape(1)
        if arr.ndim != 1:
            raise ValueError(f"axis {name!r} must be 1-D, got shape {arr.shape}")
        if arr.size == 0:
            raise ValueError(f"axis {name!r} is empty: give at least one value")
        for v in (arr.min(), arr.max()) if np.all(np.isfinite(arr)) else arr:
            params.replace(**{name: float(v)})   # ValueError names the field and its range
        if gamma_equals_q and name == "q":
            for v in (arr.min(), arr.max()):
                params.replace(q=float(v), gamma=float(v))
        dims.append(name)
        values.append(arr.copy())
    return tuple(dims), tuple(values)


def _check_measures(measures, closed: bool) -> tuple:
    if isinstance(measures, str):
        measures = (measures,)
    measures = tuple(measures)
    if not measures:
        raise ValueError(f"measures is empty: choose from {tuple(MEASURES)}")
    for m in measures:
        if m not in MEASURES:
            raise ValueError(f"unknown measure {m!r}: allowed {tuple(MEASURES)}")
    if len(set(measures)) != len(measures):
        raise ValueError(f"measures {measures} lists a measure twice")
    if "u_rms" in measures and not closed:
        raise ValueError("measure 'u_rms' needs a policy (closed loop)")
    return measures


def _make_spec(params, axes, measures, *, x0, v0, transient_periods, periods, steps_per_period,
               d0, renorm_every, block_size, gamma_equals_q, zero_one_n_c, zero_one_seed,
               zero_one_tol, policy, control, policy_key=None, store=None) -> MapSpec:
    check_params(params)
    gamma_equals_q = bool(gamma_equals_q)
    dims, values = _check_axes(params, axes, gamma_equals_q)
    closed = policy is not None
    measures = _check_measures(measures, closed)
    tr, n, spp, R = check_schedule(transient_periods, periods, steps_per_period, renorm_every)
    if "zero_one" in measures and n < 50:
        raise ValueError(f"periods={n}: the measure 'zero_one' needs periods >= 50 stroboscopic "
                         "samples (better >= 300)")
    x0 = check_float("x0", x0)
    v0 = check_float("v0", v0)
    n_points = int(np.prod([v.size for v in values]))
    check_samples(n_points, "the map", "axes (" + " x ".join(str(v.size) for v in values) + " points)")

    d0 = check_d0(d0, DEFAULT_D0_CLOSED if closed else DEFAULT_D0_OPEN)
    bs = check_int("block_size", DEFAULT_BLOCK_SIZE if block_size is None else block_size, 1,
                   MAX_BLOCK_SIZE)
    n_c = check_int("zero_one_n_c", zero_one_n_c, 1, MAX_ZERO_ONE_N_C)
    if "lyapunov" in measures or "lyapunov_stderr" in measures:
        check_samples(-(-n * spp // R) * min(bs, n_points), "a block's renormalisation history",
                      f"periods={n}, steps_per_period={spp}, renorm_every={R}, block_size={bs}")
    if "zero_one" in measures or "well_occupancy" in measures:
        check_samples(n * min(bs, n_points), "a block's sections", f"periods={n}, block_size={bs}")
    tol = check_float("zero_one_tol", zero_one_tol)
    zero_one_seed = _check_seed(zero_one_seed)
    ctl, target = None, 1.0
    pid = None
    if closed:
        as_policy(policy)  # validates
        pid = policy_identity(policy, policy_key)
        if pid is None and store is not None:
            raise ValueError(f"policy {_qualname(policy)} has no content identity (not an SB3 "
                             "model, a torch module or a controller with describe()), so a resumed "
                             "store could merge blocks of two different policies: pass "
                             "policy_key='...' (a string that changes whenever the policy does) "
                             "to use store=, or run without a store")
        ctl, target = closed_loop_settings(**dict(control or {}))
        if spp % ctl.control_steps_per_period:
            raise ValueError(f"steps_per_period={spp} must be a multiple of control_steps_per_period="
                             f"{ctl.control_steps_per_period} (whole RK4 steps per control interval)")
    elif control:
        raise ValueError("control settings are given but no policy: pass policy= for a closed loop")
    elif policy_key is not None:
        raise ValueError("policy_key is given but no policy: pass policy= for a closed loop")
    _check_grid_stability(params, dims, values, gamma_equals_q, spp, x0, v0,
                          ctl.u_max if ctl is not None else 0.0)
    return MapSpec(params=params, dims=dims, values=values, measures=measures, x0=x0, v0=v0,
                   transient=tr, periods=n, spp=spp, d0=d0, R=R, block_size=bs,
                   gamma_equals_q=gamma_equals_q, n_c=n_c, zo_seed=zero_one_seed, zo_tol=tol,
                   policy=policy, control=ctl, target_well=target, policy_id=pid)


#: Largest ``block_size`` (points per kernel call and zarr chunk).
MAX_BLOCK_SIZE = 10**6
#: Largest ``zero_one_n_c`` (frequencies of the 0-1 test).
MAX_ZERO_ONE_N_C = 10**4
#: Grids up to this many points get the stability check at every point; larger ones at every
#: value of each axis with the other axis at its extremes (the grid's edges).
STABILITY_EVERY_POINT = 4096


def _check_seed(seed):
    """``zero_one_seed``: None or an integer (a NumPy integer too: stored as a Python int)."""
    if seed is None:
        return None
    if isinstance(seed, (bool, np.bool_)) or not isinstance(seed, (int, np.integer)):
        raise ValueError(f"zero_one_seed={seed!r} must be None or an integer >= 0")
    if seed < 0:
        raise ValueError(f"zero_one_seed={seed!r} is out of range: allowed None or an integer >= 0")
    return int(seed)


def _check_grid_stability(params, dims, values, gamma_equals_q, spp, x0, v0, u_max) -> None:
    """The env's stability check (`analysis._checks.check_stability`) over the grid."""
    if len(dims) == 1:
        combos = [(float(a),) for a in np.unique(values[0])]
    else:
        u0, u1 = np.unique(values[0]), np.unique(values[1])
        if u0.size * u1.size <= STABILITY_EVERY_POINT:
            combos = [(float(a), float(b)) for a in u0 for b in u1]
        else:
            combos = [(float(a), float(b)) for a in u0 for b in (u1[0], u1[-1])] + \
                [(float(a), float(b)) for a in (u0[0], u0[-1]) for b in u1]
    for combo in combos:
        vals = dict(zip(dims, combo))
        if gamma_equals_q and "q" in vals:
            vals["gamma"] = vals["q"]
        P = params.replace(**vals)
        try:
            check_stability(P, spp, x0, v0, u_max=u_max)
        except ValueError as err:
            at = ", ".join(f"{k}={v!r}" for k, v in vals.items())
            raise ValueError(f"chaos_map at the grid point {at}: {err}") from None


# =========================================================================== public API
def chaos_map(params: OscillatorParams, axes: Mapping, measures=DEFAULT_MEASURES, *,
              x0: float = 0.45, v0: float = 0.1, transient_periods: int = 100, periods: int = 300,
              steps_per_period: int = STEPS_PER_PERIOD, d0: float | None = None, renorm_every: int | None = None,
              gamma_equals_q: bool = False, policy=None, control: dict | None = None,
              client=None, store=None, overwrite: bool = False, block_size: int | None = None,
              max_blocks: int | None = None, parallel: bool | None = None,
              zero_one_n_c: int = 100, zero_one_seed: int | None = 0, zero_one_tol: float = 1e-9,
              progress: bool = True, on_block=None, retries: int | None = None,
              policy_key: str | None = None):
    """Chaos measures on a grid of one or two OscillatorParams fields (local or Dask).

    Parameters
    ----------
    params : OscillatorParams
        The fixed constants (the axes override their fields).
    axes : dict {field: 1-D array}
        One or two fields (alpha, p, q, delta, gamma, mu, omega) and their values; the Dataset's
        dims follow the dict's order. Values are validated like the fields.
    measures : sequence of str
        From [`MEASURES`][analysis.sweep] (definitions in the module docstring); default lyapunov, zero_one,
        melnikov_ratio, well_occupancy.
    x0, v0 : float
        Initial condition at t0 = 0, the same for every point (default the paper's (0.45, 0.1)).
    transient_periods, periods, steps_per_period : int
        Forcing periods discarded (default 100) and averaged (default 300; also the length of
        the stroboscopic series), RK4 steps per period (default 200).
    d0, renorm_every
        Two-trajectory settings, as [`analysis.lyapunov.max_lyapunov_batch`][analysis.lyapunov.max_lyapunov_batch] (d0 default
        1e-8 open loop, 1e-4 closed loop; renormalisation every period).
    gamma_equals_q : bool
        When q is an axis, set gamma = q at every point (the paper's family) instead of holding
        ``params.gamma``.
    policy : callable or SB3 model, optional
        Closed loop (see the module docstring); ``control`` holds ``control_steps_per_period``,
        ``u_max``, ``task``, ``task_options`` as for ``max_lyapunov_batch``. Its content
        identity ([`policy_identity`][analysis.sweep.policy_identity]: SB3 weights, controller gains) is part of the map's
        fingerprint; with ``store=`` a policy without one needs ``policy_key``.
    policy_key : str, optional
        A name for ``policy`` that changes whenever the policy does (used instead of its content
        hash; required for a plain callable with ``store=``).
    client : distributed.Client or str, optional
        Dask backend: a client or a scheduler address. None runs here.
    store : path, optional
        zarr directory ([`analysis.map_store`][analysis.map_store]): results are written per block as they
        arrive, each block with its checksums, and a rerun resumes: blocks done and verified
        are skipped, damaged ones (missing, truncated, corrupted or moved chunks) are reported
        in a RuntimeWarning and recomputed. ``overwrite=True`` discards a store with other
        settings. ``xr.open_zarr(store)`` reads it as the returned Dataset.
    block_size : int, optional
        At most this many points per block (default [`DEFAULT_BLOCK_SIZE`][analysis.sweep]; a block is
        whole rows of a 2-D grid, or a piece of one row); part of the store's settings.
    max_blocks : int, optional
        Compute at most this many of the missing blocks, then return (a partial map; resume
        later with the same store).
    parallel : bool, optional
        numba ``prange`` inside a block; default True locally (when numba has > 1 thread), False
        on Dask (one core per task). Results are bitwise the same either way.
    zero_one_n_c, zero_one_seed, zero_one_tol
        0-1 test settings (``n_c``, ``seed``, ``tol`` of [`analysis.zero_one.zero_one_test`][analysis.zero_one.zero_one_test]).
    progress : bool
        tqdm bar over the points.
    on_block : callable, optional
        ``on_block(block, n_done, n_blocks)`` after each block is stored (monitoring).
    retries : int, optional
        Dask: reruns of a task that raised (worker deaths are retried by the scheduler anyway).

    Returns
    -------
    xarray.Dataset
        One variable per measure (float64, ``long_name``, ``units``, ``description``) with dims
        named after the axes and their values as coordinates (``long_name``, ``units``),
        ``done`` (uint8, 1 where the point's block is computed; ``flag_values``,
        ``flag_meanings``), and netCDF-safe attrs recording the settings
        (``dwo_env_version``, ``params_<field>`` for every field, schedule, 0-1 test and control
        settings, backend, ``complete``, ``fingerprint`` JSON).

    Raises
    ------
    ValueError
        Unknown field or measure, empty axis, out-of-range values, a store of another map (or
        of another policy, or written by another dwo_env version), a plain callable policy
        with ``store=`` and no ``policy_key``.
    """
    spec = _make_spec(params, axes, measures, x0=x0, v0=v0, transient_periods=transient_periods,
                      periods=periods, steps_per_period=steps_per_period, d0=d0,
                      renorm_every=renorm_every, block_size=block_size,
                      gamma_equals_q=gamma_equals_q, zero_one_n_c=zero_one_n_c,
                      zero_one_seed=zero_one_seed, zero_one_tol=zero_one_tol, policy=policy,
                      control=control, policy_key=policy_key, store=store)
    if max_blocks is not None:
        max_blocks = check_int("max_blocks", max_blocks, 0)
    cl, owned = connect(client)
    try:
        return _run_map(spec, cl, store, overwrite, max_blocks, parallel, progress, on_block, retries)
    finally:
        if owned:
            cl.close()


def _open_store(path, spec: MapSpec, overwrite: bool, backend: str):
    """The MapStore of ``spec`` at ``path`` (created, or opened, checked and verified) and its
    verified data and done mask; damaged blocks are reported and forgotten (recomputed)."""
    fp = spec.fingerprint()
    path = os.fspath(path)
    exists = os.path.isdir(path) and bool(os.listdir(path)) or os.path.isfile(path)
    if exists and not overwrite:
        # a non-empty path must be this map's store: MapStore.open refuses anything else (a
        # directory without a readable root zarr.json: StoreDamageError), never overwrites it
        st = MapStore.open(path, mode="r+")
        if canon(st.fp) != canon(fp):
            diff = sorted(k for k in set(st.fp) | set(fp) if canon(st.fp.get(k)) != canon(fp.get(k)))
            raise ValueError(f"store={path!r} holds a different map (settings differ in {diff}); "
                             "pass the same settings to resume, overwrite=True to start again, "
                             "or another path")
        layout = st.layout_damage()
        if layout:
            warnings.warn(f"store={path!r}: " + "; ".join(f"array {k!r} {v}" for k, v in sorted(layout.items()))
                          + ": recreated; the blocks it held are recomputed", RuntimeWarning,
                          stacklevel=4)
            st.repair_layout(layout)
        data, done, damaged = st.verify()
        if damaged:
            warnings.warn(f"store={path!r}: {len(damaged)} damaged block(s), recomputed: "
                          f"{st.describe_damage(damaged)}", RuntimeWarning, stacklevel=4)
            st.forget(damaged)
        return st, data, done
    st = MapStore.create(path, fp, backend)
    return st, None, np.zeros(spec.n_blocks, dtype=bool)


def _run_map(spec, client, store, overwrite, max_blocks, parallel, progress, on_block, retries):
    nb = spec.n_blocks
    backend = "dask" if client is not None else "local"
    data = {m: np.full(spec.n_points, np.nan) for m in spec.measures}
    st = None
    if store is not None:
        st, old, done = _open_store(store, spec, overwrite, backend)
        if old is not None:
            for m in spec.measures:
                data[m][:] = old[m]
    else:
        done = np.zeros(nb, dtype=bool)
    todo = [b for b in range(nb) if not done[b]]
    if max_blocks is not None:
        todo = todo[:max_blocks]
    if parallel is None:
        parallel = client is None and get_num_threads() > 1
    bar = None
    if progress:
        from tqdm.auto import tqdm  # lazy: progress bars only

        pts_done = sum(spec.block_range(b)[1] - spec.block_range(b)[0] for b in np.flatnonzero(done))
        bar = tqdm(total=spec.n_points, initial=pts_done, unit="pt", desc="chaos_map",
                   smoothing=0.1)
    nonfinite = [0]

    def on_result(i, res):
        b = todo[i]
        lo, hi = spec.block_range(b)
        for m in spec.measures:
            data[m][lo:hi] = res[m]
        if st is not None:
            st.write_block(b, res)
        done[b] = True
        nonfinite[0] += res["_nonfinite"]
        if bar is not None:
            bar.update(hi - lo)
        if on_block is not None:
            on_block(b, int(done.sum()), nb)

    try:
        run_tasks(compute_block, [(spec, b, bool(parallel)) for b in todo], client,
                  on_result=on_result, name="chaos_map-block", retries=retries)
    finally:
        if bar is not None:
            bar.close()
        if st is not None:
            st.finish(int(done.sum()), backend)
    if nonfinite[0]:
        warnings.warn(f"{nonfinite[0]} of {spec.n_points} points became non-finite (the trajectory "
                      "escaped); their measures are NaN", RuntimeWarning, stacklevel=3)
    return build_dataset(spec.fingerprint(), data, done, backend)
