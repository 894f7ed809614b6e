"""GPS position and velocity: h = p and h = v in the world frame (east-north-up).

The receiver reports a fix ``gps_delay`` s after the instant it describes (PX4's EKF2_GPS_DELAY,
110 ms by default); each fix is applied at its own instant, t − delay, which the filter reaches
exactly (offline it is one more event in the loop; streaming rolls back to it).

Positions are taken about the filter's start: z = p_gps − a + p̂₀, with a the fix's position at
the start t₀. One fix would put its noise into every position after it, so a is the mean over
the first :data:`ANCHOR_FIXES` fixes of p_k − d_k, d_k their displacement since t₀ integrated
from the fixes' velocities (trapezoids, the first from the velocity interpolated at t₀); the
positions are fused from the fix that completes it on (the fixes before it give velocity only;
fixes inside an outage give nothing, not even to the datum).
A filter that starts at the reference's position therefore does not see the GPS datum as an
error. :class:`GpsUpdates` does this fix by fix, for a whole log offline and for the streaming
odometry alike."""

from __future__ import annotations

import numpy as np
from numba import njit

from aeroio.filter.config import FilterConfig
from aeroio.filter.kinds import Kind
from aeroio.filter.measurements import Item, Measurements, from_items, item
from aeroio.geometry import TIME_TOL, lerp
from aeroio.log.types import FlightLog

UNMEASURED = 1e3
"""m/s: the σ given to a vertical velocity the receiver did not measure (no weight at all)."""
ANCHOR_FIXES = 5
"""Fixes averaged into the position datum (module docstring)."""
MAX_ANCHOR = 2.0
"""s: the longest the first fix may follow the filter's start for positions to be anchored
(later: no position updates, velocity only)."""


@njit(cache=True, nogil=True)
def observe_velocity(R, v, p, bg, bh, z, aux, H, r):
    """h = v (world, m/s); H_v = I. Also the standstill's zero velocity."""
    for i in range(3):
        H[i, 3 + i] = 1.0
        r[i] = z[i] - v[i]


@njit(cache=True, nogil=True)
def observe_position(R, v, p, bg, bh, z, aux, H, r):
    """h = p (world, m); H_p = I."""
    for i in range(3):
        H[i, 6 + i] = 1.0
        r[i] = z[i] - p[i]


def outside(t: float, outage: tuple[float, float] | None) -> bool:
    """Whether ``t`` s lies outside the GPS outage [T0, T1) (always, without one)."""
    return outage is None or t < outage[0] or t >= outage[1]


class GpsUpdates:
    """Fixes in, measurements out, for a filter that starts at ``t0`` s at ``p0`` (3,) m world:
    velocity (σ ``gps_vel_sigma``) and position (σ ``gps_pos_sigma`` horizontal,
    ``gps_alt_sigma`` vertical) at each fix's instant from the start on, none inside
    ``outage`` (T0, T1) s (the fix's instant is what counts)."""

    def __init__(self, cfg: FilterConfig, t0: float, p0: np.ndarray,
                 outage: tuple[float, float] | None = None) -> None:
        self.cfg, self.t0, self.p0, self.outage = cfg, t0, np.asarray(p0, np.float64), outage
        self._prev: tuple[float, np.ndarray] | None = None  # (τ, v) of the last fix before t₀
        self._last: tuple[float, np.ndarray] | None = None  # (τ, v) of the last fix after it
        self._d = np.zeros(3)  # displacement since t₀, m
        self._sum = np.zeros(3)
        self._n = 0
        self.datum: np.ndarray | None = None
        """a (3,) m: the fixes' position at the start, once :data:`ANCHOR_FIXES` fixes came."""
        self._Sv = np.eye(3) * cfg.gps_vel_sigma**2
        self._Sh = np.diag([cfg.gps_vel_sigma**2, cfg.gps_vel_sigma**2, UNMEASURED**2])
        self._Sp = np.diag([cfg.gps_pos_sigma**2, cfg.gps_pos_sigma**2, cfg.gps_alt_sigma**2])

    def _anchor(self, tau: float, p: np.ndarray, v: np.ndarray) -> None:
        """Take one more fix after the start into the datum (module docstring)."""
        if self._last is None:
            if tau - self.t0 > MAX_ANCHOR:
                self._n = -1  # too late: velocity only
                return
            v0 = v if self._prev is None else lerp(self.t0, self._prev[0], self._prev[1], tau, v)
            self._d = 0.5 * (v0 + v) * (tau - self.t0)
        else:
            self._d = self._d + 0.5 * (self._last[1] + v) * (tau - self._last[0])
        self._last = (tau, v)
        self._sum += p - self._d
        self._n += 1
        if self._n == ANCHOR_FIXES:
            self.datum = self._sum / ANCHOR_FIXES

    def add(self, t: float, p: np.ndarray, v: np.ndarray, vertical: bool = True) -> list[Item]:
        """One fix stamped ``t`` s: p (3,) m ENU (any origin), v (3,) m/s ENU; ``vertical``:
        whether v's up component was measured (else it is left out: σ :data:`UNMEASURED`)."""
        tau = t - self.cfg.gps_delay
        p, v = np.asarray(p, np.float64), np.asarray(v, np.float64)
        if tau < self.t0 - TIME_TOL:
            self._prev = (tau, v)
            return []
        if not outside(tau, self.outage):
            return []
        if self.datum is None and self._n >= 0:
            self._anchor(tau, p, v)
        out = [item(tau, Kind.GPS_VELOCITY, v, self._Sv if vertical else self._Sh)]
        if self.datum is not None:
            out.append(item(tau, Kind.GPS_POSITION, p - self.datum + self.p0, self._Sp))
        return out


def anchored(t: np.ndarray, p: np.ndarray, v: np.ndarray, t0: float, p0: np.ndarray
             ) -> np.ndarray | None:
    """(N, 3) m: fixes ``p`` (N, 3) with velocities ``v`` at their instants ``t`` (N,) s taken
    about the filter's start (``t0`` s at ``p0`` (3,) m world) as :class:`GpsUpdates` takes
    them, or None when it would fuse no position."""
    u = GpsUpdates(FilterConfig(gps_delay=0.0), t0, p0)
    for k in range(t.size):
        u.add(float(t[k]), p[k], v[k])
        if u.datum is not None:
            return p - u.datum + np.asarray(p0, np.float64)
    return None


def measurements(log: FlightLog, cfg: FilterConfig, t0: float, p0: np.ndarray,
                 outage: tuple[float, float] | None = None) -> Measurements:
    """The GPS updates of a whole log (:class:`GpsUpdates` over its fixes)."""
    g = log.gps
    if g is None:
        return Measurements.concat([])
    u = GpsUpdates(cfg, t0, p0, outage)
    items = [x for k in range(g.t.size)
             for x in u.add(float(g.t[k]), g.p[k], g.v[k], g.vertical)]
    return from_items(items, "gps")
