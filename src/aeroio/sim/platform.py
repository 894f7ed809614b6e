"""A simulated platform fitted to a user's vehicle (``aeroio fit-platform``), saved as TOML.

What logs identify — the mass-normalised aerodynamics of equation (2), the rotor-speed range, the
IMU's rate, noise and vibration, its turn-on biases, the rotor telemetry (rate, quantisation,
latency, dropouts) and the ground truth's rate and noise — overrides a base preset; what they do
not (mass, inertia, arm, drag torque, motor time constant) comes from the base preset and the
file says so. Any command taking ``--platform`` accepts a preset name or such a file. Its
``[randomise]`` table spreads each simulated flight of a data set around the fitted values
(domain randomisation), gives the speed, acceleration and heading envelope the trajectories
cover, and names the logs' routes a share of them replays.
"""

from __future__ import annotations

import dataclasses
import json
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import NamedTuple

import numpy as np

from aeroio.errors import AeroioError
from aeroio.files import read_toml
from aeroio.sim.aero import AeroCoeffs
from aeroio.sim.params import QuadParams, get_preset
from aeroio.sim.sensors import GtConfig, ImuConfig, RotorConfig

GENERIC_TOP_SPEED = 6.0
"""m/s: simulated data sets draw each flight's top speed in 1 m/s .. this (or faster, see
:attr:`Randomisation.top_speed`)."""


@dataclass(frozen=True)
class Randomisation:
    """Domain randomisation around the fitted values, drawn per simulated flight, the flight
    envelope the simulated trajectories cover and the logs' routes they replay (the
    ``[randomise]`` table of a platform file)."""

    drag: float = 0.0
    """Relative spread (log-normal σ) of each drag coefficient λ, k of equation (2), e.g. 0.25:
    the fit trades them off over the logs' narrow rotor-speed band. 0 by default: on DIDO,
    spreads of 0.25 / 0.05 / 0.1 m/s² / 0.3 / 10 ms did not lower the real error of a
    simulation-only model (docs/results.md)."""
    alpha: float = 0.0
    """Relative spread of the thrust coefficient α (e.g. 0.05)."""
    acc_offset: float = 0.0
    """m/s², spread of the accelerometer offset against equation (2), per axis (e.g. 0.1)."""
    noise: float = 0.0
    """Relative spread of the IMU white noise and vibration (e.g. 0.3)."""
    latency: float = 0.0
    """s: rotor-telemetry latency drawn uniformly within ± this of the fitted one."""
    force_offset: float = 0.0
    """m/s², spread (σ, per axis) of the vehicle's force offset (the thrust map's constant), e.g.
    0.5: Blackbird's clover and egg flights differ by 1.3 m/s² in it."""
    speed_max: float | None = None
    """m/s, the fastest speed in the logs (99.5th percentile of |v|; None: not known)."""
    beyond: float = 1.25
    """Trajectories reach up to this times ``speed_max`` (and at least the generic presets'
    6 m/s: a speed range as wide as that of the generic data sets, not just the logs', is what
    transferred on DIDO)."""
    accel_max: float | None = None
    """m/s², the largest acceleration in the logs (99.5th percentile of |v̇|; None: not known):
    position-mode simulated flights stay within ``beyond`` × this (their size grows)."""
    heading_offset: float | None = None
    """deg: the logs keep the heading locked this angle to the right of the horizontal
    velocity (Blackbird's "yaw forward" flights: 82°); position-mode simulated flights then turn
    with their velocity the same way (manual ones keep a free heading). None: the logs' heading
    wanders, and so does the simulated one."""
    routes: str | None = None
    """The logs' routes (``fit-platform`` writes ``NAME.routes.npz`` beside the file; a
    relative path is relative to the platform file): a share ``replay`` of the simulated flights
    flies pieces of them (:mod:`aeroio.sim.routes`). None: patterns and random waypoints only."""
    replay: float = 0.5
    """Share of a data set's flights that fly a logged route (with ``routes``), in 0…1."""

    @property
    def top_speed(self) -> float:
        """m/s: the fastest top speed a simulated flight of this platform draws."""
        if self.speed_max is None:
            return GENERIC_TOP_SPEED
        return max(GENERIC_TOP_SPEED, self.beyond * self.speed_max)

    @property
    def top_accel(self) -> float | None:
        """m/s²: the peak acceleration simulated position-mode flights keep within (None: any)."""
        return None if self.accel_max is None else self.beyond * self.accel_max

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            x = getattr(self, f.name)
            if f.name == "routes":
                if x is not None and not isinstance(x, str):
                    raise AeroioError(f"platform randomise.routes must be a file name, got {x!r}")
                continue
            if f.name in ("speed_max", "accel_max", "heading_offset") and x is None:
                continue
            if f.name == "heading_offset":
                if isinstance(x, bool) or not isinstance(x, int | float) \
                        or not -180 <= x <= 180:
                    raise AeroioError(f"platform randomise.heading_offset must be in −180…180 "
                                      f"degrees, got {x!r}")
                continue
            if not isinstance(x, int | float) or isinstance(x, bool) or not np.isfinite(x) \
                    or x < 0:
                raise AeroioError(f"platform randomise.{f.name} must be a number ≥ 0, got {x!r}")
        if self.replay > 1:
            raise AeroioError(f"platform randomise.replay must be in 0…1, got {self.replay}")
        if any(x is not None and x <= 0 for x in (self.speed_max, self.accel_max)) \
                or self.beyond < 1:
            raise AeroioError("platform randomise: speed_max and accel_max must be > 0 and "
                              "beyond ≥ 1")


class FlightDraw(NamedTuple):
    """One simulated flight's values drawn by :meth:`PlatformModel.draw`."""

    aero: AeroCoeffs
    imu: ImuConfig
    rotors: RotorConfig
    force_offset: tuple[float, float, float]
    """m/s², body."""


@dataclass(frozen=True)
class PlatformModel:
    """A fitted platform: the base preset plus what the logs identified."""

    base: str = "fpv5"
    """Preset for what the logs cannot identify (mass, inertia, arm, c_Q, motor time constant)."""
    aero: AeroCoeffs = field(default_factory=lambda: get_preset("fpv5").aero)
    omega_min: float = 250.0
    """rad/s."""
    omega_max: float = 3400.0
    """rad/s."""
    force_offset: tuple[float, float, float] = (0.0, 0.0, 0.0)
    """m/s², body: the vehicle's constant specific force beside equation (2)
    (:attr:`QuadParams.force_offset`)."""
    imu: ImuConfig = field(default_factory=ImuConfig)
    rotors: RotorConfig = field(default_factory=RotorConfig)
    gt: GtConfig = field(default_factory=GtConfig)
    randomise: Randomisation = field(default_factory=Randomisation)
    fit: dict = field(default_factory=dict)
    """How each value was found and its goodness of fit (informational)."""

    def __post_init__(self) -> None:
        f = np.asarray(self.force_offset, dtype=object)
        if f.shape != (3,) or not all(isinstance(x, int | float) and not isinstance(x, bool)
                                      and np.isfinite(x) for x in f):
            raise AeroioError(f"platform force_offset must be three numbers (m/s², body x, y, "
                              f"z), got {self.force_offset!r}")
        object.__setattr__(self, "force_offset", tuple(float(x) for x in f))

    def quad(self) -> QuadParams:
        """The vehicle for the simulator: thrust coefficient c_T = α·m with the base's mass."""
        q = get_preset(self.base)
        return dataclasses.replace(q, name=f"fitted-{self.base}", c_T=self.aero.alpha * q.mass,
                                   aero=self.aero, omega_min=self.omega_min,
                                   omega_max=self.omega_max,
                                   force_offset=self.force_offset)

    def draw(self, rng: np.random.Generator) -> FlightDraw:
        """One flight's aerodynamics, IMU, rotor telemetry and force offset, randomised around
        the fit."""
        r = self.randomise
        a = self.aero
        drag = {k: getattr(a, k) * float(np.exp(r.drag * rng.standard_normal()))
                for k in ("lam_x", "lam_y", "k1", "k2", "k3", "k4", "k5", "k6")}
        aero = dataclasses.replace(a, **drag, alpha=a.alpha * float(
            np.exp(r.alpha * rng.standard_normal())))

        def spread() -> float:
            return float(np.exp(r.noise * rng.standard_normal()))

        i = self.imu
        ox, oy, oz = (float(o) for o in np.asarray(i.acc_offset)
                      + r.acc_offset * rng.standard_normal(3))
        imu = dataclasses.replace(
            i, acc_noise=i.acc_noise * spread(), gyr_noise=i.gyr_noise * spread(),
            acc_vibration=i.acc_vibration * spread(), gyr_vibration=i.gyr_vibration * spread(),
            acc_offset=(ox, oy, oz))
        lat = self.rotors.latency + r.latency * float(rng.uniform(-1.0, 1.0))
        fx, fy, fz = (float(f) for f in np.asarray(self.force_offset)
                      + r.force_offset * rng.standard_normal(3))
        return FlightDraw(aero, imu, dataclasses.replace(self.rotors, latency=lat), (fx, fy, fz))

    def save(self, path: str | Path) -> Path:
        """Write the model as TOML (one table per part)."""
        path = Path(path)
        lines = ["# aeroio platform model (aeroio fit-platform); values in SI units",
                 f"base = {json.dumps(self.base)}", f"omega_min = {self.omega_min!r}",
                 f"omega_max = {self.omega_max!r}",
                 f"force_offset = {json.dumps([float(x) for x in self.force_offset])}"]
        for name in ("aero", "imu", "rotors", "gt", "randomise"):
            lines += ["", f"[{name}]"]
            for k, v in dataclasses.asdict(getattr(self, name)).items():
                if k == "routes" and v is not None:  # beside the file, or where it lies
                    v = os.path.relpath(Path(v).resolve(), path.resolve().parent)
                if v is not None:  # TOML has no null: an absent key is the default
                    lines.append(f"{k} = {json.dumps(v)}")
        lines += ["", "[fit]"]
        lines += [f"{k} = {json.dumps(v)}" for k, v in self.fit.items()]
        path.write_text("\n".join(lines) + "\n")
        return path

    @staticmethod
    def load(path: str | Path) -> PlatformModel:
        path = Path(path)
        d = read_toml(path, "platform file")
        try:
            parts = {"aero": AeroCoeffs, "imu": ImuConfig, "rotors": RotorConfig, "gt": GtConfig,
                     "randomise": Randomisation}
            kw = {k: cls(**{f: tuple(v) if isinstance(v, list) else v
                            for f, v in d.pop(k).items()})
                  for k, cls in parts.items() if k in d}
            if "force_offset" in d:
                d["force_offset"] = tuple(d["force_offset"])
            r = kw.get("randomise")
            if isinstance(r, Randomisation) and r.routes is not None:
                routes = (path.parent / r.routes).resolve()
                if not routes.exists():
                    raise AeroioError(f"{path}: routes file {routes} not found")
                kw["randomise"] = dataclasses.replace(r, routes=str(routes))
            return PlatformModel(**kw, **d)
        except TypeError as e:
            raise AeroioError(f"{path}: {e}") from None


def load_platform(name: str, aero: AeroCoeffs | None = None,
                  force_offset: tuple[float, float, float] | None = None
                  ) -> tuple[QuadParams, PlatformModel | None]:
    """A preset name or a platform file (``.toml``): the vehicle (with ``aero`` and
    ``force_offset`` m/s² body instead of its own when given: one randomised flight), and the
    model when a file."""
    if name.endswith(".toml"):
        model = PlatformModel.load(name)
        get_preset(model.base)  # a clear error for an unknown base
        if aero is not None:
            model = dataclasses.replace(model, aero=aero)
        if force_offset is not None:
            model = dataclasses.replace(model, force_offset=force_offset)
        return model.quad(), model
    q = get_preset(name)
    if aero is not None:
        q = dataclasses.replace(q, aero=aero, c_T=aero.alpha * q.mass)
    if force_offset is not None:
        fx, fy, fz = (float(f) for f in force_offset)
        q = dataclasses.replace(q, force_offset=(fx, fy, fz))
    return q, None
