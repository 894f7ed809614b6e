"""Which shipped model suits a flight log: the model trained on the log's vehicle when aeroio
ships one, else the simulation-pretrained AI-IO network when the log has rotor speeds, else the
IMU-only AirIO-style baseline — also for the motor commands of a log without ESC telemetry:
on the shared real PX4 flights the network pretrained on simulated commands
(:data:`WITH_COMMANDS`) does worse than the IMU-only one, before fine-tuning and after
(docs/results.md)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from aeroio.log.types import FlightLog

STILL_ROTORS = 10.0
"""rad/s: rotor telemetry that never exceeds this is stationary (no usable speed)."""
STILL_COMMAND = 0.05
"""Motor commands that never exceed this fraction of full never lift the vehicle."""

VEHICLE_MODELS = {"indiflight": "aiio-indiflight", "crazyflie": "aiio-crazyflie",
                  "dido": "aiio-dido", "blackbird": "aiio-blackbird",
                  "blackbird-bag": "aiio-blackbird", "neurobem": "aiio-neurobem",
                  "sim": "aiio-sim"}
"""Vehicle (log source, or the firmware of a blackbox log) → the shipped model trained on it."""
WITH_ROTORS = "aiio-sim"
"""The model for an unknown vehicle with rotor speeds (simulation-pretrained AI-IO)."""
WITH_COMMANDS = "aiio-sim-cmd"
"""AI-IO pretrained on simulated motor commands: a start to fine-tune from (``aeroio adapt
--start``), not recommended on its own (module docstring)."""
IMU_ONLY = "airio-sim"
"""The model for a log without rotor speeds (AirIO-style, IMU only)."""


@dataclass(frozen=True)
class Recommendation:
    """``model``: the shipped model's name; ``why``: in words."""

    model: str
    why: str


def vehicle(log: FlightLog) -> str:
    """The vehicle key of ``log``: its source, or for a blackbox log its firmware."""
    if log.source == "blackbox":
        return log.platform.name.split(" ")[0].lower()
    return log.source


def rotors_usable(log: FlightLog) -> bool:
    """Whether the log has rotor telemetry that ever turns (or motor commands that ever lift)."""
    if log.rotors is None:
        return False
    still = STILL_COMMAND if log.rotors.command else STILL_ROTORS
    return float(np.max(log.rotors.speed)) > still


ADAPT = "for accuracy, one for this vehicle: aeroio adapt LOG... -o DIR"


def recommend(log: FlightLog, available: list[str]) -> Recommendation:
    """The shipped model (among ``available``) to run ``log`` with, and why."""
    own = VEHICLE_MODELS.get(vehicle(log))
    command = log.rotors is not None and log.rotors.command
    if own in available and ((rotors_usable(log) and not command) or own == IMU_ONLY):
        return Recommendation(own, f"trained on this vehicle ({vehicle(log)})")
    if rotors_usable(log) and not command:
        return Recommendation(WITH_ROTORS, "rotor speeds, vehicle without a model of its own: "
                              f"the simulation-pretrained network ({ADAPT})")
    if command:
        why = (f"motor commands, no rotor speeds (the network pretrained on simulated commands "
               f"does worse on real flights; {ADAPT})" if rotors_usable(log)
               else "motor commands that never lift")
    else:
        why = ("rotor telemetry present but stationary" if log.rotors is not None
               else "no rotor speeds")
    return Recommendation(IMU_ONLY, f"{why}: the IMU-only network")


def other_vehicle(log: FlightLog, model: str, available: list[str]) -> str | None:
    """A warning when the shipped ``model`` was trained on a vehicle other than ``log``'s (its
    rotors, drag and IMU are another vehicle's: a network reads them wrongly), naming the
    model recommended instead; None when it is the log's own, a generic one or not shipped."""
    trained = sorted({v for v, m in VEHICLE_MODELS.items() if m == model and m != WITH_ROTORS})
    if not trained or vehicle(log) in trained:
        return None
    rec = recommend(log, available)
    return (f"{model} was trained on {' / '.join(trained)}, this log is from "
            f"{vehicle(log)}: expect large errors (recommended for this log: {rec.model}, "
            f"{rec.why})")
