"""Control design for the OGY controllers: the periodic discrete LQR along an orbit.

[`periodic_lqr`][agents.lqr.periodic_lqr] turns the per-interval linearisation of an orbit
([`analysis.periodic_orbits.orbit_linearization`][analysis.periodic_orbits.orbit_linearization]:
``dz_{j+1} = A_j dz_j + B_j u_j``) into the gains of [`OGY`][agents.controllers.OGY]. It is
control design, not a diagnostic, so it sits with the controllers (analysis does not use it).
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["periodic_lqr", "LQR_TOL", "LQR_MAX_SWEEPS"]

#: Relative change of the gains below which the periodic Riccati sweeps stop.
LQR_TOL = 1e-12
#: Most backward sweeps of the periodic Riccati recursion.
LQR_MAX_SWEEPS = 500


def periodic_lqr(A: np.ndarray, B: np.ndarray, Q, R: float, *, tol: float = LQR_TOL,
                 max_sweeps: int = LQR_MAX_SWEEPS) -> np.ndarray:
    """Gains ``K_j`` (n, 2) of the periodic discrete LQR ``u_j = -K_j dz_j`` along an orbit.

    Minimises ``sum dz' Q dz + R u^2`` for ``dz_{j+1} = A_j dz_j + B_j u_j`` (j periodic mod n)
    by sweeping the periodic Riccati recursion backward until the gains converge (relative
    change below ``tol``). Large ``R`` approaches the minimum-energy stabilising control (the
    unstable multiplier mirrored into the unit circle).
    """
    n = len(A)
    Q = float(Q) * np.eye(2) if np.ndim(Q) == 0 else np.asarray(Q, dtype=float)
    if Q.shape != (2, 2):
        raise ValueError(f"Q must be a scalar (times I) or a 2x2 matrix, got shape {Q.shape}")
    if not (math.isfinite(R) and R > 0):
        raise ValueError(f"R={R!r} is out of range: allowed R > 0")
    Pm = Q.copy()
    K = np.zeros((n, 2))
    for _ in range(max_sweeps):
        K_old = K.copy()
        for j in range(n - 1, -1, -1):
            a, b = A[j], B[j]
            Pb = Pm @ b
            den = R + b @ Pb
            K[j] = (Pb @ a) / den
            Pm = Q + a.T @ Pm @ a - np.outer(a.T @ Pb, Pb @ a) / den
            Pm = 0.5 * (Pm + Pm.T)
        if np.max(np.abs(K - K_old)) <= tol * max(1.0, np.max(np.abs(K))):
            break
    return K
