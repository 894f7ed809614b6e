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


def specific_force(coeffs: AeroCoeffs, v_body: np.ndarray, omega_sq_mean: np.ndarray
                   ) -> np.ndarray:
    """Equation (2): body specific force (N, 3) m/s² from body airspeed ``v_body`` (N, 3) m/s and
    mean squared rotor speed ``omega_sq_mean`` (N,) (rad/s)²."""
    c = coeffs
    v = np.atleast_2d(v_body)
    w2 = np.atleast_1d(omega_sq_mean)
    ax = -c.lam_x * w2 * v[:, 0] - c.k1 * v[:, 0] - c.k2 * v[:, 0] * np.abs(v[:, 0])
    ay = -c.lam_y * w2 * v[:, 1] - c.k3 * v[:, 1] - c.k4 * v[:, 1] * np.abs(v[:, 1])
    az = 4 * c.alpha * w2 - c.k5 * v[:, 2] - c.k6 * v[:, 2] * np.abs(v[:, 2])
    return np.stack([ax, ay, az], axis=1)
