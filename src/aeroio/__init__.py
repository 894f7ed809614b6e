"""aeroio: learned aerodynamics-inspired inertial odometry for quadrotors.

Data flow, one sub-package per stage:

    log/      the canonical FlightLog type, resampling, native HDF5 format, convention checks
    readers/  DIDO, Blackbird, NeuroBEM, ROS 1/2 bags (MCAP), generic CSV -> FlightLog
    sim/      quadrotor simulator with the AI-IO rotor-drag aerodynamics
    cli/      the `aeroio` command (thin; imports heavy modules lazily)
"""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("aeroio")
except PackageNotFoundError:  # pragma: no cover - running from a source tree without install
    __version__ = "0.0.0+local"

from aeroio.errors import AeroioError, LogError
from aeroio.log.types import FlightLog, GroundTruth, Imu, Platform, Rotors

__all__ = [
    "AeroioError",
    "FlightLog",
    "GroundTruth",
    "Imu",
    "LogError",
    "Platform",
    "Rotors",
    "__version__",
]
