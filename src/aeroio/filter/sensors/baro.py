"""Barometric height: h = p_z + b_h, with b_h the barometer's bias (the 16th error state), a
random walk of density ``baro_bias_rw`` (weather and temperature move the pressure datum).

Heights are taken about the filter's start: z = h_baro − h_baro(t₀) + p̂₀_z (the log's datum,
sea level or take-off, does not matter), decimated to ``baro_rate`` Hz by averaging each
interval's samples (the σ ``baro_sigma`` is that of one fused value)."""

from __future__ import annotations

import numpy as np
from numba import njit

from aeroio.filter.config import FilterConfig
from aeroio.filter.kinds import Kind
from aeroio.filter.measurements import Measurements
from aeroio.geometry import TIME_TOL
from aeroio.log.types import FlightLog


@njit(cache=True, nogil=True)
def observe(R, v, p, bg, bh, z, aux, H, r):
    """h = p_z + b_h (m); H = e_pz + e_bh."""
    H[0, 8] = 1.0
    H[0, 15] = 1.0
    r[0] = z[0] - p[2] - bh[0]


def binned(t: np.ndarray, x: np.ndarray, rate: float, t0: float
           ) -> tuple[np.ndarray, np.ndarray]:
    """Mean of the samples ``x`` (N, …) at ``t`` (N,) s ≥ ``t0`` in consecutive intervals of
    1/``rate`` s from ``t0``, stamped at each interval's mean time: (K,), (K, …)."""
    keep = t >= t0 - TIME_TOL
    t, x = t[keep], x[keep]
    if t.size == 0:
        return t, x
    b = np.floor((t - t0) * rate + TIME_TOL).astype(np.int64)
    starts = np.flatnonzero(np.r_[True, np.diff(b) > 0])
    n = np.diff(np.r_[starts, t.size])
    tm = np.add.reduceat(t, starts) / n
    xm = np.add.reduceat(x, starts, axis=0) / n.reshape(-1, *([1] * (x.ndim - 1)))
    return tm, xm


def measurements(log: FlightLog, cfg: FilterConfig, t0: float, p0: np.ndarray) -> Measurements:
    """Height updates from the log's barometer from the filter's start ``t0`` s at position
    ``p0`` (3,) m world."""
    b = log.baro
    if b is None or b.t[-1] < t0:
        return Measurements.concat([])
    datum = float(np.interp(t0, b.t, b.height))
    t, h = binned(b.t, b.height, cfg.baro_rate, t0)
    z = h - datum + float(p0[2])
    return Measurements.make(Kind.HEIGHT, t, z, np.full(t.size, cfg.baro_sigma**2), "baro")
