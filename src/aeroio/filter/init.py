"""Initial states: from ground truth (benchmark parity), a static start (gravity-aligned attitude
and gyro bias from the first still second — no ground truth needed), or given values."""

from __future__ import annotations

import dataclasses
from collections import deque

import numpy as np
from scipy.spatial.transform import Rotation

from aeroio.errors import AeroioError
from aeroio.filter.state import InitialState
from aeroio.geometry import TIME_TOL, heading
from aeroio.log.types import FlightLog, Imu

STILL_ACC_STD = 0.6
"""m/s²: accelerometer std below which the first second counts as still (hover vibration
included: a quadrotor holding position counts as still)."""
STILL_GYR_STD = 0.1
"""rad/s."""


def _first_imu_time(log: FlightLog, t: float) -> float:
    i = int(np.searchsorted(log.imu.t, t - TIME_TOL))
    if i >= log.imu.t.size:
        raise AeroioError(f"{log.origin}: start time {t:.3f} s is after the IMU data")
    return float(log.imu.t[i])


def from_ground_truth(log: FlightLog, t: float | None = None, level: bool = False
                      ) -> InitialState:
    """Attitude, velocity and position from ground truth at the first IMU sample ≥ ``t``
    (default: the start of the common span); biases zero. ``level``: a start at rest takes its
    roll and pitch from the accelerometer (:func:`level_at_rest`)."""
    if log.gt is None:
        raise AeroioError(f"{log.origin}: --init gt needs ground truth; use --init static")
    t0 = _first_imu_time(log, log.t0 if t is None else max(t, log.t0))
    p, q, v = log.gt.at(t0)
    init = InitialState(t0, q[0], v[0], p[0], how="ground truth")
    return level_at_rest(log, init) if level else init


REST_SPAN = 0.5
"""s: how long after a start the vehicle must rest for :func:`level_at_rest`."""
REST_SPEED = 0.2
"""m/s: the reference's speed stays below this over :data:`REST_SPAN` (the spline velocity of
relayed motion capture wanders by 0.1 m/s on a vehicle at rest)."""


def level_at_rest(log: FlightLog, init: InitialState) -> InitialState:
    """``init`` with roll and pitch from the mean specific force over the :data:`REST_SPAN` s
    after it (heading, velocity and position kept) when the vehicle rests then: the reference's
    speed below :data:`REST_SPEED` and the gyroscope's std below :data:`STILL_GYR_STD` on every
    axis. At rest the accelerometer measures gravity itself, and the filter integrates that
    accelerometer: a reference attitude whose tilt is off (a rigid body's marker noise and
    definition, 1–3° on Indiflight's starts) would leak g·sin(error) into the velocity until the
    first update. Otherwise ``init`` itself."""
    t = log.imu.t
    sel = (t >= init.t - TIME_TOL) & (t <= init.t + REST_SPAN)
    if log.gt is None or sel.sum() < 10 or t[sel][-1] < init.t + 0.9 * REST_SPAN \
            or init.t + REST_SPAN > log.gt.t[-1]:
        return init
    speed = np.linalg.norm(log.gt.at(np.linspace(init.t, init.t + REST_SPAN, 26))[2], axis=1)
    if speed.max() >= REST_SPEED or log.imu.gyr[sel].std(axis=0).max() >= STILL_GYR_STD:
        return init
    q = gravity_aligned(log.imu.acc[sel].mean(axis=0), float(heading(init.q[None])[0]))
    return dataclasses.replace(init, q=q, how=init.how + ", roll and pitch from the "
                               f"accelerometer at rest over {REST_SPAN} s")


def gravity_aligned(acc_mean: np.ndarray, yaw: float = 0.0) -> np.ndarray:
    """Body→world quaternion (x,y,z,w) whose body z maps the measured specific force (3,) onto
    world +z, with heading ``yaw`` rad (:func:`~aeroio.geometry.heading`: body x's direction on
    the horizontal)."""
    z = acc_mean / np.linalg.norm(acc_mean)
    # rotation taking body z-axis measurement to world z: R such that R z = e_z; the smallest
    # such rotation has a heading of its own when tilted, which the turn about world z replaces
    tilt, _ = Rotation.align_vectors([[0.0, 0.0, 1.0]], [z])
    turn = yaw - float(heading(tilt.as_quat()[None])[0])
    return (Rotation.from_euler("z", turn) * tilt).as_quat()


def static_start(log: FlightLog, duration: float = 1.0, yaw: float = 0.0,
                 p: np.ndarray | None = None) -> InitialState:
    """Static start: over the first ``duration`` s the vehicle must be still; the mean specific
    force gives roll and pitch, the mean gyro the gyro bias; v = 0; yaw and position as given
    (default 0) — they are unobservable from the IMU alone."""
    t = log.imu.t
    sel = t <= t[0] + duration
    if sel.sum() < 10:
        raise AeroioError(f"{log.origin}: fewer than 10 IMU samples in the first {duration} s")
    a, w = log.imu.acc[sel], log.imu.gyr[sel]
    a_std, w_std = a.std(axis=0).max(), w.std(axis=0).max()
    if a_std > STILL_ACC_STD or w_std > STILL_GYR_STD:
        raise AeroioError(f"{log.origin}: not still during the first {duration} s (acc std "
                          f"{a_std:.2f} m/s², gyro std {w_std:.3f} rad/s); use --init gt or "
                          "--init given")
    t0 = float(t[np.flatnonzero(sel)[-1]])
    q = gravity_aligned(a.mean(axis=0), yaw)
    return InitialState(t0, q, np.zeros(3), np.zeros(3) if p is None else np.asarray(p, float),
                        bg=w.mean(axis=0), how=f"static start over {duration} s")


def given(log: FlightLog, t: float | None = None, q: np.ndarray | None = None,
          v: np.ndarray | None = None, p: np.ndarray | None = None,
          yaw: float = 0.0) -> InitialState:
    """User-given start: ``v`` (3,) m/s world, ``p`` (3,) m world (default 0); attitude ``q``
    (x,y,z,w) or, by default, roll and pitch from gravity over the first 50 ms with heading
    ``yaw`` rad."""
    t0 = _first_imu_time(log, log.imu.t[0] if t is None else t)
    if q is None:
        sel = (log.imu.t >= t0) & (log.imu.t <= t0 + 0.05)
        q = gravity_aligned(log.imu.acc[sel].mean(axis=0), yaw)
    return InitialState(t0, np.asarray(q, float), np.zeros(3) if v is None else np.asarray(v,
                        float), np.zeros(3) if p is None else np.asarray(p, float), how="given")


class StaticStartBuffer:
    """A static start for streams: collects IMU samples until ``duration`` s are in, then gives
    :func:`static_start` over them (the same rule as offline). While the vehicle is not still
    (a stream joined in flight, or a hand-held start) the window slides on: the first still
    ``duration`` s start it."""

    def __init__(self, duration: float = 1.0) -> None:
        self.duration = duration
        self._t: deque[float] = deque()
        self._acc: deque[np.ndarray] = deque()
        self._gyr: deque[np.ndarray] = deque()

    def add(self, t: float, acc: np.ndarray, gyr: np.ndarray) -> InitialState | None:
        """The initial state once ``duration`` still s are buffered (None before)."""
        self._t.append(t)
        self._acc.append(acc)
        self._gyr.append(gyr)
        while len(self._t) > 1 and t - self._t[1] >= self.duration:
            for d in (self._t, self._acc, self._gyr):
                d.popleft()
        if t - self._t[0] < self.duration:
            return None
        log = FlightLog("stream", Imu(np.array(self._t), np.array(self._acc),
                                      np.array(self._gyr)))
        try:
            return static_start(log, self.duration)
        except AeroioError:  # not still yet
            return None
