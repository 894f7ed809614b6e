"""Barometric height: h = p_z + b_h, with b_h the barometer's bias (the 16th error state), a
random walk of density ``baro_bias_rw`` (weather and temperature move the pressure datum).

Heights are taken about the filter's start: z = h_baro − h_baro(t₀) + p̂₀_z (the log's datum,
sea level or take-off, does not matter; h_baro(t₀) interpolated between the samples around the
start), averaged over consecutive intervals of 1/``baro_rate`` s from the start (the σ
``baro_sigma`` is that of one averaged value). :class:`BaroUpdates` does this sample by sample,
for a whole log offline and for the streaming odometry alike."""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from aeroio.filter.config import FilterConfig
from aeroio.filter.kinds import Kind
from aeroio.filter.measurements import Item, Measurements, from_items, item
from aeroio.geometry import TIME_TOL
from aeroio.log.types import FlightLog


@njit(cache=True, nogil=True)
def observe(R, v, p, bg, bh, z, aux, H, r):
    """h = p_z + b_h (m); H = e_pz + e_bh."""
    H[0, 8] = 1.0
    H[0, 15] = 1.0
    r[0] = z[0] - p[2] - bh[0]


class Binned:
    """Means of samples over consecutive intervals of 1/``rate`` s from ``t0`` s, each stamped at
    the mean time of its samples; samples before ``t0`` are not taken. ``add`` returns the
    intervals it closed, ``close`` the last one. Running sums, not lists: a sample costs a few
    additions (the barometer and magnetometer give one every few ms, offline and streaming)."""

    def __init__(self, rate: float, t0: float) -> None:
        self.rate, self.t0 = rate, t0
        self._bin = -1
        self._n = 0
        self._t = 0.0
        self._x: np.ndarray | None = None

    def add(self, t: float, x: np.ndarray) -> list[tuple[float, np.ndarray]]:
        if t < self.t0 - TIME_TOL:
            return []
        b = math.floor((t - self.t0) * self.rate + TIME_TOL)
        out = self.close() if b != self._bin else []
        self._bin = b
        self._n += 1
        self._t += t
        x = np.asarray(x, np.float64)
        self._x = x.copy() if self._x is None else self._x + x
        return out

    def close(self) -> list[tuple[float, np.ndarray]]:
        if not self._n:
            return []
        assert self._x is not None
        out = [(self._t / self._n, self._x / self._n)]
        self._n, self._t, self._x = 0, 0.0, None
        return out


class BaroUpdates:
    """Barometer samples in, height measurements out, for a filter that starts at ``t0`` s at
    ``p0`` (3,) m world."""

    def __init__(self, cfg: FilterConfig, t0: float, p0: np.ndarray) -> None:
        self.cfg, self.t0, self.z0 = cfg, t0, float(p0[2])
        self._prev: tuple[float, float] | None = None
        self._datum: float | None = None
        self._bins = Binned(cfg.baro_rate, t0)

    def add(self, t: float, height: float) -> list[Item]:
        """One sample at ``t`` s: height m (any datum)."""
        if self._datum is None:
            if t < self.t0 - TIME_TOL:
                self._prev = (t, float(height))
                return []
            self._datum = float(np.interp(self.t0, [self._prev[0], t], [self._prev[1], height])
                                if self._prev is not None else height)
        return self._items(self._bins.add(t, np.array([height])))

    def close(self) -> list[Item]:
        """End of the stream: the last interval."""
        return self._items(self._bins.close())

    def _items(self, means: list[tuple[float, np.ndarray]]) -> list[Item]:
        assert self._datum is not None or not means
        return [item(t, Kind.HEIGHT, h[0] - self._datum + self.z0, self.cfg.baro_sigma**2)
                for t, h in means]


def measurements(log: FlightLog, cfg: FilterConfig, t0: float, p0: np.ndarray) -> Measurements:
    """The height updates of a whole log (:class:`BaroUpdates` over its samples)."""
    b = log.baro
    if b is None or b.t[-1] < t0:
        return Measurements.concat([])
    u = BaroUpdates(cfg, t0, p0)
    items = [x for k in range(b.t.size) for x in u.add(float(b.t[k]), float(b.height[k]))]
    return from_items(items + u.close(), "baro")
