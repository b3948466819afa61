r"""Melnikov analysis of the forced double-well oscillator (no Gymnasium, no scipy at import).

    x'' + alpha*sgn(v)|v|^p + delta*x + gamma*sgn(x)|x|^(q-1) = mu*cos(omega*t) + u

For ``delta < 0``, ``gamma > 0``, ``q > 2`` the unperturbed system (alpha = mu = u = 0) has a
saddle at x = 0 and two homoclinic orbits on the separatrix H = v^2/2 + V(x) = 0. To first order
in (alpha, mu, u) the distance between the stable and unstable manifolds of the saddle is
measured by the Melnikov function M(t0); a simple zero of M means a transverse homoclinic
intersection (Smale horseshoe, chaotic transients, fractal basin boundaries).

Notation and conventions
------------------------
``nu = 2/(q - 2)``, ``beta = sqrt(-delta)``, ``s = beta*t/nu = (q - 2)/2*sqrt(-delta)*t`` and the
excursion ``A = x_max = (-delta*q/(2*gamma))^(1/(q-2))``. The homoclinic orbits are

    x*(t) = b*A*sech(s)^nu,      v*(t) = -b*A*beta*tanh(s)*sech(s)^nu,     b = +1 or -1,

``b = +1`` the right branch (x > 0), ``b = -1`` its mirror image. Time t = 0 is the maximum
excursion; on the right branch v* > 0 for t < 0. Both tend to the saddle like
``exp(-beta*|t|)`` for any q (the linearisation at the saddle), so every integrand below decays
exponentially.

The Melnikov function of branch b is

    M_b(t0) = int v*(t) [mu*cos(omega*(t + t0)) - alpha*sgn(v*)|v*|^p + u] dt
            = -mu*I1_b*sin(omega*t0) - alpha*I2 + (control term)
            = b*mu*|I1|*sin(omega*t0) - alpha*I2 + ...

with ``I1_b = int v* sin(omega*t) dt = -b*A*k*J_nu(k)`` (so I1 < 0 on the right branch),
``k = omega*nu/beta`` and ``I2 = int |v*|^(p+1) dt`` (the same on both branches). ``t0`` is the
physical time at which the orbit passes its maximum excursion, i.e. ``omega*t0`` is the forcing
phase there. The left branch's function is the right one's shifted by half a forcing period,
``M_-(t0) = M_+(t0 + pi/omega)``. Zeros exist iff ``mu >= mu_c = alpha*I2/|I1|``.

Closed forms (derived here and checked against mpmath quadrature in the tests)
------------------------------------------------------------------------------
* ``I2 = beta^p * A^(p+1) * nu * B((p+2)/2, (p+1)*nu/2)``, B the Euler Beta function. It
  follows from ``int_0^inf tanh^a(s) sech^b(s) ds = B((a+1)/2, b/2)/2`` and ``dt = nu/beta ds``.
  For p = 0 it gives ``I2 = 2*A`` (the total variation of x along the orbit).
* Integrating by parts, ``I1_b = -b*omega*int x*/b cos(omega t) dt = -b*A*k*J_nu(k)`` with
  ``J_nu(k) = int sech^nu(s) cos(k s) ds = 2^(nu-1) |Gamma((nu + i k)/2)|^2 / Gamma(nu)``
  (Gradshteyn-Ryzhik 3.985.1), evaluated in log form with a complex log-Gamma, so it neither
  under- nor overflows (``J_nu(k) ~ exp(-pi*k/2)`` for large k).
* For a positive integer ``m = nu`` (q = 2 + 2/m: q = 4, 3, 8/3, 5/2, ...) the paper's recurrence
  (C.3) ``J_{m+2}(k) = (k^2 + m^2)/(m*(m + 1)) * J_m(k)`` (correct; it also holds for real nu,
  by ``Gamma(z + 1) = z*Gamma(z)``) with ``J_1 = pi/cosh(pi k/2)`` and ``J_2 = pi k/sinh(pi k/2)``.

Errata of the paper (Litak, Borowiec, Syta): listed in ``docs/melnikov.md``, each checked in
``tests/dwo_env/test_melnikov.py``.

Controlled Melnikov function
----------------------------
For a feedback ``u = policy(x, v, t)`` (the *state-time policy protocol*: arrays x, v, t of one
shape in, u of that shape out, physical force units) the first-order Melnikov function gains
``int v*(t) policy(x*(t), v*(t), t + t0) dt``, computed by a composite Gauss-Legendre rule on
the truncated orbit (see [`orbit_quadrature`][dwo_env.melnikov.orbit_quadrature]) with one batched policy call for all branches
and all t0. [`dwo_env.policies.from_observation_policy`][dwo_env.policies.from_observation_policy] adapts an env-observation policy
(``obs[n, obs_dim] -> a[n, 1]`` in [-1, 1]) to this protocol.

References
----------
G. Litak, M. Borowiec, A. Syta, "Vibration of generalized double well oscillators",
Section 2 and Appendices B, C. S. Wiggins, *Introduction to Applied Nonlinear Dynamical Systems
and Chaos*, Sec. 28. I. S. Gradshteyn, I. M. Ryzhik, *Table of Integrals*, 3.985.1.
"""

from __future__ import annotations

import dataclasses
import math
from typing import NamedTuple

import numpy as np

from .params import _root, require_double_well
from .policies import StateTimePolicy

__all__ = [
    "BRANCHES",
    "HomoclinicOrbit",
    "MelnikovScales",
    "homoclinic_orbit",
    "homoclinic_excursion",
    "separatrix_energy",
    "sech_power_fourier",
    "log_sech_power_fourier",
    "sech_power_fourier_integer",
    "melnikov_i1",
    "log_abs_melnikov_i1",
    "melnikov_i1_closed_form",
    "melnikov_i2",
    "log_melnikov_i2",
    "critical_amplitude",
    "log_critical_amplitude",
    "critical_amplitude_closed_form",
    "melnikov_function",
    "melnikov_zeros",
    "orbit_quadrature",
    "controlled_melnikov",
    "melnikov_margin",
    "melnikov_scales",
]

#: Branch labels in the order of the leading axis of two-branch results: +1 (x > 0), -1 (x < 0).
BRANCHES = (1, -1)

_LN2 = math.log(2.0)
_GL_ORDER = 16  # Gauss-Legendre nodes per panel
_GRADING = 0.25  # ratio of successive panels of the geometric mesh at t = 0
_GRADED_LEVELS = 12  # innermost panel [0, h*0.25^12]: ~6e-8 h


# ---------------------------------------------------------------------------------- checks
def _check(params, what: str) -> tuple[float, float, float]:
    """Validate the Melnikov preconditions; return ``(nu, beta, ln A)``."""
    require_double_well(params, what)
    if not (math.isfinite(params.p) and params.p >= 0):
        raise ValueError(f"p={params.p!r}: {what} needs p >= 0 (finite damping exponent)")
    if not (math.isfinite(params.alpha) and params.alpha >= 0):
        raise ValueError(f"alpha={params.alpha!r}: {what} needs alpha >= 0 (finite damping)")
    for name in ("q", "delta", "gamma"):
        if not math.isfinite(getattr(params, name)):
            raise ValueError(f"{name}={getattr(params, name)!r}: {what} needs a finite {name}")
    q, delta, gamma = float(params.q), float(params.delta), float(params.gamma)
    nu = 2.0 / (q - 2.0)
    beta = math.sqrt(-delta)
    base = -delta * q / (2.0 * gamma)
    if 0.0 < base < math.inf:
        ln_a = math.log(base) / (q - 2.0)
    else:  # the ratio itself over- or underflows: logs of the factors
        ln_a = (math.log(-delta) + math.log(0.5 * q) - math.log(gamma)) / (q - 2.0)
    return nu, beta, ln_a


def _exp(x: float) -> float:
    """``math.exp`` that returns +inf where the value exceeds the largest double."""
    try:
        return math.exp(x)
    except OverflowError:
        return math.inf


def _margin(params, i1: float, i2: float, ln_i1: float, ln_i2: float) -> float:
    """``mu*|I1| - alpha*I2``; where both terms overflow (inf - inf, or 0*inf) the sign of the
    larger one (compared in logs) times inf."""
    out = i1 * params.mu - params.alpha * i2
    if math.isnan(out):
        la = (math.log(params.mu) if params.mu > 0 else -math.inf) + ln_i1
        lb = (math.log(params.alpha) if params.alpha > 0 else -math.inf) + ln_i2
        out = math.inf if la > lb else (-math.inf if lb > la else 0.0)
    return float(out)


def _check_t0(t0, what: str) -> np.ndarray:
    try:
        t0a = np.asarray(t0, dtype=float)
    except (TypeError, ValueError):
        raise TypeError(f"t0={t0!r}: {what} needs real t0 values") from None
    if not np.all(np.isfinite(t0a)):
        raise ValueError(f"t0={t0!r}: {what} needs finite t0 (the time of maximum excursion)")
    return t0a


def _omega_array(params, omega, what: str) -> tuple[np.ndarray, bool]:
    """``(omega as float ndarray, is_scalar)``; raises for non-finite or non-positive values."""
    if omega is None:
        omega = params.omega
    scalar = np.ndim(omega) == 0
    try:
        w = np.asarray(omega, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"omega must be real, got {omega!r}") from None
    if not np.all(np.isfinite(w)) or not np.all(w > 0):
        bad = w[~(np.isfinite(w) & (w > 0))].ravel()[:3] if w.ndim else w
        raise ValueError(f"omega: {what} needs finite omega > 0 everywhere; got {bad!r}")
    return w, scalar


def _branch_list(branch) -> tuple[int, ...]:
    if branch is None:
        return BRANCHES
    if branch in (1, -1):
        return (int(branch),)
    raise ValueError(f"branch={branch!r}: allowed +1 (x > 0), -1 (x < 0) or None (both)")


def _out(values: np.ndarray, scalar: bool):
    return float(values) if scalar else values


# ---------------------------------------------------------------------------------- orbit
class HomoclinicOrbit(NamedTuple):
    """Points of the homoclinic orbit(s) at the requested times.

    With ``branch=None`` both arrays have shape ``(2,) + t.shape``, row 0 the right branch
    (+1, x > 0) and row 1 the left one (-1), see [`BRANCHES`][dwo_env.melnikov]; otherwise ``t.shape``.
    """

    x: np.ndarray
    v: np.ndarray


def homoclinic_orbit(params, t, branch: int | None = None) -> HomoclinicOrbit:
    """Homoclinic orbit ``(x*(t), v*(t))`` of the unperturbed double well.

    Parameters
    ----------
    params : OscillatorParams
        Needs ``delta < 0``, ``gamma > 0``, ``q > 2`` (alpha, mu, omega are not used).
    t : array_like
        Orbit times; t = 0 is the maximum excursion ``|x| = x_max``.
    branch : {None, +1, -1}
        None for both branches stacked on a leading axis (+1 first), or one branch.

    Returns
    -------
    HomoclinicOrbit
        ``x = b*A*sech(s)^nu``, ``v = -b*A*sqrt(-delta)*tanh(s)*sech(s)^nu`` with
        ``s = (q-2)/2*sqrt(-delta)*t``, ``nu = 2/(q-2)``, ``A = x_max``. On the right branch
        v > 0 for t < 0. Computed in log form: no overflow for any t (the orbit underflows to 0).

    Raises
    ------
    ValueError
        If the parameters have no homoclinic orbit (delta >= 0, gamma <= 0 or q <= 2).
    """
    nu, beta, ln_a = _check(params, "homoclinic_orbit")
    bs = _branch_list(branch)
    t = np.asarray(t, dtype=float)
    s = (beta / nu) * t
    a = np.abs(s)
    ln_sech = _LN2 - a - np.log1p(np.exp(-2.0 * a))
    x = np.exp(ln_a + nu * ln_sech)
    v = -beta * np.tanh(s) * x
    if branch is None:
        return HomoclinicOrbit(np.stack([x, -x]), np.stack([v, -v]))
    return HomoclinicOrbit(bs[0] * x, bs[0] * v)


def homoclinic_excursion(params) -> float:
    """Maximum excursion ``x_max = (-delta*q/(2*gamma))^(1/(q-2))`` of the homoclinic orbit.

    Raises ``ValueError`` unless delta < 0, gamma > 0, q > 2.
    """
    _, _, ln_a = _check(params, "homoclinic_excursion")
    return _exp(ln_a)


def separatrix_energy(params) -> float:
    """Energy ``H = v^2/2 + V(x)`` of the separatrix (the saddle's level): 0.0.

    Raises ``ValueError`` unless delta < 0, gamma > 0, q > 2 (no separatrix otherwise).
    """
    _check(params, "separatrix_energy")
    return 0.0


# ---------------------------------------------------------------------------------- J_nu(k)
def log_sech_power_fourier(nu, k):
    """``ln J_nu(k)`` with ``J_nu(k) = int_{-inf}^{inf} sech(s)^nu cos(k s) ds``.

    Parameters
    ----------
    nu : float or array_like
        Power, ``nu > 0``.
    k : float or array_like
        Wavenumber, ``k >= 0`` (finite); broadcast against nu.

    Returns
    -------
    float or ndarray
        ``(nu - 1) ln 2 + 2 Re lnGamma((nu + i k)/2) - lnGamma(nu)`` (J_nu(k) > 0 for all k).
        Accurate to ~1e-15 absolute in the log for the whole range (no under/overflow).

    Notes
    -----
    ``J_nu(k) = 2^(nu-1) |Gamma((nu + i k)/2)|^2 / Gamma(nu)``, Gradshteyn-Ryzhik 3.985.1;
    for large k it decays like ``2^(nu-1)/Gamma(nu) * 2 pi (k/2)^(nu-1) exp(-pi k/2)``.
    """
    from scipy.special import gammaln, loggamma  # lazy: scipy loads on first use

    nu_a = np.asarray(nu, dtype=float)
    k_a = np.asarray(k, dtype=float)
    if not (np.all(np.isfinite(nu_a)) and np.all(nu_a > 0)):
        raise ValueError(f"nu={nu!r}: log_sech_power_fourier needs finite nu > 0")
    if not (np.all(np.isfinite(k_a)) and np.all(k_a >= 0)):
        raise ValueError(f"k={k!r}: log_sech_power_fourier needs finite k >= 0")
    out = (nu_a - 1.0) * _LN2 + 2.0 * loggamma(0.5 * (nu_a + 1j * k_a)).real - gammaln(nu_a)
    return float(out) if np.ndim(out) == 0 else out


def sech_power_fourier(nu, k):
    """``J_nu(k) = int sech(s)^nu cos(k s) ds`` (Gamma form), see [`log_sech_power_fourier`][dwo_env.melnikov.log_sech_power_fourier].

    Underflows to 0 only where the value is below the smallest double (k ~ 450 and beyond).
    """
    return np.exp(log_sech_power_fourier(nu, k))


def _ln_cosh(x):
    x = np.abs(x)
    return x + np.log1p(np.exp(-2.0 * x)) - _LN2


def _ln_sinh_over(x):
    """``ln(sinh(x)/x)`` for x >= 0 (0 at x = 0), stable for all x."""
    x = np.asarray(x, dtype=float)
    small = x < 1e-4
    xs = np.where(small, 1.0, x)
    big = xs + np.log(-np.expm1(-2.0 * xs)) - _LN2 - np.log(xs)
    return np.where(small, x * x / 6.0, big)


def sech_power_fourier_integer(m: int, k):
    """``J_m(k) = int sech(s)^m cos(k s) ds`` for a positive integer m, elementary closed form.

    ``J_1 = pi/cosh(pi k/2)``, ``J_2 = pi k/sinh(pi k/2)`` (= 2 at k = 0) and the recurrence
    ``J_{m+2}(k) = (k^2 + m^2)/(m (m+1)) J_m(k)`` (paper eq. C.3), so e.g.
    ``J_3 = pi (k^2 + 1)/(2 cosh(pi k/2))`` and ``J_4 = pi k (k^2 + 4)/(6 sinh(pi k/2))`` (C.11).
    Evaluated in log form (no overflow of cosh/sinh for large k).

    Parameters
    ----------
    m : int
        Positive integer power.
    k : float or array_like
        Wavenumber, ``k >= 0``.

    Returns
    -------
    float or ndarray
    """
    if int(m) != m or m < 1:
        raise ValueError(f"m={m!r}: sech_power_fourier_integer needs a positive integer m")
    m = int(m)
    k_a = np.asarray(k, dtype=float)
    if not (np.all(np.isfinite(k_a)) and np.all(k_a >= 0)):
        raise ValueError(f"k={k!r}: sech_power_fourier_integer needs finite k >= 0")
    h = 0.5 * math.pi * k_a
    if m % 2:
        ln_j, j = math.log(math.pi) - _ln_cosh(h), 1
    else:
        ln_j, j = _LN2 - _ln_sinh_over(h), 2  # pi k/sinh(pi k/2) = 2/(sinh(h)/h)
    while j < m:
        ln_j = ln_j + np.log((k_a * k_a + j * j) / (j * (j + 1.0)))
        j += 2
    out = np.exp(ln_j)
    return float(out) if np.ndim(out) == 0 else out


# ---------------------------------------------------------------------------------- I1, I2
def log_abs_melnikov_i1(params, omega=None):
    """``ln|I1|`` with ``I1 = int v*(t) sin(omega t) dt``; see [`melnikov_i1`][dwo_env.melnikov.melnikov_i1].

    Finite for every valid omega (no underflow): ``ln A + ln k + ln J_nu(k)``, ``k = omega nu/beta``.
    """
    nu, beta, ln_a = _check(params, "log_abs_melnikov_i1")
    w, scalar = _omega_array(params, omega, "log_abs_melnikov_i1")
    with np.errstate(over="ignore"):
        k = w * (nu / beta)
    big = ~np.isfinite(k)  # omega*nu/beta beyond the doubles: |I1| ~ exp(-pi*k/2) = 0, ln|I1| = -inf
    if np.any(big):
        out = np.full(np.shape(k), -math.inf)
        ok = ~big
        if np.any(ok):
            kk = k[ok]
            out[ok] = ln_a + np.log(kk) + log_sech_power_fourier(nu, kk)
        return _out(out if np.ndim(k) else out[()], scalar)
    out = ln_a + np.log(k) + log_sech_power_fourier(nu, k)
    return _out(out, scalar)


def melnikov_i1(params, omega=None, *, branch: int = 1):
    """Forcing integral ``I1 = int_{-inf}^{inf} v*(t) sin(omega t) dt`` of one branch.

    Parameters
    ----------
    params : OscillatorParams
        delta < 0, gamma > 0, q > 2 (any real q > 2).
    omega : float or ndarray or None
        Forcing frequency (> 0, finite); None uses ``params.omega``.
    branch : {+1, -1}
        Orbit branch; ``I1_{-1} = -I1_{+1}``.

    Returns
    -------
    float or ndarray
        ``I1_b = -b * A * k * J_nu(k)``, ``k = omega*nu/sqrt(-delta)``, ``nu = 2/(q-2)``
        (negative on the right branch). Same shape as omega. Underflows to -0.0 only below
        ~1e-308; use [`log_abs_melnikov_i1`][dwo_env.melnikov.log_abs_melnikov_i1] there.
    """
    _check(params, "melnikov_i1")
    if branch not in (1, -1):
        raise ValueError(f"branch={branch!r}: allowed +1 (x > 0) or -1 (x < 0)")
    out = -branch * np.exp(log_abs_melnikov_i1(params, omega))
    return _out(out, np.ndim(out) == 0)


def melnikov_i1_closed_form(params, omega=None, *, branch: int = 1):
    """Elementary closed form of [`melnikov_i1`][dwo_env.melnikov.melnikov_i1] when ``m = 2/(q-2)`` is a positive integer.

    q = 4, 3, 8/3, 5/2 (m = 1..4, paper Appendix C, with its errors corrected) and any
    ``q = 2 + 2/m``; uses [`sech_power_fourier_integer`][dwo_env.melnikov.sech_power_fourier_integer]. m is accepted when within 1e-9
    (relative) of an integer.

    Raises
    ------
    ValueError
        If 2/(q - 2) is not a positive integer, or as [`melnikov_i1`][dwo_env.melnikov.melnikov_i1].
    """
    nu, beta, ln_a = _check(params, "melnikov_i1_closed_form")
    m = round(nu)
    if m < 1 or abs(nu - m) > 1e-9 * m:
        raise ValueError(
            f"q={params.q!r}: melnikov_i1_closed_form needs 2/(q-2) a positive integer "
            f"(q = 2 + 2/m: 4, 3, 8/3, 5/2, ...); got 2/(q-2) = {nu!r}"
        )
    if branch not in (1, -1):
        raise ValueError(f"branch={branch!r}: allowed +1 (x > 0) or -1 (x < 0)")
    w, scalar = _omega_array(params, omega, "melnikov_i1_closed_form")
    k = w * (nu / beta)
    out = -branch * math.exp(ln_a) * k * sech_power_fourier_integer(m, k)
    return _out(np.asarray(out), scalar)


def log_melnikov_i2(params) -> float:
    """``ln I2``, see [`melnikov_i2`][dwo_env.melnikov.melnikov_i2]."""
    nu, beta, ln_a = _check(params, "log_melnikov_i2")
    p = float(params.p)
    a, b = 0.5 * (p + 2.0), 0.5 * (p + 1.0) * nu
    try:
        ln_beta_fn = math.lgamma(a) + math.lgamma(b) - math.lgamma(a + b)
        out = p * math.log(beta) + (p + 1.0) * ln_a + math.log(nu) + ln_beta_fn
    except OverflowError:  # lgamma beyond the doubles (p or nu ~ 1e306): the betaln form below
        out = math.nan
    if not math.isfinite(out):  # huge p or nu: lgamma's inf - inf; the terms' inf - inf
        from scipy.special import betaln  # lazy: scipy loads on first use

        lnb = float(betaln(a, b))
        if not math.isfinite(lnb):  # a, b ~ 1e306: Stirling, each term finite
            lnb = _ln_beta_stirling(a, b)
        out = p * (math.log(beta) + ln_a) + ln_a + math.log(nu) + lnb
    return out


def _ln_beta_stirling(a: float, b: float) -> float:
    """``ln B(a, b)`` for large a, b (relative error O(1/min(a, b))), written so that no term
    overflows: ``(a - 1/2) ln(a/s) + (b - 1/2) ln(b/s) + ln(2 pi)/2 - ln(s)/2`` with ``s = a + b``."""
    if not (math.isfinite(a) and math.isfinite(b)):
        return -math.inf  # B(a, b) ~ Gamma(min) * max^(-min) -> 0
    s = a + b
    la, lb, ls = math.log(a), math.log(b), math.log(s)
    return (a - 0.5) * (la - ls) + (b - 0.5) * (lb - ls) + 0.5 * math.log(2.0 * math.pi) - 0.5 * ls


def melnikov_i2(params) -> float:
    """Damping integral ``I2 = int_{-inf}^{inf} |v*(t)|^(p+1) dt`` (both branches).

    Returns
    -------
    float
        ``(-delta)^(p/2) * A^(p+1) * 2/(q-2) * B((p+2)/2, (p+1)/(q-2))`` with
        ``A = (-delta*q/(2*gamma))^(1/(q-2))``. (The paper's eq. 18 lacks the factor
        ``2/((q-2)*sqrt(-delta))``.) For p = 0, ``I2 = 2*A``.
    """
    return _exp(log_melnikov_i2(params))


# ---------------------------------------------------------------------------------- mu_c
def log_critical_amplitude(params, omega=None):
    """``ln mu_c = ln alpha + ln I2 - ln|I1|`` (``-inf`` when alpha = 0); shapes as omega.

    Finite where [`critical_amplitude`][dwo_env.melnikov.critical_amplitude] would overflow (very large omega*nu/sqrt(-delta)).
    """
    _check(params, "log_critical_amplitude")
    ln_i1 = log_abs_melnikov_i1(params, omega)
    if params.alpha == 0:  # no damping: mu_c = 0 whatever the integrals
        return _out(np.full(np.shape(ln_i1), -math.inf), np.ndim(ln_i1) == 0)
    ln_i2 = log_melnikov_i2(params)
    ln_alpha = math.log(params.alpha)
    out = ln_alpha + ln_i2 - np.asarray(ln_i1)
    return _out(out, np.ndim(ln_i1) == 0)


def critical_amplitude(params, omega=None):
    """Melnikov critical forcing amplitude ``mu_c = alpha*|I2/I1|`` (paper eq. 16).

    For ``mu > mu_c`` the Melnikov function has simple zeros: the stable and unstable manifolds
    of the saddle intersect transversally (homoclinic tangle; chaos possible). To first order.

    Parameters
    ----------
    params : OscillatorParams
        Uses alpha, p, q, delta, gamma and (when omega is None) omega; mu is not used.
        Needs delta < 0, gamma > 0, q > 2 (any real q), p >= 0, alpha >= 0.
    omega : float or ndarray or None
        Forcing frequency or frequencies; None uses ``params.omega``. Vectorised (no Python
        loop over omega).

    Returns
    -------
    float or ndarray
        A float when omega is None or a scalar, else an ndarray of omega's shape. 0 when
        alpha = 0. Computed as ``exp(ln mu_c)``: accurate to ~1e-13 relative; ``+inf`` where
        mu_c truly exceeds the largest double (large ``omega*nu/sqrt(-delta)``, where
        ``|I1| ~ exp(-pi*k/2)``; use [`log_critical_amplitude`][dwo_env.melnikov.log_critical_amplitude] there), never NaN.

    Raises
    ------
    ValueError
        Naming the parameter and its allowed range: delta >= 0, gamma <= 0, q <= 2, p < 0,
        alpha < 0, or an omega that is non-finite or <= 0 anywhere in the array.

    Examples
    --------
    >>> from dwo_env.params import OscillatorParams
    >>> round(critical_amplitude(OscillatorParams()), 6)   # paper case, omega = 1.1
    0.099501
    """
    _check(params, "critical_amplitude")
    ln_mu = np.asarray(log_critical_amplitude(params, omega))
    with np.errstate(over="ignore"):
        out = np.exp(ln_mu)
    return _out(out, np.ndim(ln_mu) == 0)


def critical_amplitude_closed_form(params, omega=None):
    """mu_c from the elementary closed forms, for ``2/(q-2)`` a positive integer (q = 4, 3, ...).

    ``alpha * I2 / |I1|`` with [`melnikov_i2`][dwo_env.melnikov.melnikov_i2] and [`melnikov_i1_closed_form`][dwo_env.melnikov.melnikov_i1_closed_form]; for
    q = 4, 3, 8/3, 5/2 it equals the (corrected) formulas B.5-B.8 listed in the module docstring.
    A cross-check of [`critical_amplitude`][dwo_env.melnikov.critical_amplitude]; not underflow-safe for very large omega.
    """
    _check(params, "critical_amplitude_closed_form")
    i1 = np.abs(np.asarray(melnikov_i1_closed_form(params, omega)))
    with np.errstate(over="ignore", divide="ignore"):
        out = params.alpha * melnikov_i2(params) / i1
    return _out(out, np.ndim(out) == 0)


# ---------------------------------------------------------------------------------- M(t0)
def melnikov_function(params, t0, *, branch: int | None = 1):
    """Uncontrolled Melnikov function ``M(t0) = -mu*I1*sin(omega*t0) - alpha*I2``.

    Parameters
    ----------
    params : OscillatorParams
        All fields are used (mu and omega of the forcing ``mu*cos(omega*t)``).
    t0 : float or array_like
        Physical time at which the orbit passes its maximum excursion (forcing phase
        ``omega*t0`` there). Vectorised.
    branch : {+1, -1, None}
        +1 (default): right branch, ``M = mu*|I1|*sin(omega t0) - alpha*I2``; -1: the left one,
        ``M_-(t0) = M_+(t0 + pi/omega)``; None: both stacked on a leading axis (+1 first).

    Returns
    -------
    float or ndarray
        Shape of t0 (``(2,) + t0.shape`` for branch=None).
    """
    _check(params, "melnikov_function")
    bs = _branch_list(branch)
    t0a = _check_t0(t0, "melnikov_function")
    ai1 = _exp(log_abs_melnikov_i1(params))
    damp = params.alpha * melnikov_i2(params)
    sn = np.sin(params.omega * t0a)
    with np.errstate(invalid="ignore", over="ignore"):
        out = np.stack([b * params.mu * ai1 * sn - damp for b in bs])
    if not np.all(np.isfinite(out)):  # |I1| or I2 overflow: M = |I1|*(b*mu*sin - mu_c)
        mu_c = critical_amplitude(params)
        with np.errstate(invalid="ignore", over="ignore"):
            alt = np.stack([ai1 * (b * params.mu * sn - mu_c) for b in bs])
        out = np.where(np.isfinite(out), out, np.nan_to_num(alt, nan=0.0))
    if branch is not None:
        out = out[0]
    return float(out) if out.ndim == 0 else out


def melnikov_zeros(params, *, branch: int = 1) -> np.ndarray:
    """Zeros of [`melnikov_function`][dwo_env.melnikov.melnikov_function] in one forcing period ``[0, 2*pi/omega)``.

    Returns
    -------
    ndarray
        Sorted t0 values: two simple zeros when ``mu > mu_c``, one double zero (tangency,
        ``omega t0 = pi/2`` on the right branch) when ``mu == mu_c``, empty when ``mu < mu_c``.
        Right branch: ``omega t0 = arcsin(mu_c/mu)`` and ``pi - arcsin(mu_c/mu)``; the left
        branch's zeros are shifted by pi/omega (mod the period).

    Raises
    ------
    ValueError
        If mu = alpha = 0 (M vanishes identically), or as [`critical_amplitude`][dwo_env.melnikov.critical_amplitude].
    """
    if branch not in (1, -1):
        raise ValueError(f"branch={branch!r}: allowed +1 (x > 0) or -1 (x < 0)")
    _check(params, "melnikov_zeros")
    if params.mu == 0 and params.alpha == 0:
        raise ValueError("mu=0 and alpha=0: the Melnikov function vanishes identically; melnikov_zeros needs mu > 0 or alpha > 0")
    mu_c = critical_amplitude(params)
    period = 2.0 * math.pi / params.omega
    if params.mu == 0 or mu_c > params.mu:
        return np.empty(0)
    phi = math.asin(min(1.0, mu_c / params.mu))
    phases = [phi] if phi == 0.5 * math.pi else [phi, math.pi - phi]
    if branch == -1:
        phases = [ph + math.pi for ph in phases]
    t0 = np.mod(np.array(phases) / params.omega, period)
    return np.sort(t0)


# ---------------------------------------------------------------------------------- control
def orbit_quadrature(params, *, n_nodes: int | None = None, omega_max: float | None = None, rtol: float = 1e-16):
    """Nodes and weights for ``int_{-inf}^{inf} f(t) dt`` along the homoclinic orbit.

    A composite 16-point Gauss-Legendre rule on ``[-t_max, t_max]``:

    * truncation: ``t_max`` is where ``|v*(t)| < rtol * max|v*|`` for all ``|t| >= t_max``
      (``sech s <= 2 e^-|s|`` gives ``s_max = ln 2 + (ln(1/rtol) - ln m)/nu``,
      ``m = max tanh(s) sech(s)^nu``), so a bounded policy's term is truncated at ~rtol;
    * a panel break at t = 0 (where v* = 0) and a geometric mesh towards it (ratio 1/4, 12
      levels), so integrands like ``|v*|^(p+1)`` with fractional p (non-smooth at t = 0)
      converge to ~1e-13 relative;
    * uniform panels of width ``min(pi*nu/(2*beta), pi/omega_max)`` elsewhere: half the
      distance of the orbit's nearest complex singularity (``s = i pi/2``) and half a period of
      the fastest time dependence.

    Parameters
    ----------
    params : OscillatorParams
    n_nodes : int or None
        Approximate total node count; None picks it from the time scales above. A larger value
        refines the uniform panels (the graded part stays); the actual count is ``len(t)``.
    omega_max : float or None
        Largest angular frequency of the policy's explicit time dependence; default
        ``params.omega``.
    rtol : float
        Truncation level, relative to max|v*|.

    Returns
    -------
    t, w : ndarray
        Sorted nodes (symmetric about 0) and positive weights.
    """
    nu, beta, _ = _check(params, "orbit_quadrature")
    if omega_max is None:
        omega_max = params.omega
    if not (math.isfinite(omega_max) and omega_max > 0):
        raise ValueError(f"omega_max={omega_max!r}: orbit_quadrature needs finite omega_max > 0")
    if not (0 < rtol < 1):
        raise ValueError(f"rtol={rtol!r}: orbit_quadrature needs 0 < rtol < 1")
    ln_m = -0.5 * math.log1p(nu) + 0.5 * nu * math.log(nu / (1.0 + nu))
    s_max = _LN2 + (math.log(1.0 / rtol) - ln_m) / nu
    t_max = nu * s_max / beta
    h = min(0.5 * math.pi * nu / beta, math.pi / omega_max, t_max)
    edges_g = h * _GRADING ** np.arange(_GRADED_LEVELS, -1, -1, dtype=float)
    edges_g = np.concatenate([[0.0], edges_g])
    n_graded = _GRADED_LEVELS + 1
    n_u = max(1, math.ceil((t_max - h) / h))
    if n_nodes is not None:
        if int(n_nodes) != n_nodes or n_nodes < 1:
            raise ValueError(f"n_nodes={n_nodes!r}: orbit_quadrature needs a positive integer")
        n_u = max(1, math.ceil(n_nodes / (2 * _GL_ORDER)) - n_graded)
    edges_u = np.linspace(h, max(t_max, 2 * h), n_u + 1)
    edges = np.concatenate([edges_g, edges_u[1:]])
    xg, wg = np.polynomial.legendre.leggauss(_GL_ORDER)
    a, b = edges[:-1, None], edges[1:, None]
    tp = (0.5 * (a + b) + 0.5 * (b - a) * xg).ravel()
    wp = (0.5 * (b - a) * wg).ravel()
    t = np.concatenate([-tp[::-1], tp])
    w = np.concatenate([wp[::-1], wp])
    return t, w


def controlled_melnikov(
    params,
    policy: StateTimePolicy | None,
    t0_grid,
    *,
    branch: int | None = None,
    n_nodes: int | None = None,
    omega_max: float | None = None,
    include_uncontrolled: bool = True,
):
    """First-order Melnikov function with a feedback control ``u = policy(x, v, t)``.

    ``M_b(t0) = b*mu*|I1|*sin(omega t0) - alpha*I2 + int v*_b(t) policy(x*_b(t), v*_b(t), t + t0) dt``

    Parameters
    ----------
    params : OscillatorParams
    policy : callable or None
        State-time policy protocol: ``u = policy(x, v, t)`` with float64 arrays x, v, t of one
        shape (here ``(n_branches, len(t0_grid), n_nodes)``; x, v on the orbit, t the physical
        time ``t + t0``), returning the force u (physical units, not normalised) of the same
        shape (or broadcastable to it). Called exactly once. None: no control.
        For an env-observation policy use [`dwo_env.policies.from_observation_policy`][dwo_env.policies.from_observation_policy].
    t0_grid : float or array_like
        Times of maximum excursion (forcing phase ``omega*t0``), 1-D or scalar.
    branch : {None, +1, -1}
        None (default) for both branches, +1 first ([`BRANCHES`][dwo_env.melnikov]).
    n_nodes, omega_max : see [`orbit_quadrature`][dwo_env.melnikov.orbit_quadrature]
        The quadrature assumes the integrand smooth except at t = 0 and varying on the time
        scales of the orbit and ``2*pi/omega_max``; a policy with jumps in time (bang-bang in
        t) converges slowly: raise n_nodes and compare.
    include_uncontrolled : bool
        False returns the control term alone.

    Returns
    -------
    ndarray
        ``(2, len(t0_grid))`` for branch=None, else ``(len(t0_grid),)`` (scalar t0: the
        trailing axis is dropped).

    Raises
    ------
    ValueError
        If the policy returns a wrong shape or a non-finite value, or for invalid parameters.

    Notes
    -----
    Known cases (tests): ``u = -c v`` adds ``-c int v*^2 dt`` (``= -c I2`` at p = 1);
    ``u = -eta cos(omega t)`` replaces mu by ``mu - eta``; ``u = eps cos(Omega t + phi)`` adds
    ``-eps * I1_b(Omega) * sin(Omega t0 + phi)``.
    """
    _check(params, "controlled_melnikov")
    bs = _branch_list(branch)
    t0 = np.asarray(t0_grid, dtype=float)
    scalar_t0 = t0.ndim == 0
    t0 = np.atleast_1d(t0)
    if t0.ndim != 1 or not np.all(np.isfinite(t0)):
        raise ValueError("t0_grid must be a finite scalar or 1-D array")
    out = np.zeros((len(bs), t0.size))
    if include_uncontrolled:
        out += np.stack([melnikov_function(params, t0, branch=b) for b in bs])
    if policy is not None:
        t, w = orbit_quadrature(params, n_nodes=n_nodes, omega_max=omega_max)
        x1, v1 = homoclinic_orbit(params, t, branch=1)
        sign = np.array(bs, dtype=float)[:, None, None]
        shape = (len(bs), t0.size, t.size)
        x = np.broadcast_to(sign * x1, shape).copy()
        v = np.broadcast_to(sign * v1, shape).copy()
        tt = np.broadcast_to(t[None, None, :] + t0[None, :, None], shape).copy()
        u = np.asarray(policy(x, v, tt), dtype=float)
        try:
            u = np.broadcast_to(u, shape)
        except ValueError:
            raise ValueError(f"policy returned shape {u.shape}; the state-time protocol needs {shape}") from None
        if not np.all(np.isfinite(u)):
            raise ValueError("policy returned a non-finite u on the homoclinic orbit")
        out += np.einsum("bjn,n->bj", u * (sign * v1), w)
    if scalar_t0:
        out = out[:, 0]
    return out if branch is None else out[0]


def melnikov_margin(
    params,
    policy: StateTimePolicy | None = None,
    *,
    t0_grid=None,
    n_t0: int = 256,
    n_nodes: int | None = None,
    omega_max: float | None = None,
    refine: int = 3,
) -> float:
    """``max`` over t0 and both branches of the (controlled) Melnikov function.

    Negative: to first order the stable and unstable manifolds do not intersect (no homoclinic
    tangle, no horseshoe); positive: they do. Without control it is
    ``mu*|I1| - alpha*I2 = |I1| (mu - mu_c)`` exactly.

    Parameters
    ----------
    params : OscillatorParams
    policy : callable or None
        State-time policy, see [`controlled_melnikov`][dwo_env.melnikov.controlled_melnikov]. None: the exact uncontrolled value.
    t0_grid : array_like or None
        t0 values to maximise over; default ``n_t0`` points in one forcing period
        ``[0, 2*pi/omega)`` (right for policies periodic in t with that period, e.g. functions
        of x, v, cos(omega t), sin(omega t)).
    n_t0 : int
        Size of the default grid.
    n_nodes, omega_max : see [`orbit_quadrature`][dwo_env.melnikov.orbit_quadrature]
    refine : int
        Rounds of parabolic refinement around the best grid point of each branch (each round
        one more policy call, at one t0); 0 returns the grid maximum.

    Returns
    -------
    float
    """
    _check(params, "melnikov_margin")
    if policy is None and t0_grid is None:
        ln_i1 = log_abs_melnikov_i1(params)
        with np.errstate(over="ignore"):
            i1 = float(np.exp(ln_i1))
        return _margin(params, i1, melnikov_i2(params), ln_i1, log_melnikov_i2(params))
    periodic = t0_grid is None
    if periodic:
        if int(n_t0) != n_t0 or n_t0 < 3:
            raise ValueError(f"n_t0={n_t0!r}: melnikov_margin needs an integer n_t0 >= 3")
        period = 2.0 * math.pi / params.omega
        t0_grid = np.arange(n_t0) * (period / n_t0)
    t0 = np.atleast_1d(np.asarray(t0_grid, dtype=float))
    kw = dict(n_nodes=n_nodes, omega_max=omega_max)
    m = controlled_melnikov(params, policy, t0, **kw)
    best = float(m.max())
    n = t0.size
    if not refine or n < 3 or not np.all(np.diff(t0) > 0):
        return best
    for bi, b in enumerate(BRANCHES):
        j = int(np.argmax(m[bi]))
        if periodic:  # neighbours wrap around the period
            ts = np.array([t0[j] - period / n, t0[j], t0[j] + period / n])
            ms = m[bi, [(j - 1) % n, j, (j + 1) % n]]
        elif 0 < j < n - 1:
            ts, ms = t0[j - 1 : j + 2], m[bi, j - 1 : j + 2]
        else:
            continue  # maximum at the end of a user grid: nothing to bracket
        for _ in range(int(refine)):
            tv = _parabola_vertex(ts, ms)
            if tv is None:
                break
            mv = float(controlled_melnikov(params, policy, [tv], branch=b, **kw)[0])
            best = max(best, mv)
            ts4, ms4 = np.append(ts, tv), np.append(ms, mv)
            order = np.argsort(ts4)
            ts4, ms4 = ts4[order], ms4[order]
            k = min(max(int(np.argmax(ms4)), 1), 2)
            ts, ms = ts4[k - 1 : k + 2], ms4[k - 1 : k + 2]
            if np.any(np.diff(ts) <= 1e-14 * max(1.0, abs(ts[1]))):
                break
    return best


def _parabola_vertex(ts: np.ndarray, ms: np.ndarray) -> float | None:
    """Abscissa of the maximum of the parabola through 3 points (None unless it bulges up)."""
    s1 = (ms[1] - ms[0]) / (ts[1] - ts[0])
    s2 = (ms[2] - ms[1]) / (ts[2] - ts[1])
    curv = (s2 - s1) / (ts[2] - ts[0])
    if not curv < 0:
        return None
    tv = 0.5 * (ts[0] + ts[1]) - s1 / (2.0 * curv)
    return float(min(max(tv, ts[0]), ts[2]))


# ---------------------------------------------------------------------------------- scales
@dataclasses.dataclass(frozen=True)
class MelnikovScales:
    """Melnikov-derived scales for shaping and safety (see [`melnikov_scales`][dwo_env.melnikov.melnikov_scales]).

    Attributes
    ----------
    mu_c : float
        Critical amplitude at ``params.omega`` (0 when alpha = 0).
    mu_ratio : float
        ``mu/mu_c``; ``inf`` when mu_c = 0 < mu, 0 when mu = 0.
    x_max : float
        Homoclinic excursion ``(-delta q/(2 gamma))^(1/(q-2))``.
    separatrix_energy : float
        0.0 (energy of the saddle and the homoclinic orbits).
    well_bottom : float
        |x| of the well minima ``(-delta/gamma)^(1/(q-2))``.
    well_energy : float
        ``V`` at the well bottoms, ``delta/2 (1 - 2/q) x_b^2 < 0`` (the energy floor).
    i1_abs, i2 : float
        ``|I1(omega)|`` and ``I2``.
    margin : float
        ``mu |I1| - alpha I2``: the maximum of the uncontrolled M(t0) (> 0: tangle).
    """

    mu_c: float
    mu_ratio: float
    x_max: float
    separatrix_energy: float
    well_bottom: float
    well_energy: float
    i1_abs: float
    i2: float
    margin: float


def melnikov_scales(params) -> MelnikovScales:
    """Melnikov scales of ``params`` (pure function, no Gymnasium): see [`MelnikovScales`][dwo_env.melnikov.MelnikovScales].

    Raises ``ValueError`` as [`critical_amplitude`][dwo_env.melnikov.critical_amplitude] (a double well is required).
    """
    nu, beta, ln_a = _check(params, "melnikov_scales")
    mu_c = critical_amplitude(params)
    if params.mu == 0:
        ratio = 0.0
    elif mu_c == 0:
        ratio = math.inf
    else:
        ratio = params.mu / mu_c
    xb = _root(-params.delta / params.gamma, params.q)
    i1 = _exp(log_abs_melnikov_i1(params))
    i2 = melnikov_i2(params)
    try:
        well_energy = 0.5 * params.delta * xb * xb + params.gamma * xb**params.q / params.q
    except OverflowError:
        well_energy = math.nan
    if not math.isfinite(well_energy):  # V(x_b) = delta/2*(1 - 2/q)*x_b^2 (one term, no inf - inf)
        well_energy = -_exp(math.log(-0.5 * params.delta) + math.log1p(-2.0 / params.q)
                            + 2.0 * (math.log(-params.delta) - math.log(params.gamma)) / (params.q - 2.0))
    margin = _margin(params, i1, i2, log_abs_melnikov_i1(params), log_melnikov_i2(params))
    return MelnikovScales(
        mu_c=mu_c,
        mu_ratio=ratio,
        x_max=_exp(ln_a),
        separatrix_energy=0.0,
        well_bottom=xb,
        well_energy=well_energy,
        i1_abs=i1,
        i2=i2,
        margin=margin,
    )
