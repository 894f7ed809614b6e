"""What an autopilot streams → aeroio's sensor events (pure: MAVLink message objects in, events
out; the link that carries the bytes is :mod:`aeroio.realtime.mavlink.link`).

* **IMU:** ``HIGHRES_IMU`` (m/s², rad/s) or ``SCALED_IMU[2|3]`` (mG, mrad/s), body FRD, into
  the project's FLU. The decoder locks onto the first IMU it hears (system, component, message
  and instance); every other IMU is counted and ignored.
* **Clock:** the autopilot's IMU time (``time_usec``, or ``time_boot_ms``). A jump back by
  more than :data:`RESTART_JUMP` is the autopilot restarting: a :class:`Restart` event.
* **Rotor speeds:** ``ESC_TELEMETRY_1_TO_4`` / ``_5_TO_8`` (ArduPilot; RPM, no timestamp) or
  ``ESC_STATUS`` (PX4; RPM at its ``time_usec``, groups of four from ``index``). An
  ``ESC_TELEMETRY`` packet is stamped with the time of the IMU sample that arrived with it: the
  newest one before it, or the next one if that arrives clearly sooner after it (an autopilot
  sends a tick's messages together, in either order; the packet then waits for that next IMU
  sample; in a burst, where arrival says nothing, the way the clear packets went). Without
  arrival times, the newest IMU time. The network is sensitive to this: rotor data 0.1 ms
  off in time moves a 10 s simulated flight by 1 cm.
* **Motor commands** (for networks trained on them): ``SERVO_OUTPUT_RAW`` (ArduPilot; a 32-bit
  µs clock, unwrapped against the IMU's) or ``ACTUATOR_OUTPUT_STATUS`` (PX4), PWM µs over
  ``pwm_range`` → fractions 0..1 of full.
* **Aiding sensors** (of the locked IMU's system): the magnetometer of ``HIGHRES_IMU`` (gauss,
  when ``fields_updated`` says so) or ``SCALED_IMU*`` (mgauss), FRD → FLU, µT; the barometer
  of ``HIGHRES_IMU`` (``pressure_alt``, m) or ``SCALED_PRESSURE`` (hPa → m by the standard
  atmosphere, :func:`aeroio.geometry.pressure_altitude`); ``GPS_RAW_INT`` fixes (``fix_type`` ≥ 3) →
  east-north-up about the first one (WGS84), horizontal velocity from ``vel`` and ``cog`` (the
  message has no vertical velocity: its up component is marked unmeasured, not fused).

Everything unusable (other systems, another IMU, the rotor kind the network does not take) is
counted in :class:`LinkStats`, never an error: a live link must keep flying.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import StrEnum

import numpy as np

from aeroio.errors import AeroioError
from aeroio.geometry import (
    FRD_TO_FLU,
    GAUSS_TO_UT,
    MILLI_G,
    MILLIGAUSS_TO_UT,
    RPM_TO_RAD_S,
    US_TO_S,
    pressure_altitude,
)
from aeroio.realtime.events import BaroEvent, Event, GpsEvent, ImuEvent, MagEvent, RotorEvent

RESTART_JUMP = 1.0
"""s: an IMU time this far before the newest one is the autopilot restarting (its clock
began again), not a packet out of order."""
HIGHRES_ACC_GYR = 0b111111
"""``HIGHRES_IMU.fields_updated`` bits of the accelerometer and gyroscope axes."""
HIGHRES_MAG = 0b111 << 6
"""``HIGHRES_IMU.fields_updated`` bits of the magnetometer axes."""
HIGHRES_PRESSURE_ALT = 1 << 11
"""``HIGHRES_IMU.fields_updated`` bit of ``pressure_alt``."""
UNKNOWN_U16 = 65535
"""``GPS_RAW_INT``'s value for an unknown ``vel`` or ``cog``."""

IMU_MESSAGES = ("HIGHRES_IMU", "SCALED_IMU", "SCALED_IMU2", "SCALED_IMU3")
SERVO_CLOCK = 1 << 32
"""``SERVO_OUTPUT_RAW.time_usec`` is 32 bits: it wraps after 71.6 minutes."""


class RotorSource(StrEnum):
    """Which rotor messages feed the network."""

    speed = "speed"
    """ESC telemetry (rotor speeds)."""
    command = "command"
    """Motor outputs (PWM commands), for networks trained on commands."""
    none = "none"
    """None (a network without rotor input)."""


@dataclass(frozen=True)
class Restart:
    """The autopilot restarted (its IMU clock began again at ``t`` s)."""

    t: float


@dataclass
class LinkStats:
    """What a MAVLink session received and what became of it."""

    messages: int = 0
    """MAVLink messages parsed."""
    bad: int = 0
    """Byte runs that were not a valid MAVLink packet (CRC or framing; dropped)."""
    lost: int = 0
    """Packets missing by the locked system's sequence numbers."""
    reordered: int = 0
    """Packets that arrived after a newer one of the same component."""
    foreign: int = 0
    """Messages of other systems, or of another IMU than the one locked onto (ignored)."""
    imu: int = 0
    """IMU samples taken."""
    rotor: int = 0
    """Rotor packets taken."""
    sensors: int = 0
    """Magnetometer, barometer and GPS samples taken."""
    unstamped: int = 0
    """Rotor packets before the first IMU sample (no clock to stamp them with; dropped)."""
    rejected: int = 0
    """Samples the odometry refused (out of order, not finite, wrong shape; dropped)."""
    restarts: int = 0
    """Autopilot restarts (the odometry started again)."""
    floods: int = 0
    """Times the input backed up faster than it was processed."""
    sent: int = 0
    """Odometry messages sent."""
    frame: str = ""
    """The local frame they were in (MAV_FRAME_...)."""
    ended_by: str = "timeout"
    """"timeout", "interrupt" or "end of input"."""
    first_problem: str = ""
    """The first dropped input's problem, for the summary."""
    ignored: dict[str, int] = field(default_factory=dict)
    """Messages of the locked system that aeroio does not use, by type."""

    def note(self, problem: str) -> None:
        if not self.first_problem:
            self.first_problem = problem

    def summary(self) -> str:
        s = (f"{self.messages} MAVLink messages: {self.imu} IMU samples, {self.rotor} rotor "
             f"packets, {self.sent} odometry messages sent{self.frame and ' in ' + self.frame}; "
             f"{self.bad} bad, {self.lost} lost, "
             f"{self.reordered} reordered, {self.foreign} foreign, {self.unstamped} unstamped "
             f"and {self.rejected} refused (dropped); {self.restarts} autopilot restarts; ended "
             f"by {self.ended_by}")
        return s + (f"; first problem: {self.first_problem}" if self.first_problem else "")


class MavlinkDecoder:
    """MAVLink messages → :class:`~aeroio.realtime.events.ImuEvent`,
    :class:`~aeroio.realtime.events.RotorEvent` and :class:`Restart` (see the module docstring).

    ``rotors``: which rotor messages to take; ``n_motors``: how many the network takes;
    ``pwm_range`` µs: the motor outputs' range (commands); ``system``: the autopilot's system id
    (default: the first system that sends an IMU message)."""

    def __init__(self, rotors: RotorSource = RotorSource.speed, n_motors: int = 4,
                 pwm_range: tuple[float, float] = (1000.0, 2000.0),
                 system: int | None = None) -> None:
        if not 1 <= n_motors <= 8:
            raise AeroioError(f"MAVLink carries ESC data of 1 to 8 motors here, not {n_motors}")
        lo, hi = pwm_range
        if not (np.isfinite(lo) and np.isfinite(hi) and 0 <= lo < hi):
            raise AeroioError(f"PWM range {lo:g}..{hi:g} µs is not an interval")
        self.rotors = RotorSource(rotors)
        self.n = n_motors
        self.pwm = (float(lo), float(hi))
        self.system = system
        self.stats = LinkStats()
        self.imu_key: tuple | None = None
        """(system, component, message, instance) of the IMU locked onto."""
        self.imu_usec: int | None = None
        """The newest IMU sample's time, µs on the autopilot's clock."""
        self.autopilot: dict[int, int] = {}
        """MAV_AUTOPILOT of each system's HEARTBEAT."""
        self._seq: dict[tuple[int, int], int] = {}
        self._imu_arrival: float | None = None
        self._pairing = 0  # > 0: ESC packets go with the IMU sample after them, < 0: before
        self._waiting: list[tuple[float, np.ndarray]] = []  # ESC_TELEMETRY: (arrival, rad/s)
        self._esc_low: np.ndarray | None = None  # ESC_TELEMETRY_1_TO_4 awaiting its 5_TO_8
        self._esc_groups: dict[int, dict[int, np.ndarray]] = {}  # ESC_STATUS by time, index
        self._gps_origin: tuple[float, float, float] | None = None  # the first fix, WGS84

    # ----------------------------------------------------------------------------- messages
    def decode(self, msg, arrival: float | None = None) -> list[Event | Restart]:
        """The events one parsed message gives (often none); ``arrival`` s: when its bytes
        arrived (any clock, the same for every message), which times ``ESC_TELEMETRY``."""
        self._arrival = arrival
        kind = msg.get_type()
        if kind == "BAD_DATA":
            self.stats.bad += 1
            return []
        self.stats.messages += 1
        src, comp = msg.get_srcSystem(), msg.get_srcComponent()
        if kind == "HEARTBEAT":
            self.autopilot[src] = msg.autopilot
        if self.system is None and kind in IMU_MESSAGES:
            self.system = src
        if self.system is None or src != self.system:
            self.stats.foreign += int(kind != "HEARTBEAT")
            return []
        self._sequence(src, comp, msg.get_seq())
        if kind in IMU_MESSAGES:
            return self._imu(kind, comp, msg)
        handler = {"ESC_TELEMETRY_1_TO_4": self._esc_telemetry,
                   "ESC_TELEMETRY_5_TO_8": self._esc_telemetry,
                   "ESC_STATUS": self._esc_status,
                   "SERVO_OUTPUT_RAW": self._servo_output,
                   "ACTUATOR_OUTPUT_STATUS": self._actuator_output,
                   "SCALED_PRESSURE": self._pressure,
                   "GPS_RAW_INT": self._gps}.get(kind)
        if handler is None:
            return self._unused(kind)
        return handler(kind, msg)

    def _sequence(self, src: int, comp: int, seq: int) -> None:
        last = self._seq.get((src, comp))
        if last is not None:
            gap = (seq - last - 1) % 256
            if gap >= 128:  # behind the newest: arrived late (it was counted lost then)
                self.stats.reordered += 1
                self.stats.lost = max(self.stats.lost - 1, 0)
                return
            self.stats.lost += gap
        self._seq[(src, comp)] = seq

    def _imu(self, kind: str, comp: int, msg) -> list[Event | Restart]:
        key = (self.system, comp, kind, getattr(msg, "id", 0))
        if self.imu_key is None:
            self.imu_key = key
        if key != self.imu_key:
            self.stats.foreign += 1
            return []
        if kind == "HIGHRES_IMU":
            if msg.fields_updated and (msg.fields_updated & HIGHRES_ACC_GYR) != HIGHRES_ACC_GYR:
                return self._unused("HIGHRES_IMU without acc/gyr")
            usec, scale_a, scale_g = int(msg.time_usec), 1.0, 1.0
        else:
            usec, scale_a, scale_g = int(msg.time_boot_ms) * 1000, MILLI_G, 1e-3
        acc = FRD_TO_FLU @ (np.array([msg.xacc, msg.yacc, msg.zacc], float) * scale_a)
        gyr = FRD_TO_FLU @ (np.array([msg.xgyro, msg.ygyro, msg.zgyro], float) * scale_g)
        out: list[Event | Restart] = []
        if self.imu_usec is not None and (self.imu_usec - usec) * US_TO_S > RESTART_JUMP:
            self.stats.restarts += 1
            self._esc_low, self._esc_groups, self._waiting = None, {}, []
            out.append(Restart(usec * US_TO_S))
        for a, w in self._waiting:  # ESC packets between the newest IMU sample and this one
            assert self.imu_usec is not None and self._imu_arrival is not None
            out += self._rotor(usec if self._pairs_next(a) else self.imu_usec, w)
        self._waiting = []
        self._imu_arrival = self._arrival
        self.imu_usec = usec
        self.stats.imu += 1
        t = usec * US_TO_S
        out.append(ImuEvent(t, acc, gyr))
        mag = np.array([msg.xmag, msg.ymag, msg.zmag], float)
        if kind == "HIGHRES_IMU":
            if msg.fields_updated & HIGHRES_MAG == HIGHRES_MAG:
                out.append(self._sensor(MagEvent(t, FRD_TO_FLU @ (mag * GAUSS_TO_UT))))
            if msg.fields_updated & HIGHRES_PRESSURE_ALT:
                out.append(self._sensor(BaroEvent(t, float(msg.pressure_alt))))
        elif np.any(mag != 0):  # SCALED_IMU: mgauss, 0 where there is no magnetometer
            out.append(self._sensor(MagEvent(t, FRD_TO_FLU @ (mag * MILLIGAUSS_TO_UT))))
        return out

    # ------------------------------------------------------------------------------ aiding
    def _sensor(self, ev: Event) -> Event:
        self.stats.sensors += 1
        return ev

    def _pressure(self, kind: str, msg) -> list[Event | Restart]:
        return [self._sensor(BaroEvent(int(msg.time_boot_ms) * 1e-3,
                                       float(pressure_altitude(float(msg.press_abs)))))]

    def _gps(self, kind: str, msg) -> list[Event | Restart]:
        if msg.fix_type < 3 or msg.vel == UNKNOWN_U16 or msg.cog == UNKNOWN_U16:
            return self._unused("GPS_RAW_INT without a 3-D fix")
        from aeroio.geometry import geodetic_to_enu

        t = int(msg.time_usec) * US_TO_S
        lla = (msg.lat * 1e-7, msg.lon * 1e-7, msg.alt * 1e-3)
        if self._gps_origin is None:
            self._gps_origin = lla
        p = geodetic_to_enu(np.array([lla[0]]), np.array([lla[1]]), np.array([lla[2]]),
                            *self._gps_origin)[0]
        cog = np.radians(msg.cog * 0.01)
        speed = msg.vel * 0.01
        v = np.array([speed * np.sin(cog), speed * np.cos(cog), 0.0])  # ENU, up unmeasured
        return [self._sensor(GpsEvent(t, p, v, vertical=False))]

    # ------------------------------------------------------------------------------- rotors
    def _pairs_next(self, arrival: float) -> bool:
        """Whether an ESC packet that arrived at ``arrival``, between the newest IMU sample and
        the one arriving now, goes with the one arriving now: the one it arrived clearly nearer
        to (within a quarter of the other's distance); when a burst leaves it unclear (the
        sender fell behind and sent several ticks at once), the way the clear packets went."""
        if self._arrival is None or self._imu_arrival is None:
            return False
        before, after = arrival - self._imu_arrival, self._arrival - arrival
        if after < 0.25 * before:
            self._pairing = min(self._pairing + 1, 50)
            return True
        if before < 0.25 * after:
            self._pairing = max(self._pairing - 1, -50)
            return False
        return self._pairing > 0

    def _rotor(self, usec: int | None, values: np.ndarray) -> list[Event | Restart]:
        if usec is None:
            self.stats.unstamped += 1
            return []
        self.stats.rotor += 1
        return [RotorEvent(usec * US_TO_S, values)]

    def _esc_telemetry(self, kind: str, msg) -> list[Event | Restart]:
        if self.rotors != RotorSource.speed:
            return self._unused(kind)
        rpm = np.asarray(msg.rpm[:4], float)
        if kind == "ESC_TELEMETRY_1_TO_4" and self.n > 4:
            self._esc_low = rpm
            return []
        if kind == "ESC_TELEMETRY_5_TO_8":
            if self.n <= 4 or self._esc_low is None:
                return self._unused(kind)
            rpm, self._esc_low = np.concatenate([self._esc_low, rpm]), None
        w = rpm[: self.n] * RPM_TO_RAD_S
        if self._arrival is None or self._imu_arrival is None or len(self._waiting) > 8:
            return self._rotor(self.imu_usec, w)
        self._waiting.append((self._arrival, w))  # stamped when the next IMU sample arrives
        return []

    def _esc_status(self, kind: str, msg) -> list[Event | Restart]:
        if self.rotors != RotorSource.speed or msg.index >= self.n or msg.index % 4:
            return self._unused(kind)
        usec = int(msg.time_usec)
        group = self._esc_groups.setdefault(usec, {})
        group[msg.index] = np.abs(np.asarray(msg.rpm, float))  # negative: reversed
        if len(group) < (self.n + 3) // 4:
            if len(self._esc_groups) > 8:  # a group that never completes
                self._esc_groups.pop(min(self._esc_groups))
            return []
        del self._esc_groups[usec]
        rpm = np.concatenate([group[i] for i in sorted(group)])[: self.n]
        return self._rotor(usec, rpm * RPM_TO_RAD_S)

    def _commands(self, kind: str, usec: int | None, pwm) -> list[Event | Restart]:
        if self.rotors != RotorSource.command:
            return self._unused(kind)
        lo, hi = self.pwm
        u = np.clip((np.asarray(pwm[: self.n], float) - lo) / (hi - lo), 0.0, 1.0)
        return self._rotor(usec, u)

    def _servo_output(self, kind: str, msg) -> list[Event | Restart]:
        if msg.port != 0:
            return self._unused(kind)
        usec = None
        if self.imu_usec is not None:  # the 32-bit µs clock unwrapped onto the IMU's
            wraps = round((self.imu_usec - msg.time_usec) / SERVO_CLOCK)
            usec = int(msg.time_usec) + wraps * SERVO_CLOCK
        pwm = [getattr(msg, f"servo{i + 1}_raw") for i in range(8)]
        return self._commands(kind, usec, pwm)

    def _actuator_output(self, kind: str, msg) -> list[Event | Restart]:
        return self._commands(kind, int(msg.time_usec), msg.actuator)

    def _unused(self, kind: str) -> list[Event | Restart]:
        self.stats.ignored[kind] = self.stats.ignored.get(kind, 0) + 1
        return []
