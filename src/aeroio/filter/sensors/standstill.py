"""Standstill: zero velocity and zero rate while the vehicle stands still (landed, or held),
detected from the IMU and the rotors.

Windows of :data:`WINDOW` s from the filter's start (the IMU samples with t in (e_k, e_k+1]) are
still when the specific force's magnitude stays within :data:`ACC_TOL` of gravity with a spread
below :data:`ACC_STD`, every gyroscope rate is below :data:`GYR_MAX`, and, where the log has
rotors, every rotor packet of the window (from the last one at or before it) is stopped: below
:data:`ROTOR_STOPPED` rad/s, or :data:`COMMAND_STOPPED` of full for motor commands (a hovering
vehicle is quiet too, but its rotors turn). Each still window gives, at its last sample,

* zero velocity (:data:`Kind.ZERO_VELOCITY`): z = 0 m/s world, σ ``zupt_sigma``;
* zero rate (:data:`Kind.ZERO_RATE`): z = the window's mean gyroscope rate, h = b_g, with the
  covariance of that mean, σ_g² / T (white-noise density σ_g = ``gyr_noise``, T the window).

The test of a window is one function (:func:`still`), on a whole log's slices offline and on
the samples a stream gathered (:class:`StillUpdates`; it judges the rotors by the packets that
arrived by the window's end)."""

from __future__ import annotations

import numpy as np
from numba import njit

from aeroio.filter.config import FilterConfig
from aeroio.filter.kinds import Kind
from aeroio.filter.measurements import Item, Measurements, from_items, item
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
ROTOR_STOPPED = 100.0
"""rad/s (about 950 rpm): a turning propeller is faster (idle is 1500 rpm and up)."""
COMMAND_STOPPED = 0.05
"""Motor command, fraction of full: below it a motor is stopped."""


@njit(cache=True, nogil=True)
def observe_rate(R, v, p, bg, bh, z, aux, H, r):
    """h = b_g (rad/s); H_bg = I."""
    for i in range(3):
        H[i, 12 + i] = 1.0
        r[i] = z[i] - bg[i]


def still(acc: np.ndarray, gyr: np.ndarray, rotors: np.ndarray | None, command: bool) -> bool:
    """Whether one window is still: acc (n, 3) m/s², gyr (n, 3) rad/s, the rotor packets (k, m)
    rad/s or commands 0..1 (None: no rotors) (module docstring)."""
    if acc.shape[0] < 5:
        return False
    a = np.linalg.norm(acc, axis=1)
    if abs(a.mean() - G0) > ACC_TOL or a.std() > ACC_STD or np.abs(gyr).max() > GYR_MAX:
        return False
    if rotors is None:
        return True
    stop = COMMAND_STOPPED if command else ROTOR_STOPPED
    return bool(rotors.size) and bool(np.all(rotors < stop))


def _items(cfg: FilterConfig, t: float, gyr: np.ndarray) -> list[Item]:
    return [item(t, Kind.ZERO_VELOCITY, np.zeros(3), np.eye(3) * cfg.zupt_sigma**2),
            item(t, Kind.ZERO_RATE, gyr.mean(axis=0), np.eye(3) * cfg.gyr_noise**2 / WINDOW)]


def measurements(log: FlightLog, cfg: FilterConfig, t0: float) -> Measurements:
    """The standstill updates of a whole log from the filter's start ``t0`` s."""
    imu = log.imu
    edges = np.arange(t0, imu.t[-1] + TIME_TOL, WINDOW)
    if edges.size < 2:
        return Measurements.concat([])
    b = np.searchsorted(imu.t, edges + TIME_TOL, side="right")
    rot = log.rotors
    rb = None if rot is None else np.searchsorted(rot.t, edges + TIME_TOL, side="right")
    items: list[Item] = []
    for k in range(edges.size - 1):
        i, j = b[k], b[k + 1]
        r = None
        if rot is not None and rb is not None:
            r = rot.speed[max(rb[k] - 1, 0):rb[k + 1]]
        if still(imu.acc[i:j], imu.gyr[i:j], r, bool(rot is not None and rot.command)):
            items += _items(cfg, float(imu.t[j - 1]), imu.gyr[i:j])
    return from_items(items, "standstill")


class StillUpdates:
    """The standstill test sample by sample (a stream), from the filter's start ``t0`` s:
    ``add_imu`` returns the updates of the window it closed; ``add_rotor`` takes the packets."""

    def __init__(self, cfg: FilterConfig, t0: float, command: bool | None) -> None:
        self.cfg, self.t0, self.command = cfg, t0, command
        self._k = 0
        self._acc: list[np.ndarray] = []
        self._gyr: list[np.ndarray] = []
        self._t: list[float] = []
        self._rot: list[tuple[float, np.ndarray]] = []

    def _edge(self, k: int) -> float:
        return self.t0 + k * WINDOW

    def add_rotor(self, t: float, speed: np.ndarray) -> None:
        self._rot.append((t, np.asarray(speed, np.float64)))

    def add_imu(self, t: float, acc: np.ndarray, gyr: np.ndarray) -> list[Item]:
        out: list[Item] = []
        if t <= self._edge(0) + TIME_TOL:
            return out
        while t > self._edge(self._k + 1) + TIME_TOL:
            out += self._close()
        self._t.append(t)
        self._acc.append(np.asarray(acc, np.float64))
        self._gyr.append(np.asarray(gyr, np.float64))
        return out

    def close(self, t_last: float) -> list[Item]:
        """End of the stream at the IMU sample ``t_last`` s: the windows that end by it."""
        out: list[Item] = []
        while self._edge(self._k + 1) <= t_last + TIME_TOL:
            out += self._close()
        return out

    def _close(self) -> list[Item]:
        lo, hi = self._edge(self._k), self._edge(self._k + 1)
        self._k += 1
        rotors = None
        if self.command is not None:
            before = [i for i, (t, _) in enumerate(self._rot) if t <= lo + TIME_TOL]
            first = before[-1] if before else 0
            rows = [s for t, s in self._rot[first:] if t <= hi + TIME_TOL]
            rotors = np.array(rows) if rows else np.zeros((0, 1))
            self._rot = self._rot[first:]
        out: list[Item] = []
        if self._t and still(np.array(self._acc), np.array(self._gyr), rotors,
                             bool(self.command)):
            out = _items(self.cfg, self._t[-1], np.array(self._gyr))
        self._t, self._acc, self._gyr = [], [], []
        return out
