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


Event = ImuEvent | RotorEvent


def log_events(log: FlightLog) -> Iterator[Event]:
    """Every rotor packet and IMU sample of ``log`` in feeding order: by timestamp to the
    nanosecond, a rotor packet first on a tie."""
    keys = ([(round(float(t) / NS_TO_S), 0, i) for i, t in enumerate(log.rotors.t)]
            if log.rotors is not None else [])
    keys += [(round(float(t) / NS_TO_S), 1, i) for i, t in enumerate(log.imu.t)]
    keys.sort()
    imu, rot = log.imu, log.rotors
    for _, kind, i in keys:
        if kind == 0:
            assert rot is not None
            yield RotorEvent(float(rot.t[i]), rot.speed[i])
        else:
            yield ImuEvent(float(imu.t[i]), imu.acc[i], imu.gyr[i])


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
            s = None
            if isinstance(ev, ImuEvent):
                s = odo.add_imu(ev.t, ev.acc, ev.gyr)
            else:
                odo.add_rotor(ev.t, ev.speed)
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
