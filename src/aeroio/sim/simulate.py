"""Simulate one flight: trajectory → closed-loop dynamics (RK4, ≥ 1 kHz) → sensors → FlightLog."""

from __future__ import annotations

import dataclasses
import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from aeroio.errors import AeroioError
from aeroio.log.types import FlightLog, GroundTruth, Imu, Platform, Rotors
from aeroio.sim import aiding, dynamics
from aeroio.sim.aero import AeroCoeffs
from aeroio.sim.platform import load_platform
from aeroio.sim.sensors import (
    GtConfig,
    ImuConfig,
    RotorConfig,
    ground_truth,
    imu,
    motor_commands,
    rotor_telemetry,
)
from aeroio.sim.trajectories import TrajectoryConfig, reference

GAINS = np.array([4.0, 6.0, 3.5, 4.5, 12.0, 40.0])
"""Controller gains: kp_xy, kp_z (1/s²), kv_xy, kv_z (1/s), attitude (1/s), rate (1/s)."""


@dataclass(frozen=True)
class SimConfig:
    """Everything that defines a simulated flight; saved beside every simulated log."""

    platform: str = "fpv5"
    """Preset name (dido, blackbird, neurobem, fpv5) or a platform file from ``aeroio
    fit-platform`` (:func:`with_platform` takes its IMU, rotor and ground-truth models too)."""
    trajectory: TrajectoryConfig = field(default_factory=TrajectoryConfig)
    duration: float = 60.0
    """Flight length, s."""
    seed: int = 0
    """Seed of every random choice (trajectory, noise, dropouts)."""
    sim_rate: float = 1000.0
    """Integration rate, Hz (≥ 1000)."""
    wind: tuple[float, float, float] = (0.0, 0.0, 0.0)
    """Constant wind, m/s world (aerodynamics use the relative airspeed)."""
    gust: float = 0.0
    """Standard deviation of slowly varying wind gusts, m/s."""
    imu: ImuConfig = field(default_factory=ImuConfig)
    rotors: RotorConfig = field(default_factory=RotorConfig)
    gt: GtConfig = field(default_factory=GtConfig)
    sensors: aiding.AidingConfig = field(default_factory=aiding.AidingConfig)
    """Magnetometer, barometer and GPS (:mod:`.aiding`)."""
    aero: AeroCoeffs | None = None
    """Equation (2) coefficients instead of the platform's (one randomised flight of a data
    set; None: the platform's own)."""
    force_offset: tuple[float, float, float] | None = None
    """m/s² body, the vehicle's force offset instead of the platform's (one randomised flight;
    None: the platform's own)."""

    def to_json(self) -> str:
        return json.dumps(dataclasses.asdict(self), sort_keys=True)

    @staticmethod
    def from_dict(d: dict) -> SimConfig:
        d = dict(d)
        for key, cls in (("trajectory", TrajectoryConfig), ("imu", ImuConfig),
                         ("rotors", RotorConfig), ("gt", GtConfig), ("aero", AeroCoeffs),
                         ("sensors", aiding.AidingConfig)):
            if d.get(key) is not None:  # JSON lists back to the tuples they were
                kw: dict[str, Any] = {k: tuple(v) if isinstance(v, list) else v
                                      for k, v in d[key].items()}
                d[key] = cls(**kw)
        for key in ("wind", "force_offset"):
            if d.get(key) is not None:
                d[key] = tuple(d[key])
        return SimConfig(**d)


def with_platform(cfg: SimConfig) -> SimConfig:
    """``cfg`` with the IMU, rotor-telemetry and ground-truth models of its platform file (a
    preset name leaves ``cfg`` as it is)."""
    _, model = load_platform(cfg.platform)
    if model is None:
        return cfg
    return dataclasses.replace(cfg, imu=model.imu, rotors=model.rotors, gt=model.gt)


@dataclass(frozen=True)
class SimTruth:
    """Truth at the integration rate, for tests and estimator evaluation."""

    t: np.ndarray
    """(N,) s."""
    state: np.ndarray
    """(N, 17) p, v, q (x,y,z,w), ω body, rotor speeds (see :mod:`.dynamics`)."""
    specific_force: np.ndarray
    """(N, 3) m/s² true body specific force."""
    acc_bias: np.ndarray
    """(M, 3) m/s² accelerometer bias at the IMU timestamps."""
    gyr_bias: np.ndarray
    """(M, 3) rad/s gyroscope bias at the IMU timestamps."""


def simulate_truth(cfg: SimConfig) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Closed-loop integration only: t (N,), states (N, 17), specific force (N, 3)."""
    if cfg.sim_rate < 1000:
        raise AeroioError(f"sim_rate must be ≥ 1000 Hz, got {cfg.sim_rate}")
    if cfg.duration <= 1.0:
        raise AeroioError(f"duration must exceed 1 s, got {cfg.duration}")
    quad = load_platform(cfg.platform, cfg.aero, cfg.force_offset)[0]
    rng = np.random.default_rng(cfg.seed)
    dt = 1.0 / cfg.sim_rate
    n = round(cfg.duration * cfg.sim_rate)
    t = np.arange(n + 1) * dt
    ref = reference(t[:-1], cfg.trajectory, rng)
    mode = dynamics.MODE_MANUAL if cfg.trajectory.kind == "manual" else dynamics.MODE_POSITION
    wind = np.tile(np.asarray(cfg.wind, dtype=np.float64), (n, 1))
    if cfg.gust:
        from aeroio.sim.trajectories import _smooth_noise

        wind = wind + cfg.gust * _smooth_noise(n, cfg.sim_rate, 0.2, rng, dims=3)
    x0 = np.zeros(17)
    x0[0:3] = ref[0, 0:3] if mode == dynamics.MODE_POSITION else 0.0
    x0[9] = 1.0
    yaw0 = ref[0, 9] if mode == dynamics.MODE_POSITION else rng.uniform(-np.pi, np.pi)
    x0[6:10] = [0.0, 0.0, np.sin(yaw0 / 2), np.cos(yaw0 / 2)]
    x0[13:17] = quad.hover_speed
    P = quad.vector()
    X, F = dynamics.integrate(P, dynamics.mixer_inverse(P), GAINS, x0, dt,
                              np.ascontiguousarray(ref), mode, wind)
    if not np.all(np.isfinite(X)):
        raise AeroioError("simulation diverged (non-finite state): lower the speed")
    return t, X, F


def simulate(cfg: SimConfig) -> tuple[FlightLog, SimTruth]:
    """Simulate ``cfg`` and return the flight log (sensor outputs in aeroio's conventions) and
    the truth."""
    quad = load_platform(cfg.platform, cfg.aero, cfg.force_offset)[0]
    t, X, F = simulate_truth(cfg)
    rng = np.random.default_rng(np.random.SeedSequence(cfg.seed).spawn(1)[0])
    ratio = np.sqrt(np.mean(X[:, 13:17] ** 2, axis=1)) / quad.hover_speed
    t_imu, acc, gyr, bias = imu(t, F, X[:, 10:13], ratio, cfg.imu, rng)
    rotor = X[:, 13:17]
    if cfg.rotors.command:
        rotor = motor_commands(t, rotor, quad.motor_tau, quad.omega_max)
    t_rot, rot = rotor_telemetry(t, rotor, cfg.rotors, rng)
    t_gt, p, q, v = ground_truth(t, X[:, 0:3], X[:, 6:10], X[:, 3:6], cfg.gt, rng)
    sensors: dict[str, Any] = {}
    if cfg.sensors.enabled:  # their own random stream: the IMU's and rotors' stay as they were
        arng = np.random.default_rng(np.random.SeedSequence(cfg.seed).spawn(2)[1])
        sensors = {"mag": aiding.magnetometer(t, X[:, 6:10], ratio, cfg.sensors, arng),
                   "baro": aiding.barometer(t, X[:, 0:3], cfg.sensors, arng),
                   "gps": aiding.gps(t, X[:, 0:3], X[:, 3:6], cfg.sensors, arng)}
    name = f"sim-{Path(cfg.platform).stem}-{cfg.trajectory.kind}"
    if cfg.trajectory.level:
        name += f"-{cfg.trajectory.level}"
    log = FlightLog(
        name=f"{name}-s{cfg.seed}", imu=Imu(t_imu, acc, gyr),
        rotors=Rotors(t_rot, rot, collective=cfg.rotors.collective, command=cfg.rotors.command),
        gt=GroundTruth(t_gt, p, q, v), **sensors, source="sim", origin="<simulation>",
        platform=Platform(name=quad.name, mass=quad.mass, n_motors=4),
        rotor_time_offset=0.0, conversions=(f"simulated: {cfg.to_json()}",),
    )
    return log, SimTruth(t, X, F, bias.acc, bias.gyr)
