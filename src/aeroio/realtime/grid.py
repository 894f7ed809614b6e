"""The network's input grid built from streams as they arrive: IMU samples and rotor packets,
each with its own timestamp, resampled onto the checkpoint's uniform grid (e.g. 100 Hz, origin
at the first time both streams exist) exactly as the offline resampler does
(:func:`aeroio.log.resample.interp_vectors`, linear between the bracketing samples).

A grid point gets its IMU values when the IMU has passed it, and closes (its rotor value is
fixed) once rotor data covers it or the wait runs out (:class:`RotorPolicy`):

* **late** packets (stamped in the past) are used as long as the grid points they cover are
  still open; a grid point stays open until the IMU is ``hold`` seconds past it;
* **out of order** packets are inserted by timestamp; a grid point closes only when a packet
  stamped ``reorder`` seconds after it is in, so reordering within that window changes nothing;
  a packet older than the newest grid point already closed cannot change the past and is
  dropped (counted by the caller);
* **missing** packets: once the IMU is ``hold`` past an open grid point, the last rotor value is
  held there (status ``HELD``) provided it is at most ``hold`` old; otherwise the grid point is
  ``STALE``.
"""

from __future__ import annotations

import bisect
from collections import deque
from dataclasses import dataclass
from enum import IntEnum

import numpy as np

from aeroio.geometry import TIME_TOL
from aeroio.log.resample import interp_vectors


@dataclass(frozen=True)
class RotorPolicy:
    """Handling of late, out-of-order and missing rotor telemetry."""

    hold: float = 0.05
    """s: how long a grid point waits for rotor data, and the longest the last value is held."""
    reorder: float = 0.0
    """s: a grid point closes only once a packet stamped this much after it has arrived (or the
    hold runs out), so packets arriving out of order within this window are used exactly. The
    price is latency: a measurement then reaches the returned state ``reorder`` s later (the
    rollback keeps everything after it exact). 0: no waiting."""


class Point(IntEnum):
    """How a closed grid point got its rotor value."""

    MEASURED = 1
    """Interpolated between rotor packets."""
    HELD = 2
    """The last packet held (telemetry late or missing, within the hold)."""
    STALE = 3
    """No usable rotor data (or before the IMU history): windows over it are not run."""


def _lerp(tau: float, t0: float, x0: np.ndarray, t1: float, x1: np.ndarray) -> np.ndarray:
    """Linear interpolation at τ between two samples, the offline resampler's arithmetic."""
    return interp_vectors(np.array([tau]), np.array([t0, t1]), np.stack([x0, x1]))[0]


class InputGrid:
    """Network inputs on a uniform ``rate`` Hz grid (see the module docstring). ``origin`` s:
    the grid's first point (default: the first time both streams exist)."""

    def __init__(self, rate: float, window: int, policy: RotorPolicy = RotorPolicy(),
                 origin: float | None = None) -> None:
        self.rate = rate
        self.length = window
        """Window length, grid points."""
        self.policy = policy
        self.origin = origin
        self.imu: deque[tuple[float, np.ndarray, np.ndarray]] = deque(maxlen=16)
        self._rot_t: list[float] = []
        self._rot_w: list[np.ndarray] = []
        self.closed_until = -np.inf
        """Newest grid time already closed, s."""
        self._acc: list[np.ndarray | None] = []
        self._gyr: list[np.ndarray | None] = []
        self._rotor: list[np.ndarray | None] = []
        self._status: list[Point] = []
        self._offset = 0  # absolute index of the first kept grid point

    def time(self, k: int) -> float:
        """Time of absolute grid index k, s (always origin + k / rate, as the offline
        resampler)."""
        assert self.origin is not None
        return self.origin + k / self.rate

    def add_imu(self, t: float, acc: np.ndarray, gyr: np.ndarray) -> None:
        self.imu.append((t, acc, gyr))

    def add_rotor(self, t: float, speed: np.ndarray) -> bool:
        """Insert a packet by its timestamp; False when it comes after its time was closed
        (dropped). A repeated timestamp keeps the first packet."""
        if t <= self.closed_until:
            return False
        i = bisect.bisect_right(self._rot_t, t)
        if not (i > 0 and self._rot_t[i - 1] == t):
            self._rot_t.insert(i, t)
            self._rot_w.insert(i, speed)
        return True

    def advance(self, final: bool = False) -> list[int]:
        """Fill and close what the data now allow (``final``: no more rotor packets will come);
        returns the absolute indices of the grid points closed by this call, in order."""
        if self.origin is None:
            if not self.imu or not self._rot_t:
                return []
            self.origin = max(self.imu[0][0], self._rot_t[0])
        t_now = self.imu[-1][0]
        while True:  # 1. IMU values at every grid point the IMU has passed
            tau = self.time(self._offset + len(self._acc))
            if tau > t_now + TIME_TOL:
                break
            a, g = self._imu_at(tau)
            self._acc.append(a)
            self._gyr.append(g)
        closed = []
        while len(self._status) < len(self._acc):  # 2. close in order
            k = self._offset + len(self._status)
            tau = self.time(k)
            if self._acc[k - self._offset] is None:  # before the IMU history (start-up)
                self._rotor.append(None)
                self._status.append(Point.STALE)
                continue
            w, st = self._rotor_at(tau, t_now, final)
            if st is None:
                break
            self._rotor.append(None if w is None else w.astype(np.float32))
            self._status.append(st)
            self.closed_until = max(self.closed_until, tau)
            closed.append(k)
        self._trim()
        return closed

    def window(self, k: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[Point]] | None:
        """(acc (L, 3), gyr (L, 3), rotor (L, n) float32, statuses) of the window ending at grid
        point k; None when a point in it is stale."""
        i, j = k - self.length + 1 - self._offset, k + 1 - self._offset
        status = self._status[i:j]
        if any(s == Point.STALE for s in status):
            return None
        return (np.stack(self._acc[i:j]), np.stack(self._gyr[i:j]),  # type: ignore[arg-type]
                np.stack(self._rotor[i:j]), status)  # type: ignore[arg-type]

    def _imu_at(self, tau: float) -> tuple[np.ndarray | None, np.ndarray | None]:
        pts = self.imu
        for n in range(len(pts) - 1):
            (t0, a0, g0), (t1, a1, g1) = pts[n], pts[n + 1]
            if t0 - TIME_TOL <= tau <= t1 + TIME_TOL:  # grid and IMU stamps differ by rounding
                tc = min(max(tau, t0), t1)
                return (_lerp(tc, t0, a0, t1, a1).astype(np.float32),
                        _lerp(tc, t0, g0, t1, g1).astype(np.float32))
        return None, None

    def _rotor_at(self, tau: float, t_now: float, final: bool
                  ) -> tuple[np.ndarray | None, Point | None]:
        """Rotor value at grid time τ and its status (None: wait)."""
        i = bisect.bisect_left(self._rot_t, tau)
        covered = bool(self._rot_t) and self._rot_t[-1] >= tau + self.policy.reorder - TIME_TOL
        timed_out = final or t_now - tau >= self.policy.hold
        if i < len(self._rot_t) and (covered or timed_out):
            t1, w1 = self._rot_t[i], self._rot_w[i]
            if i == 0 or t1 == tau:
                return w1.copy(), Point.MEASURED
            return _lerp(tau, self._rot_t[i - 1], self._rot_w[i - 1], t1, w1), Point.MEASURED
        if not timed_out:
            return None, None
        if self._rot_t and tau - self._rot_t[-1] <= self.policy.hold:
            return self._rot_w[-1].copy(), Point.HELD
        return None, Point.STALE

    def _trim(self) -> None:
        """Drop grid points and rotor packets no future window needs (bounded memory)."""
        drop = len(self._status) - 2 * self.length
        if drop >= self.length:
            for buf in (self._acc, self._gyr, self._rotor, self._status):
                del buf[:drop]
            self._offset += drop
        i = bisect.bisect_left(self._rot_t, self.closed_until) - 2
        if i > 64:
            del self._rot_t[:i], self._rot_w[:i]
