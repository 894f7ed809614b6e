"""Aiding-sensor models applied to the simulated truth: magnetometer, barometer and GPS, at the
levels of consumer autopilot hardware (defaults below; ``aeroio simulate --no-sensors`` leaves
them out).

* magnetometer: the world field ``field`` (µT, ENU; the default is mid-latitude Europe, 49 µT at
  an inclination of 66°) seen through soft iron (I + a random symmetric matrix of std
  ``soft_iron``) plus hard iron ``hard_iron`` (µT, body; by default what an autopilot's own
  calibration leaves, as its logs and streams carry the field), a motor-current field along
  body z that grows with (ω/ω_hover)², disturbances (a steel structure flown past:
  ``disturbance`` µT for about a second, ``disturbance_rate`` per second) and white noise;
* barometer: height above the datum ``datum`` (m), with a random-walk drift of density
  ``baro_drift`` (m/√s, weather and temperature) and white noise;
* GPS: fixes at ``gps_rate`` Hz, stamped ``gps_latency`` s after the instant they describe, with
  white position and velocity noise and a slowly varying (Gauss–Markov) position bias."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from aeroio.sim.gps import gauss_markov

if TYPE_CHECKING:
    from aeroio.log.types import Barometer, Gps, Magnetometer

Vec3 = tuple[float, float, float]


@dataclass(frozen=True)
class AidingConfig:
    """Aiding sensors of a simulated flight."""

    enabled: bool = True
    """Simulate the magnetometer, barometer and GPS (off: the IMU, rotors and truth only)."""
    mag_rate: float = 50.0
    """Magnetometer rate, Hz."""
    field: Vec3 = (0.0, 20.0, -44.6)
    """Earth field, µT world ENU (north 20, down 44.6: 49 µT, inclination 66°)."""
    hard_iron: Vec3 = (1.5, -1.0, 2.0)
    """Hard-iron offset, µT body: what an autopilot's calibration leaves (PX4 and ArduPilot log
    and stream the field calibrated; a raw sensor's is tens of µT)."""
    soft_iron: float = 0.01
    """Std of the soft-iron matrix's deviation from identity (symmetric, drawn per flight)."""
    motor_field: float = 1.0
    """Motor-current field at hover, µT along body z (∝ (ω/ω_hover)²)."""
    disturbance: float = 25.0
    """Magnitude of a field disturbance, µT."""
    disturbance_rate: float = 0.01
    """Disturbances per second (each about 1 s)."""
    mag_noise: float = 0.3
    """Magnetometer white noise, µT per axis."""
    baro_rate: float = 50.0
    """Barometer rate, Hz."""
    datum: float = 120.0
    """Height of the flight's origin above the barometer's datum, m."""
    baro_drift: float = 0.01
    """Barometer drift random walk, m/√s."""
    baro_noise: float = 0.3
    """Barometer white noise, m."""
    gps_rate: float = 5.0
    """GPS fix rate, Hz."""
    gps_latency: float = 0.11
    """s between the instant a fix describes and its timestamp."""
    gps_pos_noise: float = 0.5
    """GPS horizontal position white noise, m per axis (vertical: twice this)."""
    gps_bias: float = 0.5
    """Std of the slowly varying GPS position bias, m per axis (correlation time 60 s)."""
    gps_vel_noise: float = 0.1
    """GPS velocity white noise, m/s per axis."""


GPS_BIAS_TAU = 60.0
"""s: correlation time of the GPS position bias."""


def magnetometer(t: np.ndarray, q: np.ndarray, rotor_ratio: np.ndarray, cfg: AidingConfig,
                 rng: np.random.Generator) -> Magnetometer:
    """Samples at ``cfg.mag_rate`` from truth t (N,) s, q (N, 4) body→world, ω/ω_hover (N,)."""
    from scipy.spatial.transform import Rotation

    from aeroio.geometry import TIME_TOL, slerp_quaternions
    from aeroio.log.types import Magnetometer
    ts = np.arange(t[0], t[-1] + TIME_TOL, 1.0 / cfg.mag_rate)
    Rb = Rotation.from_quat(slerp_quaternions(ts, t, q)).inv()
    m = Rb.apply(np.asarray(cfg.field, np.float64))
    A = rng.normal(0, cfg.soft_iron, (3, 3))
    m = m @ (np.eye(3) + 0.5 * (A + A.T)).T + np.asarray(cfg.hard_iron, np.float64)
    m[:, 2] += cfg.motor_field * np.interp(ts, t, rotor_ratio) ** 2
    for start in rng.uniform(t[0], t[-1], rng.poisson(cfg.disturbance_rate * (t[-1] - t[0]))):
        d = rng.normal(size=3)
        on = np.exp(-0.5 * ((ts - start) / 0.4) ** 2)
        m += np.outer(on, cfg.disturbance * d / np.linalg.norm(d))
    return Magnetometer(ts, m + rng.normal(0, cfg.mag_noise, m.shape))


def barometer(t: np.ndarray, p: np.ndarray, cfg: AidingConfig, rng: np.random.Generator
              ) -> Barometer:
    """Heights at ``cfg.baro_rate`` from truth t (N,) s, p (N, 3) m world."""
    from aeroio.geometry import TIME_TOL
    from aeroio.log.types import Barometer
    ts = np.arange(t[0], t[-1] + TIME_TOL, 1.0 / cfg.baro_rate)
    drift = np.cumsum(rng.normal(0, cfg.baro_drift / math.sqrt(cfg.baro_rate), ts.size))
    h = np.interp(ts, t, p[:, 2]) + cfg.datum + drift
    return Barometer(ts, h + rng.normal(0, cfg.baro_noise, ts.size))


def gps(t: np.ndarray, p: np.ndarray, v: np.ndarray, cfg: AidingConfig,
        rng: np.random.Generator) -> Gps:
    """Fixes at ``cfg.gps_rate`` from truth t (N,) s, p (N, 3) m, v (N, 3) m/s world: each
    stamped ``gps_latency`` s after the instant it describes; positions about the first fix."""
    from aeroio.geometry import TIME_TOL, interp_vectors
    from aeroio.log.types import Gps
    ts = np.arange(t[0] + cfg.gps_latency, t[-1] + TIME_TOL, 1.0 / cfg.gps_rate)
    at = ts - cfg.gps_latency
    noise = rng.normal(0, cfg.gps_pos_noise, (ts.size, 3)) * np.array([1.0, 1.0, 2.0])
    bias = gauss_markov(ts.size, 1.0 / cfg.gps_rate, cfg.gps_bias, GPS_BIAS_TAU, rng)
    pos = interp_vectors(at, t, p) + noise + bias
    vel = interp_vectors(at, t, v) + rng.normal(0, cfg.gps_vel_noise, (ts.size, 3))
    return Gps(ts, pos - pos[0], vel)
