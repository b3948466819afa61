"""Classical controllers for DoubleWell-v0, behind the kit's policy protocol and SB3's ``predict``.

Every controller is a callable ``a = ctrl(obs)`` on a batch ``obs[n, obs_dim]`` returning the
normalized action ``a[n, 1]`` in [-1, 1] (the env applies ``u = u_max*a``), and has SB3's
``predict(observation, state=None, episode_start=None, deterministic=True) -> (actions, state)``
so ``stable_baselines3.common.evaluation.evaluate_policy`` scores it like an RL agent. The force a
controller wants is clipped to ``u_max``; ``saturation`` reports the fraction of clipped calls.

Observation layouts (see [`dwo_env.tasks`][dwo_env.tasks]): suppress ``[x, v, cos, sin, x(t-T), v(t-T)]``,
jump ``[x, v, cos, sin, target]``.

Controllers
-----------
* [`ZeroControl`][agents.controllers.ZeroControl]
* [`MelnikovCancellation`][agents.controllers.MelnikovCancellation]: ``u = -(mu - (1 - margin)*mu_c) cos(omega t)`` (open loop); it
  lowers the effective forcing to ``(1 - margin)*mu_c``, so the uncontrolled Melnikov margin
  ``|I1|(mu_eff - mu_c)`` becomes negative for margin > 0.
* [`ResonantHarmonic`][agents.controllers.ResonantHarmonic]: Chacon-type weak harmonic ``u = eps*cos(k*omega*t + phi)``
  (k = 2, 3: computable from the observed phase), tuned by [`ResonantHarmonic.tune`][agents.controllers.ResonantHarmonic.tune] on the
  controlled Melnikov function (smallest eps with a negative margin).
* [`DelayedFeedback`][agents.controllers.DelayedFeedback]: Pyragas ``u = K (x(t-T) - x) + Kv (v(t-T) - v)``.
* [`LinearFeedback`][agents.controllers.LinearFeedback]: ``u = -kp (x - w*x_b) - kd v`` toward the well bottom ``w*x_b``.
* [`EnergyPump`][agents.controllers.EnergyPump] (jump): pump energy ``u = u_max sgn(v)`` until the barrier is crossed
  toward the commanded well, then brake ``u = -u_max sgn(v)`` until captured, then hold (PD,
  or coast: u = 0).
* [`CoastingHold`][agents.controllers.CoastingHold] (jump): any jump policy with u = 0 once captured (a deployment layer).
* [`OGY`][agents.controllers.OGY] (suppress): Ott-Grebogi-Yorke control of an unstable periodic orbit, in its
  per-control-interval form (periodic LQR along the orbit), switched on only near the orbit:
  non-invasive, the force vanishes once the orbit is reached.
* [`OGYLock`][agents.controllers.OGYLock] (suppress): any policy far from the orbit, the OGY law near it.
"""

from __future__ import annotations

import math

import numpy as np

from analysis.optimal_control import OrbitNeighbourhood, Well, hold_time, slice_of, min_time, min_cost
from analysis.periodic_orbits import find_periodic_orbits, refine_orbit, orbit_linearization
from dwo_env import OscillatorParams
from dwo_env.defaults import CONTROL_STEPS_PER_PERIOD, SUBSTEPS, U_MAX
from dwo_env.melnikov import critical_amplitude, melnikov_margin
from dwo_env.policies import as_policy

from .evaluate import evaluate
from .lqr import periodic_lqr
from .selection import MIN_SUCCESS, select_best, selection_key
from .train import HYPERPARAMS_DIR

__all__ = [
    "branch_law",
    "Controller",
    "ZeroControl",
    "MelnikovCancellation",
    "ResonantHarmonic",
    "DelayedFeedback",
    "LinearFeedback",
    "EnergyPump",
    "CoastingHold",
    "OGY",
    "OGYLock",
    "MinimumTime",
    "MinimumEffort",
    "upo_locks",
    "lock_spec",
    "locks_from_spec",
    "tuned_ogy",
    "build_agent",
]


#: The costs by which the OGY tunings rank the candidates that capture enough starts
#: ([`agents.selection.select_best`][agents.selection.select_best]): median total effort, then median capture time.
TUNING_COSTS = ("effort_median", "capture_time_median")


class Controller:
    """Base class: subclasses implement ``force(obs) -> u[n]`` in physical units."""

    tasks = ("suppress", "jump")

    def __init__(self, u_max: float):
        if not (isinstance(u_max, (int, float)) and math.isfinite(u_max) and u_max > 0):
            raise ValueError(f"u_max={u_max!r} is out of range: allowed u_max > 0")
        self.u_max = float(u_max)
        self.n_calls = 0
        self.n_saturated = 0

    def force(self, obs: np.ndarray) -> np.ndarray:  # pragma: no cover - abstract
        raise NotImplementedError

    @property
    def saturation(self) -> float:
        """Fraction of (per-env) calls whose force was clipped to ``u_max``."""
        return self.n_saturated / self.n_calls if self.n_calls else 0.0

    def reset_stats(self):
        self.n_calls = 0
        self.n_saturated = 0

    def __call__(self, obs) -> np.ndarray:
        obs = np.asarray(obs, dtype=np.float64)
        if obs.ndim != 2:
            raise ValueError(f"obs must have shape (n, obs_dim), got {obs.shape}")
        u = np.asarray(self.force(obs), dtype=np.float64).reshape(len(obs))
        a = u / self.u_max
        sat = np.abs(a) > 1.0
        self.n_calls += len(a)
        self.n_saturated += int(sat.sum())
        return np.clip(a, -1.0, 1.0)[:, None].astype(np.float32)

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        """SB3's ``PolicyPredictor.predict``: a single obs gives shape (1,), a batch (n, 1)."""
        obs = np.asarray(observation)
        if obs.ndim == 1:
            return self(obs[None])[0], state
        return self(obs), state

    def __repr__(self):
        fields = ", ".join(f"{k}={v:.4g}" if isinstance(v, float) else f"{k}={v!r}"
                           for k, v in self.describe().items())
        return f"{type(self).__name__}({fields})"

    def describe(self) -> dict:
        return {"u_max": self.u_max}


class ZeroControl(Controller):
    """u = 0."""

    def __init__(self, u_max: float = U_MAX):
        super().__init__(u_max)

    def force(self, obs):
        return np.zeros(len(obs))


class MelnikovCancellation(Controller):
    """Open-loop cancellation ``u = -(mu - (1 - margin)*mu_c) cos(omega t)``.

    ``margin > 0`` leaves the effective forcing ``(1 - margin)*mu_c`` below the Melnikov threshold;
    ``margin < 0`` is a partial cancellation (above it: the tangle persists to first order, but the
    motion may still settle on a regular attractor).
    """

    tasks = ("suppress",)

    def __init__(self, params: OscillatorParams, u_max: float, margin: float = 0.0):
        super().__init__(u_max)

        if not (-1.0 < margin < 1.0):
            raise ValueError(f"margin={margin!r} is out of range: allowed -1 < margin < 1 "
                             "(negative: partial cancellation, effective forcing above mu_c)")
        self.params = params
        self.margin = float(margin)
        self.mu_c = float(critical_amplitude(params))
        self.amplitude = max(params.mu - (1.0 - margin) * self.mu_c, 0.0)

    def force(self, obs):
        return -self.amplitude * obs[:, 2]

    def state_time_policy(self):
        """The same control as ``u = policy(x, v, t)`` (for [`dwo_env.melnikov.controlled_melnikov`][dwo_env.melnikov.controlled_melnikov])."""
        w, A = self.params.omega, self.amplitude
        return lambda x, v, t: np.broadcast_to(-A * np.cos(w * np.asarray(t)), np.shape(x))

    def describe(self):
        return {"u_max": self.u_max, "margin": self.margin, "amplitude": self.amplitude}


def _harmonic(obs, k: int, phi: float):
    """cos(k*theta + phi) from (cos theta, sin theta) = obs[:, 2:4] (k = 1, 2, 3)."""
    c, s = obs[:, 2], obs[:, 3]
    if k == 1:
        ck, sk = c, s
    elif k == 2:
        ck, sk = c * c - s * s, 2 * c * s
    elif k == 3:
        ck, sk = c * (4 * c * c - 3), s * (3 - 4 * s * s)
    else:
        raise ValueError(f"k={k!r}: allowed 1, 2 or 3")
    return ck * math.cos(phi) - sk * math.sin(phi)


class ResonantHarmonic(Controller):
    """Chacon-type weak harmonic ``u = eps*cos(k*omega*t + phi)``, open loop."""

    tasks = ("suppress",)

    def __init__(self, params: OscillatorParams, u_max: float, eps: float, phi: float, k: int = 2):
        super().__init__(u_max)
        if k not in (1, 2, 3):
            raise ValueError(f"k={k!r} is out of range: allowed 1, 2 or 3")
        self.params, self.eps, self.phi, self.k = params, float(eps), float(phi), int(k)

    def force(self, obs):
        return self.eps * _harmonic(obs, self.k, self.phi)

    def state_time_policy(self):
        w, e, p, k = self.params.omega, self.eps, self.phi, self.k
        return lambda x, v, t: np.broadcast_to(e * np.cos(k * w * np.asarray(t) + p), np.shape(x))

    @classmethod
    def tune(cls, params: OscillatorParams, u_max: float, k: int = 2, *, n_phi: int = 48,
             eps_max: float | None = None, margin: float = 0.0):
        """Smallest ``eps`` (and its phase) whose controlled Melnikov margin is below ``-margin*|M0|``.

        Scans ``phi`` on a grid, and for each the amplitude on a geometric grid then by bisection
        on [`dwo_env.melnikov.melnikov_margin`][dwo_env.melnikov.melnikov_margin] (both homoclinic branches). Returns the
        controller (``eps`` = inf if no amplitude up to ``eps_max`` (default ``2*mu``) works).

        What it finds here: at resonance (k = 1) the optimum is anti-phase, ``eps = mu - mu_c``
        (the cancellation controller). Even harmonics (k = 2) never work: the two branches'
        Melnikov functions get the harmonic's contribution with opposite signs. Odd
        superharmonics (k = 3) need ``eps ~ (mu - mu_c)|I1(omega)|/|I1(3 omega)|``, far above
        mu, because ``I1`` decays exponentially in frequency; subharmonics cannot lower every
        peak of the omega-periodic Melnikov function.
        """
        eps_max = 2.0 * params.mu if eps_max is None else eps_max
        m0 = abs(melnikov_margin(params))
        target = -margin * m0

        def margin_of(eps, phi):
            pol = cls(params, u_max, eps, phi, k).state_time_policy()
            return melnikov_margin(params, pol, n_t0=128)

        # the margin is not monotone in eps (over-cancelling flips the sign of the effective
        # forcing): scan a grid for the first negative margin, then bisect below it
        grid = np.concatenate([[0.0], np.geomspace(1e-3 * eps_max, eps_max, 40)])
        best = (math.inf, 0.0)
        for phi in np.linspace(0, 2 * np.pi, n_phi, endpoint=False):
            hit = next((i for i, e in enumerate(grid[1:], 1) if e < best[0] and margin_of(e, phi) < target), None)
            if hit is None:
                continue
            lo, hi = grid[hit - 1], grid[hit]
            for _ in range(30):
                mid = 0.5 * (lo + hi)
                if margin_of(mid, phi) < target:
                    hi = mid
                else:
                    lo = mid
            if hi < best[0]:
                best = (hi, float(phi))
        return cls(params, u_max, best[0], best[1], k)

    def describe(self):
        return {"u_max": self.u_max, "eps": self.eps, "phi": self.phi, "k": self.k}


class DelayedFeedback(Controller):
    """Pyragas delayed feedback ``u = K (x(t-T) - x) + Kv (v(t-T) - v)`` (suppress obs)."""

    tasks = ("suppress",)

    def __init__(self, u_max: float, K: float, Kv: float = 0.0):
        super().__init__(u_max)
        self.K, self.Kv = float(K), float(Kv)

    def force(self, obs):
        return self.K * (obs[:, 4] - obs[:, 0]) + self.Kv * (obs[:, 5] - obs[:, 1])

    def describe(self):
        return {"u_max": self.u_max, "K": self.K, "Kv": self.Kv}


class LinearFeedback(Controller):
    """PD toward a well bottom: ``u = -kp (x - well*x_b) - kd v``."""

    def __init__(self, params: OscillatorParams, u_max: float, kp: float = 0.5, kd: float = 0.5,
                 well: int = 1):
        super().__init__(u_max)
        if well not in (-1, 1):
            raise ValueError(f"well={well!r}: allowed -1 or +1")
        self.x_b = params.well_bottom
        self.kp, self.kd, self.well = float(kp), float(kd), int(well)

    def force(self, obs):
        return -self.kp * (obs[:, 0] - self.well * self.x_b) - self.kd * obs[:, 1]

    def describe(self):
        return {"u_max": self.u_max, "kp": self.kp, "kd": self.kd, "well": self.well}


class EnergyPump(Controller):
    """Energy pumping toward the commanded well (jump obs ``[x, v, cos, sin, target]``).

    * wrong well: ``u = u_max sgn(v)`` (dH/dt = v*u > 0 from the control) until the trajectory
      crosses x = 0 toward the target;
    * target side with ``H > H_capture``: brake, ``u = -u_max sgn(v)``;
    * captured (``H <= H_capture``): ``hold="pd"`` (default) ``u = -kp (x - target*x_b) - kd v``;
      ``hold="coast"``: u = 0 (in the regular one-well regime the forcing alone keeps the
      oscillator in the well, so holding is free; with the default ``H_capture = -0.01`` of
      the coasting variant it also switches faster, as it keeps the energy the PD hold damps).
    """

    tasks = ("jump",)

    def __init__(self, params: OscillatorParams, u_max: float, H_capture: float | None = None,
                 kp: float = 0.5, kd: float = 0.5, hold: str = "pd"):
        super().__init__(u_max)
        if hold not in ("pd", "coast"):
            raise ValueError(f"hold={hold!r}: allowed 'pd' or 'coast'")
        self.params = params
        self.x_b = params.well_bottom
        V_b = float(params.potential(self.x_b))
        if H_capture is None:
            H_capture = 0.5 * V_b if hold == "pd" else -0.01
        self.H_capture = float(H_capture)
        self.hold = hold
        self.kp, self.kd = (float(kp), float(kd)) if hold == "pd" else (0.0, 0.0)

    def force(self, obs):
        x, v, target = obs[:, 0], obs[:, 1], obs[:, 4]
        H = self.params.energy(x, v)
        sv = np.where(v >= 0, 1.0, -1.0)
        pump = self.u_max * sv
        brake = -self.u_max * sv
        hold = -self.kp * (x - target * self.x_b) - self.kd * v
        right_side = x * target > 0
        return np.where(~right_side, pump, np.where(H > self.H_capture, brake, hold))

    def describe(self):
        return {"u_max": self.u_max, "H_capture": self.H_capture, "hold": self.hold, "kp": self.kp,
                "kd": self.kd}


class CoastingHold(Controller):
    """A jump policy with a coasting hold: ``policy``'s action, except u = 0 once captured.

    Wraps any jump policy (SB3 model, controller, callable on ``obs[n, 5]``). When the state is
    captured in the commanded well below ``H_hold`` (``sgn x = target`` and ``H(x, v) <
    H_hold``) the force is 0; otherwise the wrapped policy acts. In the regular one-well regime
    the forcing alone keeps a captured oscillator in its well, so this removes the effort RL
    agents keep spending on holding (the effort term is ~1e-3 of the return's scale and drowns in
    the value estimates' error; see docs/agents.md). A deployment layer, not a trained behaviour:
    tables report the bare agent next to it.
    """

    tasks = ("jump",)

    def __init__(self, policy, params: OscillatorParams, u_max: float, H_hold: float = -0.01):
        super().__init__(u_max)

        if not (math.isfinite(H_hold) and H_hold < 0):
            raise ValueError(f"H_hold={H_hold!r} is out of range: allowed H_hold < 0 (below the barrier)")
        self.policy = as_policy(policy)
        self.params = params
        self.H_hold = float(H_hold)

    def force(self, obs):
        a = np.asarray(self.policy(obs.astype(np.float32)), dtype=np.float64).reshape(len(obs))
        a = np.clip(a, -1.0, 1.0)  # the env's clipping; saturation is the wrapped policy's
        x, v, target = obs[:, 0], obs[:, 1], obs[:, 4]
        hold = (x * target > 0) & (self.params.energy(x, v) < self.H_hold)
        return np.where(hold, 0.0, self.u_max * a)

    def describe(self):
        return {"u_max": self.u_max, "H_hold": self.H_hold}


class OGY(Controller):
    """OGY chaos control of an unstable periodic orbit (UPO), per control interval.

    Ott, Grebogi and Yorke (PRL 64, 1196, 1990) stabilise a UPO embedded in the chaotic attractor
    by small parameter perturbations computed from the linearised map near the orbit; far from
    it the control is off and the chaotic motion itself brings the state close (ergodicity).
    Here the map is linearised per control interval of the env (the force is held over each,
    as the env applies it): ``dz_{j+1} = A_j dz_j + B_j u_j`` along the orbit
    ([`analysis.periodic_orbits.orbit_linearization`][analysis.periodic_orbits.orbit_linearization]), and the gains ``K_j`` are the periodic
    LQR's ([`agents.lqr.periodic_lqr`][agents.lqr.periodic_lqr], weights ``Q = I``, ``R``); large ``R``
    gives the minimum-energy stabilising law. The control law at each env step is

    * ``j``: the interval whose start phase is nearest the observed phase ``atan2(sin, cos)``,
      and of the orbit's ``period`` branches at that phase the nearest one;
    * ``dz = (x, v) - ref_j``; if ``|dz| < radius``: ``u = -K_j dz``, else ``u = 0``;
    * ``saturate="off"`` (OGY's rule): ``u = 0`` when ``|u| > u_max`` (the linear law is not
      trusted there); ``"clip"``: the env clips it.

    On the orbit ``dz = 0`` and so ``u = 0``: the controller is non-invasive. The orbit and the
    env must share the RK4 grid (``orbit.steps_per_period = control_steps_per_period*substeps``)
    and the section phase is the env's phase at the control-step grid (``t0 = 0`` resets).
    Stateless: it works on batches and in the closed-loop diagnostics.
    """

    tasks = ("suppress",)

    def __init__(self, params: OscillatorParams, u_max: float, orbit, *, radius: float = 0.1,
                 R: float = 100.0, control_steps_per_period: int = CONTROL_STEPS_PER_PERIOD,
                 saturate: str = "off"):
        super().__init__(u_max)

        if orbit.params != params:
            raise ValueError("orbit was found for other parameters than params")
        if not (math.isfinite(radius) and radius > 0):
            raise ValueError(f"radius={radius!r} is out of range: allowed radius > 0")
        if saturate not in ("off", "clip"):
            raise ValueError(f"saturate={saturate!r}: allowed 'off' or 'clip'")
        self.params, self.orbit = params, orbit
        self.radius, self.R, self.saturate = float(radius), float(R), saturate
        self.m = int(control_steps_per_period)
        self.ref, self.A, self.B = orbit_linearization(orbit, self.m)
        self.K = periodic_lqr(self.A, self.B, 1.0, self.R)
        # per-branch tables: (period, m, ...) so branch b at interval j0 is index b*m + j0
        k = orbit.period
        self._ref = self.ref.reshape(k, self.m, 2)
        self._K = self.K.reshape(k, self.m, 2)
        self._table = (self._ref, self._K, np.zeros(k), np.full(k, self.radius ** 2),
                       np.full(k, saturate == "off"))

    def closed_loop_multipliers(self) -> np.ndarray:
        """Eigenvalues of the controlled map over the orbit's period, ``prod_j (A_j - B_j K_j)``."""
        M = np.eye(2)
        for a, b, kk in zip(self.A, self.B, self.K):
            M = (a - np.outer(b, kk)) @ M
        ev = np.linalg.eigvals(M)
        return ev[np.argsort(-np.abs(ev))]

    def _interval(self, obs):
        theta = np.arctan2(obs[:, 3], obs[:, 2]) - self.orbit.phase
        return np.rint(np.mod(theta, 2 * np.pi) * self.m / (2 * np.pi)).astype(np.int64) % self.m

    def deviation(self, obs):
        """``(dz, j, b)``: deviation from the nearest branch of the orbit at the observed phase."""
        j = self._interval(obs)
        z = obs[:, :2]
        d = z[:, None, :] - self._ref[:, j, :].transpose(1, 0, 2)  # (n, period, 2)
        b = np.argmin(np.einsum("nkd,nkd->nk", d, d), axis=1)
        dz = d[np.arange(len(obs)), b]
        return dz, j, b

    def law(self, obs) -> tuple[np.ndarray, np.ndarray]:
        """``(u, near)``: the control law's force and whether the state is in the orbit's
        neighbourhood (rows of float64 ``obs``). ``u = -K_j dz`` where near (0 where
        ``saturate="off"`` and ``|u| > u_max``), else 0 ([`branch_law`][agents.controllers.branch_law]
        over this orbit's branches)."""
        return branch_law(obs, self._interval(obs), *self._table, self.u_max)

    def table(self):
        """This law's branch table for [`branch_law`][agents.controllers.branch_law]: ``(ref, K,
        lock, r2, off)``, the orbit's points and gains per branch and control interval
        ``(period, m, 2)``, and per branch the lock index (0), the squared radius and whether
        an out-of-range force is switched off (built once, at construction)."""
        return self._table

    def force(self, obs):
        return self.law(obs)[0]

    def near(self, obs) -> np.ndarray:
        """Rows within the controller's neighbourhood of the orbit (where it acts): the
        neighbourhood test of [`law`][agents.controllers.OGY.law] (its branch table's squared
        radius, [`branch_law`][agents.controllers.branch_law]), the one rule."""
        return self.law(np.asarray(obs, dtype=np.float64))[1]

    def describe(self):
        return {"u_max": self.u_max, "period": self.orbit.period, "x0": float(self.orbit.points[0, 0]),
                "v0": float(self.orbit.points[0, 1]), "radius": self.radius, "R": self.R,
                "saturate": self.saturate}

    @classmethod
    def tune(cls, params: OscillatorParams, u_max: float, *, env_kwargs: dict | None = None,
             orbits=None, max_period: int = 2, radii=(0.02, 0.03, 0.05, 0.1, 0.2), Rs=(10.0, 1000.0),
             screen=(0.1, 1000.0), keep: int = 3, n: int = 32, periods: float = 500, seed: int = 0,
             min_success: float = MIN_SUCCESS, progress: bool = True, return_rows: bool = False):
        """The best-tuned OGY controller: orbit, neighbourhood and gains.

        The unstable orbits of period <= ``max_period`` (from
        [`analysis.periodic_orbits.find_periodic_orbits`][analysis.periodic_orbits.find_periodic_orbits] unless ``orbits`` is given) are
        screened at ``(radius, R) = screen``; the ``keep`` best of them then get the full grid
        ``radii x Rs``. Every candidate is scored by [`agents.evaluate.evaluate`][agents.evaluate.evaluate] on the same
        starts, horizon and closed loop as the Pyragas tuning
        ([`agents.tuning.tune_delayed_feedback`][agents.tuning.tune_delayed_feedback]; the Lyapunov diagnostic is skipped: the
        criterion is capture). The screen and the winner follow the kit's selection rule
        ([`agents.selection.select_best`][agents.selection.select_best] with success ``captured`` and
        costs [`TUNING_COSTS`][agents.controllers]): the smallest median total effort among those
        that capture (period <= 6, ``|u| <= 1e-4`` to the end) at least ``min_success`` of the
        starts (ties: the shorter median capture time), else the highest capture fraction (ties:
        the same costs). ``rows`` (with ``return_rows``) holds every candidate's metrics.
        """
        kw = {"mu": params.mu, **dict(env_kwargs or {}), "u_max": u_max}
        cps = int(kw.get("control_steps_per_period", CONTROL_STEPS_PER_PERIOD))
        spp = cps * int(kw.get("substeps", SUBSTEPS))
        if orbits is None:
            orbits = [o for o in find_periodic_orbits(params, max_period, steps_per_period=spp)
                      if not o.stable]
        rows = []

        def score(o, r, R):
            ctrl = cls(params, u_max, o, radius=r, R=R, control_steps_per_period=cps)
            res = evaluate(ctrl, "suppress", env_kwargs=kw, name=repr(ctrl), n=n, periods=periods,
                           seed=seed, lyapunov=False)
            rows.append({**res.metrics, "controller": ctrl, "orbit": o, "radius": r, "R": R})
            return rows[-1]

        rank = selection_key("captured", TUNING_COSTS, min_success)

        bar = None
        if progress:
            from tqdm.auto import tqdm  # lazy: progress bars only

            bar = tqdm(total=len(orbits) + keep * len(radii) * len(Rs), desc="OGY tuning")
        screened = []
        for o in orbits:
            screened.append(score(o, *screen))
            bar and bar.update()
        best_orbits = [r["orbit"] for r in sorted(screened, key=rank)[:keep]]
        for o in best_orbits:
            for r in radii:
                for R in Rs:
                    if (r, R) != tuple(screen):
                        score(o, r, R)
                    bar and bar.update()
        bar and bar.close()
        best = select_best(rows, "captured", TUNING_COSTS, min_success)
        return (best["controller"], rows) if return_rows else best["controller"]


def branch_law(obs, j, ref, K, lock, r2, off, u_max):
    """The OGY law over a stack of orbit branches: ``(u, near)`` for rows of float64 ``obs`` at
    control intervals ``j``.

    ``ref, K`` (branches, m, 2): each branch's point and gain at every control interval;
    ``lock`` (branches,): its lock's index (the priority: the lowest index whose neighbourhood
    holds the state acts, then its nearest branch); ``r2``: its squared radius; ``off``: whether
    a force beyond ``u_max`` is switched off (else it is left for the env to clip). ``u = -K_j dz``
    for the deviation ``dz`` from the acting branch, 0 where no neighbourhood holds the state.
    One lock's table ([`OGY.table`][agents.controllers.OGY.table]) gives [`OGY.law`][agents.controllers.OGY.law];
    the stacked tables of several give [`OGYLock.lock_force`][agents.controllers.OGYLock.lock_force].
    """
    d = obs[:, None, :2] - ref[:, j, :].transpose(1, 0, 2)          # (n, branches, 2)
    d2 = np.einsum("nbd,nbd->nb", d, d)
    key = np.where(d2 < r2, lock + d2 / (2.0 * r2), np.inf)
    b = np.argmin(key, axis=1)
    rows = np.arange(len(obs))
    near = np.isfinite(key[rows, b])
    u = -np.einsum("nd,nd->n", K[b, j], d[rows, b])
    u = np.where(off[b] & (np.abs(u) > u_max), 0.0, u)
    return np.where(near, u, 0.0), near


class OGYLock(Controller):
    """A suppress policy combined with OGY locks: inside the neighbourhood of one of the locks'
    orbits that lock's law acts (the first one in ``locks`` whose neighbourhood holds the state),
    elsewhere ``policy``'s action (a learned approach that brings the state near a UPO, then the
    linear lock whose force vanishes on the orbit). ``policy=None``: u = 0 away from the orbits
    (OGY on several orbits at once)."""

    tasks = ("suppress",)

    def __init__(self, policy, locks):
        locks = [locks] if isinstance(locks, OGY) else list(locks)
        if not locks or not all(isinstance(o, OGY) for o in locks):
            raise ValueError("locks must be an OGY controller or a non-empty list of them")
        if len({(o.m, o.orbit.phase, o.u_max) for o in locks}) != 1:
            raise ValueError("locks must share control_steps_per_period, section phase and u_max")
        super().__init__(locks[0].u_max)

        self.policy = as_policy(policy)
        self.locks = locks
        # every lock's branch table stacked (lock index = priority), so one call serves them all
        tables = [o.table() for o in locks]
        ref, K, _, r2, off = (np.concatenate([t[i] for t in tables]) for i in range(5))
        lock = np.concatenate([np.full(o.orbit.period, float(i)) for i, o in enumerate(locks)])
        self._table = (ref, K, lock, r2, off)

    def lock_force(self, obs):
        """``(u, near)``: the acting lock's force and whether any lock's neighbourhood holds the
        state (rows of ``obs``); u = 0 where none does. The acting lock is the first in
        ``locks`` whose neighbourhood holds the state; its force is its own
        [`OGY.law`][agents.controllers.OGY.law] ([`branch_law`][agents.controllers.branch_law]
        over every lock's branches at once)."""
        obs = np.asarray(obs, dtype=np.float64)
        return branch_law(obs, self.locks[0]._interval(obs), *self._table, self.u_max)

    def force(self, obs):
        u_lock, near = self.lock_force(obs)
        if self.policy is None or near.all():
            return u_lock
        a = np.asarray(self.policy(obs.astype(np.float32)), dtype=np.float64).reshape(len(obs))
        return np.where(near, u_lock, self.u_max * np.clip(a, -1.0, 1.0))

    def describe(self):
        return {"u_max": self.u_max, "locks": [o.describe() for o in self.locks],
                "policy": type(self.policy).__name__ if self.policy is not None else None}

    @classmethod
    def tune(cls, params: OscillatorParams, u_max: float, *, env_kwargs: dict | None = None,
             radii=(0.02, 0.03, 0.04, 0.05, 0.1), R: float = 1000.0, max_period: int = 2,
             orbits=None, n: int = 32, periods: float = 500, seed: int = 0,
             min_success: float = MIN_SUCCESS, progress: bool = True, return_rows: bool = False):
        """OGY on every UPO of period <= ``max_period`` at once (``policy=None``), the common
        radius tuned by the rule of [`OGY.tune`][agents.controllers.OGY.tune]
        ([`agents.selection.select_best`][agents.selection.select_best], success ``captured``, costs
        [`TUNING_COSTS`][agents.controllers]): the smallest median effort among the radii that
        capture at least ``min_success`` of the starts (ties: shorter capture time), else the
        highest capture fraction (ties: the same costs)."""
        kw = {"mu": params.mu, **dict(env_kwargs or {}), "u_max": u_max}
        cps = int(kw.get("control_steps_per_period", CONTROL_STEPS_PER_PERIOD))
        if orbits is None:
            orbits = find_periodic_orbits(params, max_period,
                                          steps_per_period=cps * int(kw.get("substeps", SUBSTEPS)))
        rows = []
        it = radii
        if progress:
            from tqdm.auto import tqdm  # lazy: progress bars only

            it = tqdm(radii, desc="multi-orbit OGY tuning")
        for r in it:
            ctrl = cls(None, upo_locks(params, u_max, radius=r, R=R, orbits=orbits,
                                       control_steps_per_period=cps))
            res = evaluate(ctrl, "suppress", env_kwargs=kw, name=f"OGY all UPOs r={r}", n=n,
                           periods=periods, seed=seed, lyapunov=False)
            rows.append({**res.metrics, "controller": ctrl, "radius": r})
        best = select_best(rows, "captured", TUNING_COSTS, min_success)
        return (best["controller"], rows) if return_rows else best["controller"]



class _DPController(Controller):
    """Shared by `MinimumTime` and `MinimumEffort`: the dynamic-programming
    feedback of `analysis.optimal_control` on the env's control grid.

    * ``task="jump"``: one value function per well, to the states of the commanded well
      (``obs[:, 4]``) that can be held for ``hold_periods`` (``Well(sign, hold_periods)``); from
      such a state the hold policy keeps it there (the largest hold time; ties: the smallest
      ``|u|``, so u = 0 wherever the well holds by itself).
    * ``task="suppress"``: targeting of the neighbourhoods (``target_radius``) of the unstable
      periodic orbits that the OGY ``locks`` stabilise, then the locks
      (`OGYLock` with the DP feedback as its approach): the force vanishes once captured.
      Default locks: the tuned OGY on every UPO of period <= 2
      (`agents.noninvasive.tuned_ogy` ``"all_upos"``).
    """

    tasks = ("suppress", "jump")

    def __init__(self, params: OscillatorParams, u_max: float, task: str, *, grid=None, levels=None,
                 horizon_periods: float = 50.0, control_steps_per_period: int = CONTROL_STEPS_PER_PERIOD,
                 substeps: int = SUBSTEPS, hold_periods: float = 10.0, locks=None,
                 target_radius: float | None = None):
        super().__init__(u_max)
        if task not in ("jump", "suppress"):
            raise ValueError(f"task={task!r}: allowed 'jump' or 'suppress'")

        self.params, self.task = params, task
        self.m = int(control_steps_per_period)
        kw = dict(grid=grid, horizon_periods=horizon_periods, control_steps_per_period=self.m,
                  substeps=substeps)
        if levels is not None:
            kw["levels"] = levels
        if task == "jump":
            self.hold_periods = float(hold_periods)
            self.value = {s: self._solve(params, u_max, Well(s, hold_periods=self.hold_periods), kw)
                          for s in (1, -1)}
            self.holds = {s: self.value[s].hold or hold_time(params, u_max, Well(s), **kw)
                          for s in (1, -1)}
            self.lock = None
        else:
            if locks is None:

                locks = tuned_ogy(params, u_max, "all_upos", control_steps_per_period=self.m,
                                  substeps=substeps).locks
            locks = [locks] if isinstance(locks, OGY) else list(locks)
            r = min(o.radius for o in locks) if target_radius is None else float(target_radius)
            self.target = OrbitNeighbourhood([o.orbit for o in locks], r)
            self.value = {0: self._solve(params, u_max, self.target, kw)}
            self.lock = OGYLock(self.value[0].policy, locks)

    def _solve(self, params, u_max, target, kw):  # pragma: no cover - abstract
        raise NotImplementedError

    def force(self, obs):
        if self.lock is not None:
            return self.lock.force(obs)

        obs = np.asarray(obs, dtype=np.float64)
        x, v, target = obs[:, 0], obs[:, 1], obs[:, 4]
        k = slice_of(np.arctan2(obs[:, 3], obs[:, 2]), self.m)
        a = np.zeros(len(obs))
        for s in (1, -1):
            rows = np.flatnonzero(np.sign(target) == s)
            if rows.size == 0:
                continue
            vf, hold = self.value[s], self.holds[s]
            xs, vs, ks = x[rows], v[rows], k[rows]
            # one hold lookahead gives both the hold policy's level and whether the state can be
            # held (the min-time target of Well(s, hold_periods)); the others reach for it
            j, steps = hold.best_level(xs, vs, ks)
            reach = steps < hold.cap - 1e-9
            if reach.any():
                j[reach] = vf.best_level(xs[reach], vs[reach], ks[reach])[0]
            a[rows] = vf.control.levels[j].astype(np.float32)
        return self.u_max * a

    def periods(self, x, v, phase=0.0, target: int = 1):
        """The value function's prediction: periods to reach (and be able to hold) the commanded
        well ``target`` (jump), or a lock's neighbourhood (suppress)."""
        return self.value[target if self.task == "jump" else 0].periods(x, v, phase)

    def describe(self):
        vf = next(iter(self.value.values()))
        g = vf.grid
        return {"u_max": self.u_max, "task": self.task, "grid": f"{g.nx}x{g.nv}",
                "levels": int(vf.control.levels.size)}


class MinimumTime(_DPController):
    """The minimum-time controller of a task on the env's control grid (dynamic programming,
    `analysis.optimal_control.min_time`): the kit's yardstick for how fast a policy can
    switch wells (``task="jump"``: reach the commanded well, then hold it) or approach the
    unstable orbits (``task="suppress"``: targeting, then the OGY locks). See
    `_DPController` for the composition; ``levels`` default -1, 0, +1 (bang-off-bang)."""

    def _solve(self, params, u_max, target, kw):
        return min_time(params, u_max, target, **kw)


class MinimumEffort(_DPController):
    """The minimum of ``int u^2 dt + effort_weight * t`` to the task's target
    (`analysis.optimal_control.min_cost`), then the same hold or locks as
    `MinimumTime`: one point of the effort-time frontier per ``effort_weight``."""

    def __init__(self, params: OscillatorParams, u_max: float, effort_weight: float,
                 task: str = "suppress", **kwargs):
        self.effort_weight = float(effort_weight)
        super().__init__(params, u_max, task, **kwargs)

    def _solve(self, params, u_max, target, kw):
        return min_cost(params, u_max, target, effort_weight=self.effort_weight, **kw)

    def describe(self):
        return {**super().describe(), "effort_weight": self.effort_weight}


# ------------------------------------------------------- OGY locks: construction and specs
def upo_locks(params: OscillatorParams, u_max: float, *, max_period: int = 2, radius: float = 0.1,
              R: float = 1000.0, control_steps_per_period: int = CONTROL_STEPS_PER_PERIOD,
              substeps: int = SUBSTEPS, orbits=None) -> list[OGY]:
    """OGY locks on every unstable periodic orbit of period <= ``max_period`` (the stroboscopic
    map's, [`analysis.periodic_orbits.find_periodic_orbits`][analysis.periodic_orbits.find_periodic_orbits]), leading multiplier first
    (the least unstable orbits get priority where neighbourhoods overlap)."""
    if orbits is None:
        orbits = find_periodic_orbits(params, max_period,
                                      steps_per_period=control_steps_per_period * substeps)
    ups = sorted((o for o in orbits if not o.stable), key=lambda o: float(np.abs(o.multipliers[0])))
    return [OGY(params, u_max, o, radius=radius, R=R, control_steps_per_period=control_steps_per_period)
            for o in ups]


def lock_spec(locks: list[OGY]) -> list[dict]:
    """A JSON-able description of the locks (orbit points, gains' settings) for a model card."""
    return [{"period": o.orbit.period, "phase": o.orbit.phase, "steps_per_period": o.orbit.steps_per_period,
             "point": [float(o.orbit.points[0, 0]), float(o.orbit.points[0, 1])], "radius": o.radius,
             "R": o.R, "saturate": o.saturate, "control_steps_per_period": o.m} for o in locks]


def locks_from_spec(params: OscillatorParams, u_max: float, spec: list[dict]) -> list[OGY]:
    """Rebuild the locks of [`lock_spec`][agents.controllers.lock_spec] (each orbit re-converged by Newton from its point)."""
    out = []
    for s in spec:
        orbit = refine_orbit(params, s["point"], s["period"], phase=s["phase"],
                             steps_per_period=s["steps_per_period"])
        out.append(OGY(params, u_max, orbit, radius=s["radius"], R=s["R"], saturate=s["saturate"],
                       control_steps_per_period=s["control_steps_per_period"]))
    return out


def tuned_ogy(params: OscillatorParams, u_max: float, which: str = "single", *,
              control_steps_per_period: int = CONTROL_STEPS_PER_PERIOD, substeps: int = SUBSTEPS):
    """The tuned OGY of ``agents/hyperparams/ogy.yml``: ``"single"`` ([`OGY.tune`][agents.controllers.OGY.tune]'s orbit,
    radius and gains) or ``"all_upos"`` ([`OGYLock.tune`][agents.controllers.OGYLock.tune]: every UPO of period <= 2).

    The settings were tuned at mu = 0.24; at other parameters the single orbit is continued by
    Newton from the stored point (a ValueError if it does not converge: tune anew with
    [`OGY.tune`][agents.controllers.OGY.tune]) and ``all_upos`` finds the orbits at the given parameters.
    """
    import yaml  # lazy: an optional extra, needed only here

    cfg = yaml.safe_load((HYPERPARAMS_DIR / "ogy.yml").read_text())["DoubleWell-v0"]
    spp = control_steps_per_period * substeps
    if which == "single":
        s = cfg["single"]
        orbit = refine_orbit(params, s["point"], s["period"], steps_per_period=spp)
        return OGY(params, u_max, orbit, radius=s["radius"], R=s["R"], saturate=s["saturate"],
                   control_steps_per_period=control_steps_per_period)
    if which == "all_upos":
        a = cfg["all_upos"]
        return OGYLock(None, upo_locks(params, u_max, max_period=a["max_period"], radius=a["radius"],
                                       R=a["R"], control_steps_per_period=control_steps_per_period,
                                       substeps=substeps))
    raise ValueError(f"which={which!r}: allowed 'single' or 'all_upos'")


def build_agent(model, params: OscillatorParams, u_max: float, locks_spec: list[dict]) -> OGYLock:
    """The deployable agent: ``model``'s approach with the locks of ``locks_spec`` (it carries the
    model's ``observation_space`` and ``action_space``, as an SB3 model does)."""
    agent = OGYLock(model, locks_from_spec(params, u_max, locks_spec))
    agent.observation_space, agent.action_space = model.observation_space, model.action_space
    return agent
