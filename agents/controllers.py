"""Classical controllers for DoubleWell-v0, behind the kit's policy protocol and SB3's ``predict``.

Every controller is a callable ``a = ctrl(obs)`` on a batch ``obs[n, obs_dim]`` returning the
normalized action ``a[n, 1]`` in [-1, 1] (the env applies ``u = u_max*a``), and has SB3's
``predict(observation, state=None, episode_start=None, deterministic=True) -> (actions, state)``
so ``stable_baselines3.common.evaluation.evaluate_policy`` scores it like an RL agent. The force a
controller wants is clipped to ``u_max``; ``saturation`` reports the fraction of clipped calls.

Observation layouts (see :mod:`dwo_env.tasks`): suppress ``[x, v, cos, sin, x(t-T), v(t-T)]``,
jump ``[x, v, cos, sin, target]``.

Controllers
-----------
* :class:`ZeroControl`
* :class:`MelnikovCancellation`: ``u = -(mu - (1 - margin)*mu_c) cos(omega t)`` (open loop); it
  lowers the effective forcing to ``(1 - margin)*mu_c``, so the uncontrolled Melnikov margin
  ``|I1|(mu_eff - mu_c)`` becomes negative for margin > 0.
* :class:`ResonantHarmonic`: Chacon-type weak harmonic ``u = eps*cos(k*omega*t + phi)``
  (k = 2, 3: computable from the observed phase), tuned by :meth:`ResonantHarmonic.tune` on the
  controlled Melnikov function (smallest eps with a negative margin).
* :class:`DelayedFeedback`: Pyragas ``u = K (x(t-T) - x) + Kv (v(t-T) - v)``.
* :class:`LinearFeedback`: ``u = -kp (x - w*x_b) - kd v`` toward the well bottom ``w*x_b``.
* :class:`EnergyPump` (jump): pump energy ``u = u_max sgn(v)`` until the barrier is crossed
  toward the commanded well, then brake ``u = -u_max sgn(v)`` until captured, then hold (PD,
  or coast: u = 0).
* :class:`CoastingHold` (jump): any jump policy with u = 0 once captured (a deployment layer).
"""

from __future__ import annotations

import math

import numpy as np

from dwo_env import OscillatorParams

__all__ = [
    "Controller",
    "ZeroControl",
    "MelnikovCancellation",
    "ResonantHarmonic",
    "DelayedFeedback",
    "LinearFeedback",
    "EnergyPump",
    "CoastingHold",
]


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

    def __init__(self, u_max: float = 0.1):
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
        from dwo_env.melnikov import critical_amplitude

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
        """The same control as ``u = policy(x, v, t)`` (for :func:`dwo_env.melnikov.controlled_melnikov`)."""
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
        on :func:`dwo_env.melnikov.melnikov_margin` (both homoclinic branches). Returns the
        controller (``eps`` = inf if no amplitude up to ``eps_max`` (default ``2*mu``) works).

        What it finds here: at resonance (k = 1) the optimum is anti-phase, ``eps = mu - mu_c``
        (the cancellation controller). Even harmonics (k = 2) never work: the two branches'
        Melnikov functions get the harmonic's contribution with opposite signs. Odd
        superharmonics (k = 3) need ``eps ~ (mu - mu_c)|I1(omega)|/|I1(3 omega)|``, far above
        mu, because ``I1`` decays exponentially in frequency; subharmonics cannot lower every
        peak of the omega-periodic Melnikov function.
        """
        from dwo_env.melnikov import melnikov_margin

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
        from analysis.policies import as_policy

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
