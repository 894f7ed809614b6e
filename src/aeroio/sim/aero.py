"""The AI-IO aerodynamic model, paper equation (2), in body-frame specific-force form:

    ã_x = −λ_x ω_m² v_x − k₁ v_x − k₂ v_x|v_x|
    ã_y = −λ_y ω_m² v_y − k₃ v_y − k₄ v_y|v_y|
    ã_z = 4 α ω_m²      − k₅ v_z − k₆ v_z|v_z|

with ω_m² = mean of ωᵢ² (rad/s)², v the body-frame airspeed (m/s) and ã in m/s². The paper writes
the quadratic terms as k v²; aeroio uses k v|v| so that drag always opposes motion. Noise and biases
belong to the sensor model, not here.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit


@dataclass(frozen=True)
class AeroCoeffs:
    """Coefficients of equation (2). Units: λ in s/rad² ·(1/s)… i.e. m/s² per (rad/s)²·(m/s);
    k₁,k₃,k₅ in 1/s; k₂,k₄,k₆ in 1/m; α in m/s² per (rad/s)² (α = c_T / m)."""

    lam_x: float
    lam_y: float
    k1: float
    k2: float
    k3: float
    k4: float
    k5: float
    k6: float
    alpha: float

    def as_array(self) -> np.ndarray:
        """(9,) in the order lam_x, lam_y, k1..k6, alpha."""
        return np.array([self.lam_x, self.lam_y, self.k1, self.k2, self.k3, self.k4, self.k5,
                         self.k6, self.alpha])


@njit(cache=True, nogil=True)
def eq2(c, vb0, vb1, vb2, w2):
    """Equation (2), the one place it is written: body specific force (f_x, f_y, f_z) m/s² from
    the coefficients ``c`` (9,) in :meth:`AeroCoeffs.as_array` order, body airspeed (vb0, vb1,
    vb2) m/s and mean squared rotor speed ``w2`` (rad/s)². Scalar arithmetic (no allocation: the
    simulator's inner loop calls it)."""
    return (-c[0] * w2 * vb0 - c[2] * vb0 - c[3] * vb0 * abs(vb0),
            -c[1] * w2 * vb1 - c[4] * vb1 - c[5] * vb1 * abs(vb1),
            4.0 * c[8] * w2 - c[6] * vb2 - c[7] * vb2 * abs(vb2))


@njit(cache=True)
def _eq2_rows(c, v, w2):
    f = np.empty((v.shape[0], 3))
    for i in range(v.shape[0]):
        f[i, 0], f[i, 1], f[i, 2] = eq2(c, v[i, 0], v[i, 1], v[i, 2], w2[i])
    return f


def specific_force(coeffs: AeroCoeffs | np.ndarray, v_body: np.ndarray,
                   omega_sq_mean: np.ndarray) -> np.ndarray:
    """Equation (2) over samples: body specific force (N, 3) m/s² from body airspeed ``v_body``
    (N, 3) m/s and mean squared rotor speed ``omega_sq_mean`` (N,) (rad/s)²; ``coeffs`` an
    :class:`AeroCoeffs` or its (9,) array."""
    c = coeffs.as_array() if isinstance(coeffs, AeroCoeffs) else np.asarray(coeffs, float)
    v = np.ascontiguousarray(np.atleast_2d(v_body), dtype=np.float64)
    w2 = np.ascontiguousarray(np.broadcast_to(np.atleast_1d(omega_sq_mean), (v.shape[0],)),
                              dtype=np.float64)
    return _eq2_rows(c, v, w2)


def regressors(v_body: np.ndarray, omega_sq_mean: np.ndarray) -> np.ndarray:
    """(N, 3, 9): d(specific force)/d(coefficients) — equation (2) is linear in its
    coefficients, so column j is :func:`specific_force` with the j-th unit coefficient vector
    (what a least-squares fit of the coefficients regresses on)."""
    return np.stack([specific_force(e, v_body, omega_sq_mean) for e in np.eye(9)], axis=2)
