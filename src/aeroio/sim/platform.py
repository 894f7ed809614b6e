"""A simulated platform fitted to a user's vehicle (``aeroio fit-platform``), saved as TOML.

What logs identify — the mass-normalised aerodynamics of equation (2), the rotor-speed range, the
IMU's rate, noise and vibration, its turn-on biases, the rotor telemetry (rate, quantisation,
latency, dropouts) and the ground truth's rate and noise — overrides a base preset; what they do
not (mass, inertia, arm, drag torque, motor time constant) comes from the base preset and the
file says so. Any command taking ``--platform`` accepts a preset name or such a file.
"""

from __future__ import annotations

import dataclasses
import json
from dataclasses import dataclass, field
from pathlib import Path

from aeroio.errors import AeroioError
from aeroio.files import read_toml
from aeroio.sim.aero import AeroCoeffs
from aeroio.sim.params import QuadParams, get_preset
from aeroio.sim.sensors import GtConfig, ImuConfig, RotorConfig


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
    imu: ImuConfig = field(default_factory=ImuConfig)
    rotors: RotorConfig = field(default_factory=RotorConfig)
    gt: GtConfig = field(default_factory=GtConfig)
    fit: dict = field(default_factory=dict)
    """How each value was found and its goodness of fit (informational)."""

    def quad(self) -> QuadParams:
        """The vehicle for the simulator: thrust coefficient c_T = α·m with the base's mass."""
        q = get_preset(self.base)
        return dataclasses.replace(q, name=f"fitted-{self.base}", c_T=self.aero.alpha * q.mass,
                                   aero=self.aero, omega_min=self.omega_min,
                                   omega_max=self.omega_max)

    def save(self, path: str | Path) -> Path:
        """Write the model as TOML (one table per part)."""
        path = Path(path)
        lines = ["# aeroio platform model (aeroio fit-platform); values in SI units",
                 f"base = {json.dumps(self.base)}", f"omega_min = {self.omega_min!r}",
                 f"omega_max = {self.omega_max!r}"]
        for name in ("aero", "imu", "rotors", "gt"):
            lines += ["", f"[{name}]"]
            for k, v in dataclasses.asdict(getattr(self, name)).items():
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
            parts = {"aero": AeroCoeffs, "imu": ImuConfig, "rotors": RotorConfig, "gt": GtConfig}
            kw = {k: cls(**{f: tuple(v) if isinstance(v, list) else v
                            for f, v in d.pop(k).items()})
                  for k, cls in parts.items() if k in d}
            return PlatformModel(**kw, **d)
        except TypeError as e:
            raise AeroioError(f"{path}: {e}") from None


def load_platform(name: str) -> tuple[QuadParams, PlatformModel | None]:
    """A preset name or a platform file (``.toml``): the vehicle, and the model when a file."""
    if name.endswith(".toml"):
        model = PlatformModel.load(name)
        get_preset(model.base)  # a clear error for an unknown base
        return model.quad(), model
    return get_preset(name), None
