"""Result containers of the chaos diagnostics' drivers (private): per-lane physical constants
(`LaneParams`, built by `lane_params`) and what a driver returns (`Run`).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from dwo_env.dynamics import power_mode
from dwo_env.params import FIELDS, OscillatorParams


@dataclasses.dataclass
class LaneParams:
    """Per-lane physical constants (arrays of length L) and the kernels' power modes."""

    alpha: np.ndarray
    p: np.ndarray
    q: np.ndarray
    delta: np.ndarray
    gamma: np.ndarray
    mu: np.ndarray
    omega: np.ndarray
    pm: int
    qm: int

    @property
    def n(self) -> int:
        return self.alpha.shape[0]

    @property
    def own_phase(self) -> bool:
        return not bool(np.all(self.omega == self.omega[0]))


def lane_params(params: OscillatorParams, n: int = 1, name: str | None = None, values=None) -> LaneParams:
    """``n`` lanes of ``params``, or one lane per ``values`` of the field ``name`` (validated)."""
    if name is None:
        cols = {f: np.full(n, getattr(params, f), dtype=np.float64) for f in FIELDS}
    else:
        if not isinstance(name, str) or name not in FIELDS:
            raise ValueError(f"name={name!r} is not an OscillatorParams field: allowed {FIELDS}")
        try:
            vals = np.asarray(values, dtype=np.float64)
        except (TypeError, ValueError):
            raise ValueError(f"values must be a 1-D array of numbers, got {values!r}") from None
        if vals.ndim != 1 or vals.size == 0:
            raise ValueError(f"values must be a non-empty 1-D array, got shape {vals.shape}")
        for val in vals:  # validates each value (ValueError names the field and its range)
            params.replace(**{name: float(val)})
        cols = {f: np.full(vals.size, getattr(params, f), dtype=np.float64) for f in FIELDS}
        cols[name] = vals.copy()
    p, q = cols["p"], cols["q"]
    pm = power_mode(float(p[0])) if np.all(p == p[0]) else 0
    qm = power_mode(float(q[0]) - 1.0) if np.all(q == q[0]) else 0
    return LaneParams(cols["alpha"], p, q, cols["delta"], cols["gamma"], cols["mu"], cols["omega"], pm, qm)


@dataclasses.dataclass
class Run:
    """What a driver returns (arrays over lanes; ``logs`` rows are renormalisations)."""

    logs: np.ndarray          # (n_logs, L) ln(d/d0) of the averaging window
    sx: np.ndarray            # (n_strobe, L) section samples
    sv: np.ndarray
    x_min: np.ndarray         # (L,) over the averaging window
    x_max: np.ndarray
    h: np.ndarray             # (L,) RK4 step
    n_avg_steps: int          # RK4 steps in the averaging window
    renorm_every: int
    x: np.ndarray             # (L,) final reference states
    v: np.ndarray
    u_rms: np.ndarray | None = None        # closed loop: RMS force over the averaging window
    at_limit: np.ndarray | None = None     # fraction of control steps with |a| >= 1 (clipped a)
    clipped: np.ndarray | None = None      # fraction with |a| > 1 before clipping
    u_abs_max: np.ndarray | None = None
    traj: np.ndarray | None = None         # (2, n_rec, L) states at every RK4 step (closed driver)
    u_traj: np.ndarray | None = None       # (n_rec, L) force held over each recorded step

    @property
    def lam(self) -> np.ndarray:
        """lambda_1 per lane: sum of ln(d/d0) over the averaging time.

        Each lane is summed on its own (pairwise, over a contiguous row), so a lane's value does
        not depend on how many lanes ran with it.
        """
        return np.ascontiguousarray(self.logs.T).sum(axis=1) / (self.n_avg_steps * self.h)

    def stderr(self, nblocks: int = 10) -> np.ndarray:
        """Batch-means standard error of lambda_1 per lane (``nblocks`` blocks of renormalisations).

        NaN when there are fewer than ``2*nblocks`` renormalisations. Blocks of one forcing period
        or more are close to independent for a chaotic attractor; for regular motion the
        increments are nearly constant and the error is tiny.
        """
        n = self.logs.shape[0]
        L = self.logs.shape[1]
        if n < 2 * nblocks:
            return np.full(L, np.nan)
        per = n // nblocks
        used = self.logs[: per * nblocks].reshape(nblocks, per, L)
        t_block = per * self.renorm_every * self.h
        lam_b = used.sum(axis=1) / t_block[None, :]
        return lam_b.std(axis=0, ddof=1) / math.sqrt(nblocks)

    def history(self) -> tuple[np.ndarray, np.ndarray]:
        """``(t, running)``: averaging time after each renormalisation and the running estimate."""
        n = self.logs.shape[0]
        steps = np.minimum((np.arange(n) + 1) * self.renorm_every, self.n_avg_steps)
        t = steps[:, None] * self.h[None, :]
        return t, np.cumsum(self.logs, axis=0) / t


def n_logs(n_avg_steps: int, R: int) -> int:
    """Rows of ``logs``: renormalisations recorded over ``n_avg_steps`` steps (every ``R`` steps
    and at the end, see `analysis._probe.renorm_slot`)."""
    return -(-n_avg_steps // R)
