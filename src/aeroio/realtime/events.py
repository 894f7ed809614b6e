"""Sensor events and the one loop that feeds them to the streaming odometry (a log replayed,
a UDP stream, the live CLI and the latency benchmark all go through :func:`feed`)."""

from __future__ import annotations

from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from aeroio.errors import AeroioError
from aeroio.geometry import NS_TO_S
from aeroio.log.types import FlightLog

if TYPE_CHECKING:
    from aeroio.realtime.odometry import Odometry, State


@dataclass(frozen=True)
class ImuEvent:
    """An IMU sample at ``t`` s: acc (3,) m/s² specific force, gyr (3,) rad/s, body FLU."""

    t: float
    acc: np.ndarray
    gyr: np.ndarray


@dataclass(frozen=True)
class RotorEvent:
    """A rotor packet at ``t`` s (IMU clock): speed (n,) rad/s."""

    t: float
    speed: np.ndarray


@dataclass(frozen=True)
class GpsEvent:
    """A GPS fix stamped ``t`` s: p (3,) m ENU about any fixed origin, v (3,) m/s ENU
    (``vertical``: whether its up component was measured)."""

    t: float
    p: np.ndarray
    v: np.ndarray
    vertical: bool = True


@dataclass(frozen=True)
class BaroEvent:
    """A barometric height at ``t`` s, m up (any datum)."""

    t: float
    height: float


@dataclass(frozen=True)
class MagEvent:
    """A magnetometer sample at ``t`` s: field (3,) µT body FLU."""

    t: float
    field: np.ndarray


Event = ImuEvent | RotorEvent | GpsEvent | BaroEvent | MagEvent


def log_events(log: FlightLog, sensors: bool = True) -> Iterator[Event]:
    """Every rotor packet, aiding-sensor sample (``sensors``) and IMU sample of ``log`` in
    feeding order: by timestamp to the nanosecond, on a tie a rotor packet first, the IMU
    sample last."""
    keys = ([(round(float(t) / NS_TO_S), 0, i) for i, t in enumerate(log.rotors.t)]
            if log.rotors is not None else [])
    keys += [(round(float(t) / NS_TO_S), 5, i) for i, t in enumerate(log.imu.t)]
    aids = log.sensors() if sensors else {}
    for code, name in ((1, "gps"), (2, "baro"), (3, "mag")):
        if name in aids:
            keys += [(round(float(t) / NS_TO_S), code, i) for i, t in enumerate(aids[name].t)]
    keys.sort()
    imu, rot, g, b, m = log.imu, log.rotors, log.gps, log.baro, log.mag
    for _, kind, i in keys:
        if kind == 0:
            assert rot is not None
            yield RotorEvent(float(rot.t[i]), rot.speed[i])
        elif kind == 5:
            yield ImuEvent(float(imu.t[i]), imu.acc[i], imu.gyr[i])
        elif kind == 1:
            assert g is not None
            yield GpsEvent(float(g.t[i]), g.p[i], g.v[i], g.vertical)
        elif kind == 2:
            assert b is not None
            yield BaroEvent(float(b.t[i]), float(b.height[i]))
        else:
            assert m is not None
            yield MagEvent(float(m.t[i]), m.field[i])


def dispatch(odo: Odometry, ev: Event) -> State | None:
    """Give ``odo`` one event; the state after it for an IMU sample (None otherwise or before
    the filter starts)."""
    if isinstance(ev, ImuEvent):
        return odo.add_imu(ev.t, ev.acc, ev.gyr)
    if isinstance(ev, RotorEvent):
        odo.add_rotor(ev.t, ev.speed)
    elif isinstance(ev, GpsEvent):
        odo.add_gps(ev.t, ev.p, ev.v, ev.vertical)
    elif isinstance(ev, BaroEvent):
        odo.add_baro(ev.t, ev.height)
    else:
        odo.add_mag(ev.t, ev.field)
    return None


def feed(odo: Odometry, events: Iterable[Event],
         on_event: Callable[[Event, State | None, float], None] | None = None,
         on_error: Callable[[Event, AeroioError], None] | None = None,
         timer: Callable[[], float] | None = None) -> None:
    """Feed ``events`` to ``odo`` in order. After each event it took, ``on_event(event, state,
    seconds spent)``: the state after an IMU sample (None for rotor packets and before the
    filter starts), seconds from ``timer`` (e.g. time.perf_counter; 0 without one). An event the
    odometry refuses raises, unless ``on_error(event, error)`` takes it (a live stream drops and
    counts it)."""
    for ev in events:
        t0 = timer() if timer is not None else 0.0
        try:
            s = dispatch(odo, ev)
        except AeroioError as e:
            if on_error is None:
                raise
            on_error(ev, e)
            continue
        if on_event is not None:
            on_event(ev, s, timer() - t0 if timer is not None else 0.0)


def replay_log(odo: Odometry, log: FlightLog,
               on_state: Callable[[State], None] | None = None) -> list[State]:
    """Feed ``log`` to ``odo`` (:func:`log_events` order), finish, and return the states after
    each IMU sample."""
    states: list[State] = []

    def keep(_: Event, s: State | None, __: float) -> None:
        if s is not None:
            states.append(s)
            if on_state is not None:
                on_state(s)

    feed(odo, log_events(log), keep)
    odo.finish()
    return states
