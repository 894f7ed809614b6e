"""Model-based baseline: IMU preintegration on SO(3) (Forster et al. 2017, eqs. 33-35) chained
from the same initial state, i.e. dead reckoning with the initial bias estimate (nothing else
observes the biases here)."""

from __future__ import annotations

import numpy as np
from numba import njit
from scipy.spatial.transform import Rotation

from aeroio.filter.state import InitialState
from aeroio.geometry import GRAVITY, TIME_TOL, exp_so3, median_rate
from aeroio.log.types import FlightLog


@njit(cache=True)
def _preintegrate_chain(t, acc, gyr, R0, v0, p0, ba, bg, i0, segment):
    n = t.size
    Rs = np.empty((n, 3, 3))
    vs = np.empty((n, 3))
    ps = np.empty((n, 3))
    R, v, p = R0.copy(), v0.copy(), p0.copy()
    Rs[i0], vs[i0], ps[i0] = R, v, p
    i = i0
    while i < n - 1:
        # preintegrated ΔR, Δv, Δp over up to `segment` samples (eq. 33)
        dR = np.eye(3)
        dv = np.zeros(3)
        dp = np.zeros(3)
        T = 0.0
        j = i
        while j < n - 1 and j - i < segment:
            dt = t[j + 1] - t[j]
            a = acc[j] - ba
            dp += dv * dt + 0.5 * (dR @ a) * dt * dt
            dv += (dR @ a) * dt
            dR = dR @ exp_so3((gyr[j] - bg) * dt)
            T += dt
            j += 1
            # states inside the segment, composed from the segment start (eq. 35)
            Rs[j] = R @ dR
            vs[j] = v + GRAVITY * T + R @ dv
            ps[j] = p + v * T + 0.5 * GRAVITY * T * T + R @ dp
        R, v, p = Rs[j].copy(), vs[j].copy(), ps[j].copy()
        i = j
    return Rs, vs, ps


def preintegration(log: FlightLog, init: InitialState, segment_s: float = 1.0
                   ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Dead-reckoned (t, q (x,y,z,w), v world, p world) at every IMU sample from ``init``."""
    t = log.imu.t
    i0 = int(np.searchsorted(t, init.t - TIME_TOL))
    rate = median_rate(t)
    ba, bg = init.biases()
    seg = max(1, round(segment_s * rate))
    Rs, vs, ps = _preintegrate_chain(t, log.imu.acc, log.imu.gyr,
                                     Rotation.from_quat(init.q).as_matrix(),
                                     np.asarray(init.v, float), np.asarray(init.p, float),
                                     ba, bg,
                                     i0, seg)
    sl = slice(i0, None)
    return t[sl], Rotation.from_matrix(Rs[sl]).as_quat(), vs[sl], ps[sl]
