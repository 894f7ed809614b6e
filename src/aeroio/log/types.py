"""The canonical flight-log type. Every reader produces a :class:`FlightLog`; every later stage
(simulator output included) consumes one.

Conventions (enforced on construction, see :meth:`FlightLog.__post_init__`):

* time: seconds, float64, strictly increasing within each stream; all streams on one clock (the
  IMU's). Each stream keeps its own timestamps (rates differ: DIDO IMU ~410 Hz with rotor ~100 Hz,
  NeuroBEM 400 Hz, Blackbird 100 Hz).
* world frame ``W``: z up, gravity ``(0, 0, -9.81)`` m/s².
* body frame ``B``: forward-left-up (FLU), origin at the centre of mass.
* accelerometer: specific force in ``B``, m/s² (about +9.81 on z at hover); gyroscope: rad/s in
  ``B``. Readers rotate the IMU frame into ``B`` (``R_body_imu``) before constructing the log.
* rotor speeds: rad/s, one column per motor. ``Rotors.collective`` is True when the source only
  measured a collective quantity (Blackbird's thrust ∝ Σωᵢ²): every column then holds the
  equivalent equal per-motor speed sqrt(mean ωᵢ²), which preserves Σωᵢ².
  ``Rotors.command`` is True when the source logged no rotor speed but the motor commands (the
  ESC input as a fraction of its range, 0 = minimum, 1 = full): the columns then hold those
  fractions, which lead the speeds by the motor lag.
* ground truth (optional): position in ``W`` (m), attitude quaternion body→world in order
  **(x, y, z, w)** (scipy's order), velocity in ``W`` (m/s).
* aiding sensors (optional, :meth:`FlightLog.sensors`): magnetometer field in ``B``, µT;
  barometric height, m up (any datum: the filter uses its changes); GPS position in ``W`` (m,
  east-north-up about the first fix) and velocity in ``W`` (m/s). They do not bound the common
  span (:attr:`FlightLog.t0`): a GPS that starts late leaves the odometry's span as it is.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from aeroio.errors import AeroioError, LogError
from aeroio.geometry import TIME_TOL, interp_vectors, slerp_quaternions

COMMAND_TOL = 1e-6
"""Motor commands may exceed 1 (full) by this much (rounding); more is a unit error."""
_QUAT_NORM_TOL = 1e-2
"""Quaternions further than this from unit norm are rejected; closer ones are normalised."""


def _as_f64(x: np.ndarray) -> np.ndarray:
    return np.ascontiguousarray(np.asarray(x, dtype=np.float64))


@dataclass(frozen=True, eq=False)
class Imu:
    """IMU stream. ``t`` (N,) s; ``acc`` (N, 3) m/s² specific force, body FLU; ``gyr`` (N, 3) rad/s,
    body FLU."""

    t: np.ndarray
    acc: np.ndarray
    gyr: np.ndarray

    def __post_init__(self) -> None:
        for name in ("t", "acc", "gyr"):
            object.__setattr__(self, name, _as_f64(getattr(self, name)))

    def fields(self) -> dict[str, np.ndarray]:
        return {"acc": self.acc, "gyr": self.gyr}


@dataclass(frozen=True, eq=False)
class Rotors:
    """Rotor-speed telemetry. ``t`` (M,) s; ``speed`` (M, n_motors) rad/s.

    ``collective``: the source measured only a collective quantity; columns then all hold the
    equal per-motor speed sqrt(mean ωᵢ²) rad/s. ``command``: the source logged motor commands,
    not speeds; columns then hold each ESC's input as a fraction of its range, 0..1 (no unit)."""

    t: np.ndarray
    speed: np.ndarray
    collective: bool = False
    command: bool = False

    def __post_init__(self) -> None:
        object.__setattr__(self, "t", _as_f64(self.t))
        object.__setattr__(self, "speed", _as_f64(self.speed))

    def fields(self) -> dict[str, np.ndarray]:
        return {"speed": self.speed}

    @property
    def n_motors(self) -> int:
        return int(self.speed.shape[1])

    @property
    def quantity(self) -> str:
        """What the columns hold, in words (``rotor speed`` or ``motor command``)."""
        return "motor command" if self.command else "rotor speed"


@dataclass(frozen=True, eq=False)
class GroundTruth:
    """Ground truth. ``t`` (K,) s; ``p`` (K, 3) m, world; ``q`` (K, 4) body→world quaternion
    (x, y, z, w); ``v`` (K, 3) m/s, world."""

    t: np.ndarray
    p: np.ndarray
    q: np.ndarray
    v: np.ndarray

    def __post_init__(self) -> None:
        for name in ("t", "p", "q", "v"):
            object.__setattr__(self, name, _as_f64(getattr(self, name)))

    def fields(self) -> dict[str, np.ndarray]:
        return {"p": self.p, "q": self.q, "v": self.v}

    def at(self, t: np.ndarray | float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """p (K, 3) m, q (K, 4) x,y,z,w, v (K, 3) m/s at the times ``t`` (K,) s: linear
        interpolation and slerp — the one interpolation of ground truth. Times beyond the span
        by more than :data:`TIME_TOL` are an error (one line)."""
        tq = np.atleast_1d(np.asarray(t, dtype=np.float64))
        if tq.size and (tq.min() < self.t[0] - TIME_TOL or tq.max() > self.t[-1] + TIME_TOL):
            raise AeroioError(f"times {tq.min():.3f}..{tq.max():.3f} s extend beyond the ground "
                              f"truth ({self.t[0]:.3f}..{self.t[-1]:.3f} s)")
        tq = np.clip(tq, self.t[0], self.t[-1])
        return (interp_vectors(tq, self.t, self.p), slerp_quaternions(tq, self.t, self.q),
                interp_vectors(tq, self.t, self.v))


@dataclass(frozen=True, eq=False)
class Magnetometer:
    """Magnetometer. ``t`` (N,) s; ``field`` (N, 3) µT, body FLU (as the sensor gave it: hard
    and soft iron are fitted by the filter's magnetometer update, :mod:`aeroio.filter.sensors.mag`).
    """

    t: np.ndarray
    field: np.ndarray

    def __post_init__(self) -> None:
        object.__setattr__(self, "t", _as_f64(self.t))
        object.__setattr__(self, "field", _as_f64(self.field))

    def fields(self) -> dict[str, np.ndarray]:
        return {"field": self.field}


@dataclass(frozen=True, eq=False)
class Barometer:
    """Barometric height. ``t`` (N,) s; ``height`` (N,) m up (pressure altitude on any datum)."""

    t: np.ndarray
    height: np.ndarray

    def __post_init__(self) -> None:
        object.__setattr__(self, "t", _as_f64(self.t))
        object.__setattr__(self, "height", _as_f64(self.height))

    def fields(self) -> dict[str, np.ndarray]:
        return {"height": self.height}


@dataclass(frozen=True, eq=False)
class Gps:
    """GPS receiver fixes. ``t`` (N,) s (the time of the fix, the receiver's latency not
    removed); ``p`` (N, 3) m, world ENU about the first fix; ``v`` (N, 3) m/s, world ENU.
    ``vertical``: whether the receiver gave the vertical velocity (Betaflight's frames and
    MAVLink's ``GPS_RAW_INT`` do not: ``v[:, 2]`` is then the altitude's change, for reading,
    and the filter leaves it out)."""

    t: np.ndarray
    p: np.ndarray
    v: np.ndarray
    vertical: bool = True

    def __post_init__(self) -> None:
        for name in ("t", "p", "v"):
            object.__setattr__(self, name, _as_f64(getattr(self, name)))

    def fields(self) -> dict[str, np.ndarray]:
        return {"p": self.p, "v": self.v}


Stream = Imu | Rotors | GroundTruth | Magnetometer | Barometer | Gps
SENSOR_FIELDS: dict[str, tuple[type, tuple[str, ...]]] = {
    "mag": (Magnetometer, ("field",)), "baro": (Barometer, ("height",)), "gps": (Gps, ("p", "v"))}
"""Each aiding sensor's stream type and data fields (after ``t``), by FlightLog attribute."""
SENSOR_STREAMS = tuple(SENSOR_FIELDS)
"""The aiding sensors' stream names, in FlightLog attribute order."""


@dataclass(frozen=True)
class Platform:
    """The vehicle. ``mass`` kg and ``n_motors`` where the source states them."""

    name: str = "unknown"
    mass: float | None = None
    n_motors: int | None = None


REFERENCE_KINDS = {"px4": "fc-estimate", "ardupilot": "fc-estimate", "px4-gps": "gps-receiver",
                   "ardupilot-gps": "gps-receiver"}
"""What the ground truth of each reader's logs is, by ``FlightLog.source``: the flight
controller's fused estimate or a GPS receiver's velocity; every other source's is motion capture
(or a simulator's truth), ``mocap``."""


def reference_kind(source: str) -> str:
    """``mocap``, ``gps-receiver`` or ``fc-estimate``: what a log of ``source`` has as ground
    truth (:data:`REFERENCE_KINDS`)."""
    return REFERENCE_KINDS.get(source, "mocap")


_WIDTH = {"acc": 3, "gyr": 3, "p": 3, "q": 4, "v": 3, "field": 3, "height": 0}
"""Columns of each field (0: a 1-D field, one value per sample)."""


def check_stream(stream: str, t: np.ndarray, fields: dict[str, np.ndarray], file: str) -> None:
    """Raise :class:`LogError` unless ``t`` is a finite, strictly increasing (N,) array and every
    field is a finite (N, width) array."""
    if t.ndim != 1 or t.size < 2:
        raise LogError(f"time must be a 1-D array of at least 2 samples, got shape {t.shape}",
                       file=file, stream=f"{stream}.t")
    bad = np.flatnonzero(~np.isfinite(t))
    if bad.size:
        raise LogError("non-finite timestamp", file=file, stream=f"{stream}.t", index=int(bad[0]))
    dt = np.diff(t)
    bad = np.flatnonzero(dt <= 0)
    if bad.size:
        kind = "duplicated" if dt[bad[0]] == 0 else "non-monotonic (goes back in time)"
        raise LogError(f"{kind} timestamp {t[bad[0] + 1]:.6f} s after {t[bad[0]]:.6f} s",
                       file=file, stream=f"{stream}.t", index=int(bad[0] + 1))
    for name, x in fields.items():
        width = _WIDTH.get(name)
        if width == 0:
            if x.shape != t.shape:
                raise LogError(f"wrong shape {x.shape}, expected ({t.size},)", file=file,
                               stream=f"{stream}.{name}")
            x = x[:, None]
        if x.ndim != 2 or x.shape[0] != t.size or (width not in (None, 0) and
                                                   x.shape[1] != width):
            want = f"({t.size}, {width if width is not None else 'n'})"
            raise LogError(f"wrong shape {x.shape}, expected {want}", file=file,
                           stream=f"{stream}.{name}")
        bad_rows = np.flatnonzero(~np.all(np.isfinite(x), axis=1))
        if bad_rows.size:
            raise LogError("non-finite value", file=file, stream=f"{stream}.{name}",
                           index=int(bad_rows[0]))


@dataclass(frozen=True, eq=False)
class FlightLog:
    """One flight in aeroio's conventions (see the module docstring).

    Attributes:
        name: sequence name.
        imu: IMU stream (required).
        rotors: rotor-speed telemetry, or None when the source has none.
        gt: ground truth, or None.
        mag, baro, gps: aiding sensors, or None (:meth:`sensors`).
        source: reader that produced the log ("dido", "blackbird", "neurobem", "sim", ...).
        origin: file or folder it was read from ("<memory>" otherwise); errors name it.
        platform: vehicle description.
        R_body_imu: (3, 3) rotation IMU→body already applied to the IMU stream by the reader.
        lever_arm: (3,) m, IMU position in the body frame (informational; not compensated).
        rotor_time_offset: s, offset the reader added to rotor timestamps to put them on the IMU
            clock.
        conversions: every unit or frame conversion the reader applied, in words.
        repairs: every repair applied to the data (dropped duplicates, bridged gaps), in words.
    """

    name: str
    imu: Imu
    rotors: Rotors | None = None
    gt: GroundTruth | None = None
    mag: Magnetometer | None = None
    baro: Barometer | None = None
    gps: Gps | None = None
    source: str = "unknown"
    origin: str = "<memory>"
    platform: Platform = field(default_factory=Platform)
    R_body_imu: np.ndarray = field(default_factory=lambda: np.eye(3))
    lever_arm: np.ndarray = field(default_factory=lambda: np.zeros(3))
    rotor_time_offset: float = 0.0
    conversions: tuple[str, ...] = ()
    repairs: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        object.__setattr__(self, "R_body_imu", _as_f64(self.R_body_imu))
        object.__setattr__(self, "lever_arm", _as_f64(self.lever_arm))
        object.__setattr__(self, "conversions", tuple(self.conversions))
        object.__setattr__(self, "repairs", tuple(self.repairs))
        for stream, s in {**self.streams(), **self.sensors()}.items():
            check_stream(stream, s.t, s.fields(), self.origin)
        if self.gt is not None:
            norm = np.linalg.norm(self.gt.q, axis=1)
            bad = np.flatnonzero(np.abs(norm - 1.0) > _QUAT_NORM_TOL)
            if bad.size:
                raise LogError(f"quaternion norm {norm[bad[0]]:.4f} is not 1 (order x,y,z,w)",
                               file=self.origin, stream="gt.q", index=int(bad[0]))
            off = np.abs(norm - 1.0) > 1e-12  # idempotent: unit rows are left bit-identical
            if off.any():
                q = self.gt.q.copy()
                q[off] /= norm[off, None]
                object.__setattr__(self.gt, "q", q)
        if self.rotors is not None:
            n = self.platform.n_motors
            if n is not None and self.rotors.speed.shape[1] != n:
                raise LogError(f"{self.rotors.speed.shape[1]} rotor columns for a platform with "
                               f"{n} motors", file=self.origin, stream="rotors.speed")
            neg = np.flatnonzero(np.any(self.rotors.speed < 0, axis=1))
            if neg.size:
                want = "fractions 0..1" if self.rotors.command else "rad/s magnitudes"
                raise LogError(f"negative {self.rotors.quantity} (expected {want})",
                               file=self.origin, stream="rotors.speed", index=int(neg[0]))
            over = np.flatnonzero(np.any(self.rotors.speed > 1 + COMMAND_TOL, axis=1))
            if self.rotors.command and over.size:
                raise LogError(f"motor command {self.rotors.speed[over[0]].max():g} above full "
                               "(expected fractions 0..1 of the ESC range)", file=self.origin,
                               stream="rotors.speed", index=int(over[0]))
        if self.R_body_imu.shape != (3, 3) or not np.allclose(
            self.R_body_imu @ self.R_body_imu.T, np.eye(3), atol=1e-6
        ):
            raise LogError("R_body_imu is not a rotation matrix", file=self.origin,
                           stream="R_body_imu")

    def streams(self) -> dict[str, Imu | Rotors | GroundTruth]:
        """The streams that are present, by name ("imu", "rotors", "gt")."""
        out: dict[str, Imu | Rotors | GroundTruth] = {"imu": self.imu}
        if self.rotors is not None:
            out["rotors"] = self.rotors
        if self.gt is not None:
            out["gt"] = self.gt
        return out

    def sensors(self) -> dict[str, Magnetometer | Barometer | Gps]:
        """The aiding sensors that are present, by name ("mag", "baro", "gps")."""
        return {k: s for k in SENSOR_STREAMS if (s := getattr(self, k)) is not None}

    def require_gt(self, what: str = "this step") -> GroundTruth:
        """The ground truth (or velocity reference); a :class:`LogError` naming ``what`` needs
        it when the log has none."""
        if self.gt is None:
            raise LogError(f"{what} needs ground truth (or a velocity reference)",
                           file=self.origin, stream="gt")
        return self.gt

    def require_rotors(self, what: str = "this step") -> Rotors:
        """The rotor telemetry; a :class:`LogError` naming ``what`` needs it when absent."""
        if self.rotors is None:
            raise LogError(f"{what} needs rotor speeds", file=self.origin, stream="rotors")
        return self.rotors

    @property
    def t0(self) -> float:
        """Start of the span covered by every stream, s."""
        return max(float(s.t[0]) for s in self.streams().values())

    @property
    def t1(self) -> float:
        """End of the span covered by every stream, s."""
        return min(float(s.t[-1]) for s in self.streams().values())

    @property
    def duration(self) -> float:
        """Length of the common span, s."""
        return self.t1 - self.t0

    def replace(self, **changes: Any) -> FlightLog:
        """A copy with some attributes changed (validated again)."""
        return dataclasses.replace(self, **changes)

    def crop(self, t_start: float, t_end: float) -> FlightLog:
        """The part of the log with ``t_start <= t <= t_end`` in every stream."""

        def cut(s):
            keep = (s.t >= t_start) & (s.t <= t_end)
            kw = {k: getattr(s, k)[keep] for k in ("t", *s.fields())}
            return dataclasses.replace(s, **kw)

        def cut_sensor(s):  # an aiding sensor with under two samples left is absent
            if s is None:
                return None
            c = cut(s)
            return c if c.t.size >= 2 else None

        return self.replace(
            imu=cut(self.imu),
            rotors=None if self.rotors is None else cut(self.rotors),
            gt=None if self.gt is None else cut(self.gt),
            **{k: cut_sensor(getattr(self, k)) for k in SENSOR_STREAMS},
        )
