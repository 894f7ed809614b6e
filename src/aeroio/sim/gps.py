"""A GPS-grade velocity reference made from ground truth: what a user without motion capture
has (a GPS receiver's or the flight controller's velocity) — slow, delayed, noisy and biased.

Used to measure training without motion capture on data sets that have it."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from aeroio.errors import AeroioError
from aeroio.geometry import interp_vectors, slerp_quaternions
from aeroio.log.types import GroundTruth


@dataclass(frozen=True)
class GpsReference:
    """How ground truth is degraded (per axis, world frame)."""

    noise: float = 0.2
    """White velocity noise, m/s (standard deviation per axis)."""
    rate: float = 5.0
    """Output rate, Hz."""
    latency: float = 0.2
    """Delay of the reported velocity behind its timestamp, s."""
    bias: float = 0.1
    """Standard deviation of a slowly varying (first-order Gauss–Markov) bias, m/s."""
    bias_tau: float = 30.0
    """Correlation time of that bias, s."""
    seed: int = 0

    def __post_init__(self) -> None:
        for name in ("noise", "latency", "bias"):
            x = getattr(self, name)
            if not (isinstance(x, int | float) and math.isfinite(x) and x >= 0):
                raise AeroioError(f"reference degrade option {name} must be a number ≥ 0, "
                                  f"got {x!r}")
        for name in ("rate", "bias_tau"):
            x = getattr(self, name)
            if not (isinstance(x, int | float) and math.isfinite(x) and x > 0):
                raise AeroioError(f"reference degrade option {name} must be a number > 0, "
                                  f"got {x!r}")


def gauss_markov(n: int, dt: float, sigma: float, tau: float, rng: np.random.Generator
                 ) -> np.ndarray:
    """(n, 3) stationary first-order Gauss–Markov process of std ``sigma`` and correlation time
    ``tau`` s sampled every ``dt`` s: b_{k+1} = φ b_k + sqrt(1 − φ²) σ ξ, φ = exp(−dt/τ)."""
    phi = math.exp(-dt / tau)
    xi = rng.standard_normal((n, 3))
    b = np.empty((n, 3))
    b[0] = sigma * xi[0]
    for k in range(1, n):
        b[k] = phi * b[k - 1] + math.sqrt(1 - phi * phi) * sigma * xi[k]
    return b


def gps_reference(gt: GroundTruth, spec: GpsReference, rng: np.random.Generator) -> GroundTruth:
    """The reference a GPS-grade source would report for the truth ``gt``.

    Samples at ``spec.rate`` Hz stamped t_k report v(t_k − latency) + b(t_k) + n_k, with n white
    (σ = ``noise``) and b a Gauss–Markov process (σ = ``bias``, correlation time ``bias_tau``):
    b_{k+1} = φ b_k + sqrt(1 − φ²) σ_b ξ, φ = exp(−Δt/τ). Position is delayed likewise; attitude
    (a flight controller's, from its IMU) is the truth at t_k."""
    t = np.arange(gt.t[0] + spec.latency, gt.t[-1], 1.0 / spec.rate)
    if t.size < 2:
        raise AeroioError(f"ground truth of {gt.t[-1] - gt.t[0]:.2f} s is too short for a "
                          f"{spec.rate} Hz reference delayed by {spec.latency} s")
    b = gauss_markov(t.size, 1.0 / spec.rate, spec.bias, spec.bias_tau, rng)
    delayed = t - spec.latency
    v = interp_vectors(delayed, gt.t, gt.v) + b + spec.noise * rng.standard_normal((t.size, 3))
    return GroundTruth(t, interp_vectors(delayed, gt.t, gt.p), slerp_quaternions(t, gt.t, gt.q),
                       v)
