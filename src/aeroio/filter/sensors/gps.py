"""GPS position and velocity: h = p and h = v in the world frame (east-north-up).

The receiver reports a fix ``delay`` s after the instant it describes (PX4's EKF2_GPS_DELAY, 110
ms by default); each fix is applied at its own instant, t − delay, which the filter reaches
exactly (offline it is in the past of nothing; streaming rolls back). Positions are taken about
the filter's start: z = p_gps − p_gps(t₀) + p̂₀, the fix interpolated (or extrapolated with its
velocity, up to :data:`MAX_ANCHOR` s) at the start t₀, so a filter that starts at the reference's
position does not see the GPS datum as an error."""

from __future__ import annotations

import numpy as np
from numba import njit

from aeroio.filter.config import FilterConfig
from aeroio.filter.kinds import Kind
from aeroio.filter.measurements import Measurements
from aeroio.geometry import TIME_TOL, interp_vectors
from aeroio.log.types import FlightLog

MAX_ANCHOR = 2.0
"""s: the longest the first fix may follow the filter's start for positions to be anchored by
extrapolating it back with its velocity (later: no position updates, velocity only)."""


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


def outside(t: np.ndarray, outage: tuple[float, float] | None) -> np.ndarray:
    """(N,) bool: the times ``t`` s outside the GPS outage [T0, T1) (all of them without one)."""
    if outage is None:
        return np.ones(t.shape, bool)
    return (t < outage[0]) | (t >= outage[1])


def measurements(log: FlightLog, cfg: FilterConfig, t0: float, p0: np.ndarray,
                 outage: tuple[float, float] | None = None) -> Measurements:
    """GPS position (σ ``gps_pos_sigma`` horizontal, ``gps_alt_sigma`` vertical) and velocity
    (σ ``gps_vel_sigma``) from the log's fixes from the filter's start ``t0`` s at position
    ``p0`` (3,) m world, none inside ``outage`` (T0, T1) s on the log's clock (the fix's
    instant is what counts)."""
    g = log.gps
    if g is None:
        return Measurements.concat([])
    t = g.t - cfg.gps_delay
    keep = (t >= t0 - TIME_TOL) & outside(t, outage)
    parts = [Measurements.make(Kind.GPS_VELOCITY, t[keep], g.v[keep],
                               np.tile(np.eye(3) * cfg.gps_vel_sigma**2, (keep.sum(), 1, 1)),
                               "gps velocity")]
    first = int(np.searchsorted(t, t0 - TIME_TOL))
    if first < t.size and t[first] - t0 <= MAX_ANCHOR:
        if first > 0:
            anchor = interp_vectors(np.array([t0]), t, g.p)[0]
        else:  # the first fix after the start: back to it along its velocity
            anchor = g.p[0] - g.v[0] * (t[0] - t0)
        z = g.p[keep] - anchor + np.asarray(p0, np.float64)
        S = np.diag([cfg.gps_pos_sigma**2, cfg.gps_pos_sigma**2, cfg.gps_alt_sigma**2])
        parts.append(Measurements.make(Kind.GPS_POSITION, t[keep], z,
                                       np.tile(S, (keep.sum(), 1, 1)), "gps position"))
    return Measurements.concat(parts)
