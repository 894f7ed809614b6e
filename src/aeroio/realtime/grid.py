"""The network's input grid built from streams as they arrive: IMU samples and rotor packets,
each with its own timestamp, resampled onto the checkpoint's uniform grid (e.g. 100 Hz, origin
at the first time both streams exist) exactly as the offline resampler does
(:func:`aeroio.geometry.lerp` between the bracketing samples, the formula of
:func:`aeroio.geometry.interp_vectors`; for a network whose IMU is the mean over each grid
interval, :func:`aeroio.geometry.interval_means` over the samples around it).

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

from aeroio.geometry import TIME_TOL, interval_means, lerp
from aeroio.log.resample import ImuResampling
from aeroio.realtime.rows import make_room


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


_STALE, _HELD = int(Point.STALE), int(Point.HELD)
PRE_ORIGIN = 0.2
"""s: IMU history kept before the grid's origin is known (interval means; a sampled IMU keeps
its last 16 samples)."""


class InputGrid:
    """Network inputs on a uniform ``rate`` Hz grid (see the module docstring). ``origin`` s:
    the grid's first point (default: the first time both streams exist). ``fixed_rotor``
    (n,): the rotor value of every grid point, for a network without rotor input (packets are
    then not waited for, and the grid starts with the IMU). ``imu``: how the IMU reaches the
    grid (the network's own). ``rotor_delay`` s: packets are taken this much earlier than
    stamped (see the module docstring). Grid values live in preallocated float32 buffers, so
    that a window is a slice."""

    def __init__(self, rate: float, window: int, policy: RotorPolicy = RotorPolicy(),
                 origin: float | None = None, fixed_rotor: np.ndarray | None = None,
                 imu: ImuResampling = ImuResampling.sample, rotor_delay: float = 0.0) -> None:
        self.rate = rate
        self.rotor_delay = float(rotor_delay)
        self._wait = policy.hold + self.rotor_delay  # s of IMU past a point before it closes
        self.length = window
        """Window length, grid points."""
        self.policy = policy
        self.origin = origin
        self.mean = ImuResampling(imu) == ImuResampling.mean
        """Whether the IMU is the mean over each grid interval (else sampled at each point)."""
        # sampled: the newest bracket suffices; a mean needs every sample of the interval (any
        # IMU rate), so that deque is trimmed by time instead (_trim_imu)
        self.imu: deque[tuple[float, np.ndarray, np.ndarray]] = deque(
            maxlen=None if self.mean else 16)
        self._rot_t: list[float] = []
        self._rot_w: list[np.ndarray] = []
        self.closed_until = -np.inf
        """Newest grid time already closed, s."""
        cap = max(4 * window, 64)
        self._acc = np.full((cap, 3), np.nan, dtype=np.float32)
        self._gyr = np.full((cap, 3), np.nan, dtype=np.float32)
        self._rotor: np.ndarray | None = None  # (cap, n) once the motor count is known
        self._fixed = fixed_rotor
        if fixed_rotor is not None:
            self._rotor = np.tile(np.asarray(fixed_rotor, np.float32), (cap, 1))
        self._status = np.zeros(cap, dtype=np.int8)
        self._offset = 0  # absolute index of buffer row 0
        self._filled = 0  # absolute index of the first grid point without IMU values
        self._closed = 0  # absolute index of the first open grid point

    def time(self, k: int) -> float:
        """Time of absolute grid index k, s (always origin + k / rate, as the offline
        resampler)."""
        assert self.origin is not None
        return self.origin + k / self.rate

    def add_imu(self, t: float, acc: np.ndarray, gyr: np.ndarray) -> None:
        self.imu.append((t, acc, gyr))
        if self.mean:
            self._trim_imu()

    def _trim_imu(self) -> None:
        """Drop IMU samples no grid point still to fill needs: those before the last one at or
        before the next point's interval start (before the grid's origin is known: older than
        :data:`PRE_ORIGIN` s)."""
        pts = self.imu
        if self.origin is None:
            keep = pts[-1][0] - PRE_ORIGIN
        else:
            keep = self.time(self._filled) - 1.0 / self.rate
        while len(pts) > 2 and pts[1][0] <= keep:
            pts.popleft()

    def add_rotor(self, t: float, speed: np.ndarray) -> bool:
        """Insert a packet by its timestamp ``t`` s (as stamped; taken ``rotor_delay`` earlier);
        False when it comes after its time was closed (dropped). A repeated timestamp keeps the
        first packet."""
        if self._fixed is not None:  # not an input of this network
            return True
        t -= self.rotor_delay
        if t <= self.closed_until:
            return False
        if self._rotor is None:
            self._rotor = np.full((self._acc.shape[0], speed.size), np.nan, dtype=np.float32)
        i = bisect.bisect_right(self._rot_t, t)
        if not (i > 0 and self._rot_t[i - 1] == t):
            self._rot_t.insert(i, t)
            self._rot_w.insert(i, speed)
        return True

    def advance(self, final: bool = False) -> list[int]:
        """Fill and close what the data now allow (``final``: no more rotor packets will come,
        and the points still open past the last one are stale, as offline, where the grid ends
        with the rotor data); returns the absolute indices of the grid points closed by this
        call, in order."""
        if self.origin is None:
            if not self.imu or (not self._rot_t and self._fixed is None):
                return []
            self.origin = max(self.imu[0][0], self._rot_t[0] if self._rot_t else -np.inf)
        if not self.imu:  # a given origin, and no IMU sample yet
            return []
        t_now = self.imu[-1][0]
        while True:  # 1. IMU values at every grid point the IMU has passed
            tau = self.time(self._filled)
            if tau > t_now + TIME_TOL:
                break
            r = self._row(self._filled)
            self._acc[r], self._gyr[r] = self._imu_at(tau)
            self._filled += 1
        closed = []
        while self._closed < self._filled:  # 2. close in order
            k = self._closed
            r = k - self._offset
            tau = self.time(k)
            if np.isnan(self._acc[r, 0]):  # before the IMU history (start-up)
                self._status[r] = Point.STALE
                self._closed += 1
                continue
            w, st = self._rotor_at(tau, t_now, final)
            if st is None:
                break
            if self._rotor is not None:  # (None: no packet yet, the point is stale)
                self._rotor[r] = np.nan if w is None else w
            self._status[r] = st
            self._closed += 1
            self.closed_until = max(self.closed_until, tau)
            closed.append(k)
        self._trim_packets()
        return closed

    def window(self, k: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, bool] | None:
        """(acc (L, 3), gyr (L, 3), rotor (L, n) float32 views, whether a rotor value in it was
        held) of the window ending at closed grid point k; None when a point in it is stale."""
        j = k + 1 - self._offset
        i = j - self.length
        if i < 0 or self._rotor is None:
            return None
        status = self._status[i:j]
        worst = int(status.max())  # STALE > HELD > MEASURED
        if worst == _STALE:
            return None
        return self._acc[i:j], self._gyr[i:j], self._rotor[i:j], worst == _HELD

    def _row(self, k: int) -> int:
        """Buffer row of grid point k, making room: rows before the oldest window still to come
        are dropped (the buffer doubles when the open points fill most of it)."""
        r = k - self._offset
        if r < self._acc.shape[0]:
            return r
        bufs: list[np.ndarray] = [self._acc, self._gyr, self._status]
        if self._rotor is not None:
            bufs.append(self._rotor)
        bufs, dropped = make_room(bufs, max(self._closed - self.length + 1 - self._offset, 0))
        self._acc, self._gyr, self._status = bufs[0], bufs[1], bufs[2]
        if self._rotor is not None:
            self._rotor = bufs[3]
        self._offset += dropped
        return k - self._offset

    def _imu_at(self, tau: float) -> tuple[np.ndarray | float, np.ndarray | float]:
        pts = self.imu
        if self.mean:
            if not pts or pts[0][0] > tau + TIME_TOL:
                return np.nan, np.nan
            t = np.array([p[0] for p in pts])
            x = np.array([np.concatenate([p[1], p[2]]) for p in pts], dtype=np.float64)
            m = interval_means(np.array([tau]), 1.0 / self.rate, t, x)[0]
            return m[:3], m[3:]
        if len(pts) == 1 and abs(pts[0][0] - tau) <= TIME_TOL:  # the grid starts on it
            return pts[0][1], pts[0][2]
        for n in range(len(pts) - 2, -1, -1):  # newest bracket first
            (t0, a0, g0), (t1, a1, g1) = pts[n], pts[n + 1]
            if t0 - TIME_TOL <= tau <= t1 + TIME_TOL:  # grid and IMU stamps differ by rounding
                return lerp(tau, t0, a0, t1, a1), lerp(tau, t0, g0, t1, g1)
            if t1 < tau:
                break
        return np.nan, np.nan

    def _rotor_at(self, tau: float, t_now: float, final: bool
                  ) -> tuple[np.ndarray | None, Point | None]:
        """Rotor value at grid time τ and its status (None: wait)."""
        if self._fixed is not None:
            return self._fixed, Point.MEASURED
        i = bisect.bisect_left(self._rot_t, tau)
        covered = bool(self._rot_t) and self._rot_t[-1] >= tau + self.policy.reorder - TIME_TOL
        timed_out = final or t_now - tau >= self._wait
        if i < len(self._rot_t) and (covered or timed_out):
            t1, w1 = self._rot_t[i], self._rot_w[i]
            if i == 0 or t1 == tau:
                return w1, Point.MEASURED
            return lerp(tau, self._rot_t[i - 1], self._rot_w[i - 1], t1, w1), Point.MEASURED
        if not timed_out:
            return None, None
        # at the end of the stream nothing past the last packet is held: the offline grid ends
        # with the rotor data (within rounding)
        limit = TIME_TOL if final else self.policy.hold
        if self._rot_t and tau - self._rot_t[-1] <= limit:
            return self._rot_w[-1], Point.HELD
        return None, Point.STALE

    def _trim_packets(self) -> None:
        """Drop rotor packets no open grid point needs (bounded memory)."""
        i = bisect.bisect_left(self._rot_t, self.closed_until) - 2
        if i > 64:
            del self._rot_t[:i], self._rot_w[:i]
