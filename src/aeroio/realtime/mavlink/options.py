"""The choices of the MAVLink link (light: no pymavlink import, so the CLI can read them)."""

from __future__ import annotations

from dataclasses import dataclass
from enum import StrEnum


class OdometryFrame(StrEnum):
    """The local frame of the odometry sent."""

    auto = "auto"
    """FRD when the peer's HEARTBEAT says ArduPilot, else NED."""
    ned = "ned"
    """MAV_FRAME_LOCAL_NED (PX4)."""
    frd = "frd"
    """MAV_FRAME_LOCAL_FRD (ArduPilot)."""


class Stack(StrEnum):
    """The autopilot a replayed log is streamed as."""

    px4 = "px4"
    """HIGHRES_IMU, ESC_STATUS (ACTUATOR_OUTPUT_STATUS for commands)."""
    ardupilot = "ardupilot"
    """HIGHRES_IMU, ESC_TELEMETRY_1_TO_4 (SERVO_OUTPUT_RAW for commands)."""


@dataclass(frozen=True)
class OutputOptions:
    """What ``live --mavlink`` sends back."""

    frame: OdometryFrame = OdometryFrame.auto
    """Local frame of the odometry: auto (FRD to an ArduPilot peer, else NED), ned or frd."""
    vision: bool = False
    """Also send VISION_POSITION_ESTIMATE and VISION_SPEED_ESTIMATE (older autopilots)."""
    rate: float = 20.0
    """Hz: the odometry goes out after every network update (run, gated or skipped); when
    updates stall (no input for the network yet), once per 1/rate s plus the rotor hold, on
    the IMU clock."""

    def __post_init__(self) -> None:
        from aeroio.choices import parse_choice
        from aeroio.errors import AeroioError

        object.__setattr__(self, "frame", parse_choice(OdometryFrame, self.frame,
                                                       "odometry frame"))
        if not self.rate > 0:
            raise AeroioError(f"odometry rate must be > 0 Hz, got {self.rate}")
