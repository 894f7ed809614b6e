"""Standstill: zero velocity and zero rate while the vehicle stands still (landed, or held),
detected from the IMU and the rotors.

A window of :data:`WINDOW` s is still when the specific force's magnitude stays within
:data:`ACC_TOL` of gravity with a spread below :data:`ACC_STD`, every gyroscope rate is below
:data:`GYR_MAX`, and, where the log has rotors, every rotor is below :data:`ROTOR_IDLE` of its
flight level (the log's 95th percentile): a hovering vehicle is quiet too, but its rotors turn.
Each still window (non-overlapping, from the filter's start) gives

* zero velocity (:data:`Kind.ZERO_VELOCITY`): z = 0 m/s world, σ ``zupt_sigma``;
* zero rate (:data:`Kind.ZERO_RATE`): z = the window's mean gyroscope rate, h = b_g, with the
  covariance of that mean, σ_g² / T (white-noise density σ_g = ``gyr_noise``, T the window)."""

from __future__ import annotations

import numpy as np
from numba import njit

from aeroio.filter.config import FilterConfig
from aeroio.filter.kinds import Kind
from aeroio.filter.measurements import Measurements
from aeroio.geometry import G0, TIME_TOL
from aeroio.log.types import FlightLog

WINDOW = 0.5
"""s: the length of one standstill window."""
ACC_TOL = 0.4
"""m/s²: the window's mean |specific force| must be this close to g."""
ACC_STD = 0.25
"""m/s²: the spread (std) of |specific force| over the window must stay below this."""
GYR_MAX = 0.08
"""rad/s: every gyroscope rate of the window must stay below this (biases included)."""
ROTOR_IDLE = 0.3
"""Every rotor must stay below this fraction of its flight level (the log's 95th percentile)."""


@njit(cache=True, nogil=True)
def observe_rate(R, v, p, bg, bh, z, aux, H, r):
    """h = b_g (rad/s); H_bg = I."""
    for i in range(3):
        H[i, 12 + i] = 1.0
        r[i] = z[i] - bg[i]


def still_windows(log: FlightLog, t0: float | None = None) -> tuple[np.ndarray, np.ndarray]:
    """The still windows from ``t0`` s (default the log's start): their end times (K,) s and mean
    gyroscope rates (K, 3) rad/s body."""
    imu = log.imu
    start = imu.t[0] if t0 is None else t0
    edges = np.arange(start, imu.t[-1] + TIME_TOL, WINDOW)
    if edges.size < 2:
        return np.zeros(0), np.zeros((0, 3))
    b = np.searchsorted(imu.t, edges, side="right")
    a_norm = np.linalg.norm(imu.acc, axis=1)
    rot = log.rotors
    if rot is not None:
        level = np.percentile(rot.speed, 95, axis=0)
        rb = np.searchsorted(rot.t, edges, side="right")
    ends, rates = [], []
    for k in range(edges.size - 1):
        i, j = b[k], b[k + 1]
        if j - i < 5:
            continue
        a = a_norm[i:j]
        if abs(a.mean() - G0) > ACC_TOL or a.std() > ACC_STD:
            continue
        if np.abs(imu.gyr[i:j]).max() > GYR_MAX:
            continue
        if rot is not None:
            ri, rj = max(rb[k] - 1, 0), rb[k + 1]
            if rj <= ri or np.any(rot.speed[ri:rj] > ROTOR_IDLE * level):
                continue
        ends.append(imu.t[j - 1])
        rates.append(imu.gyr[i:j].mean(axis=0))
    return np.array(ends), np.array(rates).reshape(-1, 3)


def measurements(log: FlightLog, cfg: FilterConfig, t0: float) -> Measurements:
    """Zero-velocity and zero-rate updates over the log's still windows from ``t0`` s."""
    t, w = still_windows(log, t0)
    n = t.size
    zv = Measurements.make(Kind.ZERO_VELOCITY, t, np.zeros((n, 3)),
                           np.tile(np.eye(3) * cfg.zupt_sigma**2, (n, 1, 1)), "zero velocity")
    zr = Measurements.make(Kind.ZERO_RATE, t, w,
                           np.tile(np.eye(3) * cfg.gyr_noise**2 / WINDOW, (n, 1, 1)),
                           "zero rate")
    return Measurements.concat([zv, zr])
