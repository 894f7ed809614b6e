"""Resampling a :class:`FlightLog` onto one uniform time grid: linear interpolation for vectors
(or, for the IMU, the mean over each grid interval: :class:`ImuResampling`), slerp for attitude,
the grid clipped to the span where all streams exist; and the zero-phase low-pass applied to
signals on such a grid."""

from __future__ import annotations

import dataclasses
from enum import StrEnum

import numpy as np

from aeroio.errors import LogError
from aeroio.geometry import TIME_TOL, interp_vectors, interval_means, slerp_quaternions
from aeroio.log.types import FlightLog, GroundTruth, Imu, Rotors


class ImuResampling(StrEnum):
    """How an IMU logged faster than the grid reaches it."""

    sample = "sample"
    """The IMU interpolated at each grid point. Rotor vibration above the grid's Nyquist rate
    aliases into the band: Indiflight's 504 Hz ``accUnfiltered`` on a 100 Hz grid carries
    1.4–2.2 m/s² RMS of it below 5 Hz, where rotor drag puts 0.3–0.5 m/s² per m/s."""
    mean = "mean"
    """The mean over each grid interval (τ − 1/rate, τ] of the IMU's piecewise-linear signal
    (:func:`aeroio.geometry.interval_means`): a box filter whose nulls at multiples of the grid
    rate keep vibration from aliasing to near zero (0.06–0.19 m/s² left on Indiflight). It delays
    the signal by half an interval, which a network trained on it learns."""


def imu_on_grid(t_new: np.ndarray, t: np.ndarray, x: np.ndarray, rate: float,
                how: ImuResampling) -> np.ndarray:
    """IMU samples ``x`` (N, 3) at times ``t`` on the grid ``t_new`` (M,) s of ``rate`` Hz, as
    ``how`` says → (M, 3)."""
    if how == ImuResampling.mean:
        return interval_means(np.asarray(t_new, np.float64), 1.0 / rate, t, x)
    return interp_vectors(t_new, t, x)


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


def advance_rotors(log: FlightLog, delay: float) -> FlightLog:
    """``log`` with its rotor telemetry stamped ``delay`` s earlier (telemetry that the log
    stamps that much later than the IMU it goes with; a network's
    :attr:`~aeroio.models.config.ModelConfig.rotor_delay`)."""
    if not delay or log.rotors is None:
        return log
    return log.replace(rotors=dataclasses.replace(log.rotors, t=log.rotors.t - delay))


def resample(log: FlightLog, rate: float = 100.0,
             imu: ImuResampling = ImuResampling.sample, rotor_delay: float = 0.0) -> FlightLog:
    """``log`` on a uniform grid at ``rate`` Hz over the span every stream covers, the IMU as
    ``imu`` says, the rotor telemetry ``rotor_delay`` s earlier than stamped
    (:func:`advance_rotors`; before the span is found).

    All streams of the result share one timestamp array (s). Rotor speeds are interpolated
    linearly, which also bridges short telemetry gaps (recorded by the reader)."""
    if rate <= 0:
        raise LogError(f"resampling rate must be positive, got {rate}", file=log.origin)
    log = advance_rotors(log, rotor_delay)
    if log.duration <= 0:
        raise LogError("streams do not overlap in time", file=log.origin)
    t = uniform_grid(log.t0, log.t1, rate)
    if t.size < 2:
        raise LogError(f"common span of {log.duration:.3f} s is too short for {rate} Hz",
                       file=log.origin)
    on_grid = Imu(t, imu_on_grid(t, log.imu.t, log.imu.acc, rate, imu),
                  imu_on_grid(t, log.imu.t, log.imu.gyr, rate, imu))
    rotors = None
    if log.rotors is not None:
        rotors = Rotors(t, interp_vectors(t, log.rotors.t, log.rotors.speed),
                        log.rotors.collective, log.rotors.command)
    gt = None
    if log.gt is not None:
        g = log.gt
        gt = GroundTruth(t, interp_vectors(t, g.t, g.p), slerp_quaternions(t, g.t, g.q),
                         interp_vectors(t, g.t, g.v))
    return log.replace(imu=on_grid, rotors=rotors, gt=gt)
