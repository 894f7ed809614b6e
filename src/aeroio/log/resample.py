"""Resampling a :class:`FlightLog` onto one uniform time grid: linear interpolation for vectors,
slerp for attitude, the grid clipped to the span where all streams exist; and the zero-phase
low-pass applied to signals on such a grid."""

from __future__ import annotations

import numpy as np

from aeroio.errors import LogError
from aeroio.geometry import TIME_TOL, interp_vectors, slerp_quaternions
from aeroio.log.types import FlightLog, GroundTruth, Imu, Rotors


def uniform_grid(t0: float, t1: float, rate: float) -> np.ndarray:
    """Grid ``t0 + k / rate`` for all k with the value ≤ ``t1`` (s); the last point is clipped to
    ``t1`` when rounding puts it a hair beyond (interpolation must not extrapolate)."""
    n = int(np.floor((t1 - t0 + TIME_TOL) * rate)) + 1
    return np.minimum(t0 + np.arange(n) / rate, t1)


def lowpass(x: np.ndarray, rate: float, cutoff: float) -> np.ndarray:
    """``x`` (N, ...) sampled uniformly at ``rate`` Hz, low-passed along axis 0 at ``cutoff`` Hz
    by a 2nd-order Butterworth filter run forwards and backwards (zero phase: nothing delayed)."""
    from scipy.signal import butter, sosfiltfilt

    return sosfiltfilt(butter(2, cutoff, fs=rate, output="sos"), x, axis=0)


def resample(log: FlightLog, rate: float = 100.0) -> FlightLog:
    """``log`` on a uniform grid at ``rate`` Hz over the span every stream covers.

    All streams of the result share one timestamp array (s). Rotor speeds are interpolated
    linearly, which also bridges short telemetry gaps (recorded by the reader)."""
    if rate <= 0:
        raise LogError(f"resampling rate must be positive, got {rate}", file=log.origin)
    if log.duration <= 0:
        raise LogError("streams do not overlap in time", file=log.origin)
    t = uniform_grid(log.t0, log.t1, rate)
    if t.size < 2:
        raise LogError(f"common span of {log.duration:.3f} s is too short for {rate} Hz",
                       file=log.origin)
    imu = Imu(t, interp_vectors(t, log.imu.t, log.imu.acc),
              interp_vectors(t, log.imu.t, log.imu.gyr))
    rotors = None
    if log.rotors is not None:
        rotors = Rotors(t, interp_vectors(t, log.rotors.t, log.rotors.speed),
                        log.rotors.collective, log.rotors.command)
    gt = None
    if log.gt is not None:
        g = log.gt
        gt = GroundTruth(t, interp_vectors(t, g.t, g.p), slerp_quaternions(t, g.t, g.q),
                         interp_vectors(t, g.t, g.v))
    return log.replace(imu=imu, rotors=rotors, gt=gt)
