"""Vehicle parameters and the four platform presets.

Every number is either fitted with ``aeroio fit-aero`` on the shared real data (values recorded
below with the command that produced them) or taken from the publisher of the platform; where
neither exists the value is an engineering estimate and says so.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from aeroio.geometry import G0
from aeroio.sim.aero import AeroCoeffs


@dataclass(frozen=True)
class QuadParams:
    """Rigid-body, rotor and aerodynamic parameters of an X-configuration quadrotor.

    Rotor i sits at (±arm/√2, ±arm/√2) in the body frame (FLU), order: front-right, rear-left,
    front-left, rear-right; rotors 0 and 1 spin one way, 2 and 3 the other."""

    name: str
    mass: float
    """kg."""
    inertia: tuple[float, float, float]
    """Principal moments of inertia (Jxx, Jyy, Jzz), kg·m²."""
    arm: float
    """Distance from the centre of mass to each rotor axis, m."""
    c_T: float
    """Thrust coefficient, N/(rad/s)²: thrust_i = c_T ωᵢ²."""
    c_Q: float
    """Drag-torque coefficient, N·m/(rad/s)²."""
    motor_tau: float
    """First-order motor time constant, s."""
    omega_min: float
    """Idle rotor speed, rad/s."""
    omega_max: float
    """Maximum rotor speed, rad/s."""
    aero: AeroCoeffs = field(default_factory=lambda: AeroCoeffs(0, 0, 0, 0, 0, 0, 0, 0, 0))
    """Equation (2) drag coefficients (``aero.alpha`` is informational: thrust uses c_T/m)."""
    force_offset: tuple[float, float, float] = (0.0, 0.0, 0.0)
    """m/s², body frame: a constant specific force beside equation (2) — over a real vehicle's
    narrow rotor-speed band its thrust map is affine in ω², not proportional (what
    ``fit-platform`` finds in the constant of the equation (2) fit that the accelerometer's own
    bias does not explain)."""

    @property
    def hover_speed(self) -> float:
        """Rotor speed at hover, rad/s: 4 c_T ω² / m + force_offset_z = g."""
        return float(np.sqrt(self.mass * (G0 - self.force_offset[2]) / (4 * self.c_T)))

    def vector(self) -> np.ndarray:
        """Flat float64 array read by the compiled dynamics kernel (see :mod:`.dynamics`);
        [10:19] are equation (2)'s coefficients in :meth:`AeroCoeffs.as_array` order, with the
        thrust coefficient α = c_T / m the dynamics fly with; [19:22] the force offset."""
        a = self.aero
        return np.array([self.mass, *self.inertia, self.arm, self.c_T, self.c_Q, self.motor_tau,
                         self.omega_min, self.omega_max, a.lam_x, a.lam_y, a.k1, a.k2, a.k3,
                         a.k4, a.k5, a.k6, self.c_T / self.mass, *self.force_offset],
                        dtype=np.float64)

    def with_aero(self, aero: AeroCoeffs) -> QuadParams:
        return replace(self, aero=aero)


def _preset(name: str, mass: float, alpha: float, aero: AeroCoeffs, **kw: Any) -> QuadParams:
    """A preset whose thrust coefficient follows from the fitted α of equation (2): c_T = α·m."""
    return QuadParams(name=name, mass=mass, c_T=alpha * mass, aero=replace(aero, alpha=alpha),
                      **kw)


# Fitted with `aeroio fit-aero ../shared/data/dido/*` (13 `v_*` flights, 34 372 samples at 100 Hz):
# R² x 0.68, y 0.70, z 0.95; RMS 0.11, 0.12, 0.17 m/s². At DIDO's low speeds (≤ 2.5 m/s) and
# narrow rotor-speed band, λ and k₁ are nearly collinear: the fit puts the linear drag in k₁.
DIDO_AERO = AeroCoeffs(lam_x=0.0, lam_y=5.37e-8, k1=0.2348, k2=0.0339, k3=0.1587, k4=0.0183,
                       k5=0.2295, k6=0.0125, alpha=1.0251e-6)
# Fitted with `aeroio fit-aero ../shared/data/neurobem/*.mat` (3 segments, 9 696 samples, up to
# 11.3 m/s): R² x 0.95, y 0.97, z 0.93; RMS 0.22, 0.14, 0.66 m/s².
NEUROBEM_AERO = AeroCoeffs(lam_x=1.466e-7, lam_y=1.374e-7, k1=0.0356, k2=0.0, k3=0.0122,
                           k4=0.0073, k5=0.2917, k6=0.0304, alpha=2.0576e-6)
# Fitted with `aeroio fit-aero ../shared/data/blackbird/clover/yawForward/maxSpeed5p0/train`
# (collective rotor speed): R² x 0.93, y 0.95, z 0.96. α = 1.98e-6 agrees with the publisher's
# C_T/m = 2.03e-8 N/RPM² · (60/2π)² / 0.915 kg = 2.02e-6 within 2 %.
BLACKBIRD_AERO = AeroCoeffs(lam_x=2.289e-7, lam_y=1.263e-7, k1=0.0116, k2=0.0, k3=0.2385,
                            k4=0.0, k5=0.1981, k6=0.0349, alpha=1.9829e-6)

PRESETS: dict[str, QuadParams] = {
    # DIDO (Zhang et al. 2022): ~1 kg quadrotor; hover at ≈14.5 kRPM = 1518 rad/s matches the
    # fitted α (sqrt(9.81 / (4 α)) = 1547 rad/s). Arm, inertia and motor limits are estimates
    # for a 1 kg, 330 mm-class frame.
    "dido": _preset("dido", 1.0, DIDO_AERO.alpha, DIDO_AERO, inertia=(6.0e-3, 6.0e-3, 1.1e-2),
                    arm=0.165, c_Q=1.6e-8, motor_tau=0.03, omega_min=300.0, omega_max=2600.0),
    # Blackbird (Antonini et al. 2018): 0.915 kg (publisher). Inertia (4.9, 4.9, 6.9)e-3 kg·m²,
    # 20 ms motor time constant and 2200 rad/s limit as in FlightGoggles' vehicle model of it;
    # arm and c_Q are estimates. Hover at 1101 rad/s matches the log's collective speed.
    "blackbird": _preset("blackbird", 0.915, BLACKBIRD_AERO.alpha, BLACKBIRD_AERO,
                         inertia=(4.9e-3, 4.9e-3, 6.9e-3), arm=0.17, c_Q=2.6e-8,
                         motor_tau=0.02, omega_min=300.0, omega_max=2200.0),
    # NeuroBEM (Bauersfeld et al. 2021): 0.772 kg racer, inertia diag(2.5, 2.1, 4.3)e-3 kg·m²
    # (publisher). Rotor speeds reach ≈1650 rad/s at 11 m/s in the shared segments; 5-inch
    # propellers: arm 0.125 m, motor limit 3000 rad/s (estimate).
    "neurobem": _preset("neurobem", 0.772, NEUROBEM_AERO.alpha, NEUROBEM_AERO,
                        inertia=(2.5e-3, 2.1e-3, 4.3e-3), arm=0.125, c_Q=1.9e-8,
                        motor_tau=0.025, omega_min=300.0, omega_max=3000.0),
    # AI-IO's platform class (SpeedyBee Bee35 chassis, F7 stack, BMI270, bidirectional DShot):
    # estimates for a 0.65 kg FPV quadrotor: hover ≈1400 rad/s (α = g / (4·1400²)), thrust-to-
    # weight ≈ 6 at 3400 rad/s, enough for the dataset's 14 m/s "high" flights. Drag: NeuroBEM's
    # fitted racer coefficients (the closest measured airframe).
    "fpv5": _preset("fpv5", 0.65, G0 / (4 * 1400.0**2), NEUROBEM_AERO,
                    inertia=(1.6e-3, 1.6e-3, 2.8e-3), arm=0.11, c_Q=1.7e-8, motor_tau=0.02,
                    omega_min=250.0, omega_max=3400.0),
}


def get_preset(name: str) -> QuadParams:
    """The preset called ``name`` (one of :data:`PRESETS`)."""
    from aeroio.errors import AeroioError

    try:
        return PRESETS[name]
    except KeyError:
        raise AeroioError(f"unknown platform {name!r} (choose from {', '.join(PRESETS)})") from None
