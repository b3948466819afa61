"""Physical parameters of the forced generalized double-well oscillator.

    x'' + alpha*sgn(v)*|v|^p + delta*x + gamma*sgn(x)*|x|^(q-1) = mu*cos(omega*t) + u(t)

:class:`OscillatorParams` holds the physical constants only (the env settings such as
``u_max`` or the number of RK4 substeps are arguments of the env). It is a frozen dataclass:
build a variant with :meth:`OscillatorParams.replace`.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

__all__ = ["OscillatorParams", "FIELDS", "require_double_well"]

#: Order of the fields in :meth:`OscillatorParams.as_array` (the kernels' packing).
FIELDS = ("alpha", "p", "q", "delta", "gamma", "mu", "omega")

# Allowed ranges: (lower, lower_inclusive, text). Upper bound is always +inf (finite values).
_RANGES = {
    "alpha": (0.0, True, "alpha >= 0 (damping coefficient)"),
    "p": (0.0, True, "p >= 0 (damping exponent)"),
    "q": (1.0, True, "q >= 1 (restoring exponent; q < 1 makes the restoring force singular at x = 0)"),
    "delta": (-math.inf, False, "delta finite (linear stiffness)"),
    "gamma": (-math.inf, False, "gamma finite (nonlinear stiffness)"),
    "mu": (0.0, True, "mu >= 0 (forcing amplitude; a negative amplitude is a phase shift of pi)"),
    "omega": (0.0, False, "omega > 0 (forcing frequency)"),
}


def _check_field(name: str, value) -> float:
    try:
        value = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a real number, got {value!r}") from None
    lo, inclusive, text = _RANGES[name]
    ok = math.isfinite(value) and (value >= lo if inclusive else value > lo)
    if not ok:
        raise ValueError(f"{name}={value!r} is out of range: allowed {text}, finite")
    return value


@dataclasses.dataclass(frozen=True)
class OscillatorParams:
    """Constants of ``x'' + alpha*sgn(v)|v|^p + delta*x + gamma*sgn(x)|x|^(q-1) = mu*cos(omega*t)``.

    Defaults are the paper's numerical case (Litak, Borowiec, Syta): alpha=0.1, p=0.5, q=2.5,
    delta=-2, gamma=q, mu=0.24, omega=1.1.

    Parameters
    ----------
    alpha : float
        Damping coefficient, ``alpha >= 0``.
    p : float
        Damping exponent, ``p >= 0`` (p=0 dry friction, p=1 viscous, p=2 turbulent).
    q : float
        Restoring exponent, ``q >= 1``. The Melnikov analysis needs ``q > 2``.
    delta : float
        Linear stiffness. ``delta < 0`` gives the double well (required by the Melnikov
        module); ``delta >= 0`` a single well, which the simulator integrates too.
    gamma : float or None
        Nonlinear stiffness; defaults to ``q`` (the paper's choice) when omitted.
    mu : float
        Forcing amplitude, ``mu >= 0``.
    omega : float
        Forcing frequency, ``omega > 0``.

    Raises
    ------
    ValueError
        For any non-finite value or one outside the ranges above, naming the field.

    Examples
    --------
    >>> P = OscillatorParams(mu=0.05)
    >>> P.gamma, P.period
    (2.5, 5.711986642890533)
    """

    alpha: float = 0.1
    p: float = 0.5
    q: float = 2.5
    delta: float = -2.0
    gamma: float | None = None
    mu: float = 0.24
    omega: float = 1.1

    def __post_init__(self):
        if self.gamma is None:
            object.__setattr__(self, "gamma", self.q)
        for name in FIELDS:
            object.__setattr__(self, name, _check_field(name, getattr(self, name)))

    # ------------------------------------------------------------------ derived
    @property
    def period(self) -> float:
        """Forcing period ``T = 2*pi/omega``."""
        return 2.0 * math.pi / self.omega

    @property
    def is_double_well(self) -> bool:
        """True when ``delta < 0``, ``gamma > 0`` and ``q > 2`` (saddle at 0, two wells)."""
        return self.delta < 0 and self.gamma > 0 and self.q > 2

    @property
    def well_bottom(self) -> float:
        """|x| of the well bottoms, ``(-delta/gamma)^(1/(q-2))`` (double well only)."""
        require_double_well(self)
        return (-self.delta / self.gamma) ** (1.0 / (self.q - 2.0))

    @property
    def x_max(self) -> float:
        """Homoclinic excursion ``(-delta*q/(2*gamma))^(1/(q-2))`` (double well only)."""
        require_double_well(self)
        return (-self.delta * self.q / (2.0 * self.gamma)) ** (1.0 / (self.q - 2.0))

    def potential(self, x):
        """``V(x) = delta*x^2/2 + gamma*|x|^q/q`` (ndarray or float)."""
        x = np.asarray(x, dtype=float)
        return 0.5 * self.delta * x * x + self.gamma * np.abs(x) ** self.q / self.q

    def energy(self, x, v):
        """Unperturbed Hamiltonian ``H = v^2/2 + V(x)``; the separatrix is H = 0."""
        v = np.asarray(v, dtype=float)
        return 0.5 * v * v + self.potential(x)

    # ------------------------------------------------------------------ packing
    def as_array(self) -> np.ndarray:
        """Float64 array ``[alpha, p, q, delta, gamma, mu, omega]`` for the numba kernels."""
        return np.array([getattr(self, f) for f in FIELDS], dtype=np.float64)

    def replace(self, **changes) -> "OscillatorParams":
        """A copy with ``changes`` applied (validated again)."""
        unknown = set(changes) - set(FIELDS)
        if unknown:
            raise ValueError(f"unknown OscillatorParams field(s) {sorted(unknown)}; fields are {FIELDS}")
        return dataclasses.replace(self, **changes)

    @classmethod
    def from_kwargs(cls, kwargs: dict) -> tuple["OscillatorParams", dict]:
        """Split ``kwargs`` into an OscillatorParams (its fields) and the remaining kwargs."""
        mine = {k: kwargs[k] for k in FIELDS if k in kwargs}
        rest = {k: v for k, v in kwargs.items() if k not in FIELDS}
        return cls(**mine), rest


def require_double_well(params: OscillatorParams, what: str = "this quantity") -> None:
    """Raise ``ValueError`` unless ``params`` describe a double well with a homoclinic orbit."""
    if not params.delta < 0:
        raise ValueError(f"delta={params.delta!r}: {what} needs delta < 0 (a double well with a saddle at x = 0)")
    if not params.gamma > 0:
        raise ValueError(f"gamma={params.gamma!r}: {what} needs gamma > 0 (a confining nonlinear stiffness)")
    if not params.q > 2:
        raise ValueError(f"q={params.q!r}: {what} needs q > 2 (no homoclinic orbit for q <= 2)")
