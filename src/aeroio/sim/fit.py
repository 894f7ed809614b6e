"""Least-squares identification of equation (2) (see :mod:`aeroio.sim.aero`) from a real log with
rotor speeds and ground truth. Coefficients are constrained non-negative (drag opposes motion,
thrust is positive); a constant per-axis offset absorbs the accelerometer bias."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import lsq_linear
from scipy.signal import butter, sosfiltfilt
from scipy.spatial.transform import Rotation

from aeroio.log.resample import resample
from aeroio.log.types import FlightLog
from aeroio.sim.aero import AeroCoeffs, regressors


@dataclass(frozen=True)
class AeroFit:
    """Result of :func:`fit_aero`."""

    coeffs: AeroCoeffs
    bias: np.ndarray
    """(3,) m/s², fitted constant offset per axis (accelerometer bias)."""
    r2: np.ndarray
    """(3,) coefficient of determination per body axis."""
    rmse: np.ndarray
    """(3,) m/s², residual RMS per body axis."""
    samples: int
    at_bound: np.ndarray
    """(3, 3) bool per axis (x, y, z) and term (rotor, linear, quadratic): held at its lower
    bound 0 by the fit (the data do not support it)."""


AXIS_TERMS = ([0, 2, 3], [1, 4, 5], [8, 6, 7])
"""Indices into :meth:`AeroCoeffs.as_array` of each body axis' terms: (λ_x, k₁, k₂),
(λ_y, k₃, k₄), (α, k₅, k₆)."""


def fit_aero(logs: FlightLog | list[FlightLog], rate: float = 100.0, cutoff: float = 5.0
             ) -> AeroFit:
    """Fit λ_x, λ_y, k₁…k₆, α of equation (2) to one or more logs.

    Each log is resampled at ``rate`` Hz; the accelerometer is low-passed at ``cutoff`` Hz (the
    ground truth is smooth, the IMU carries vibration)."""
    logs = [logs] if isinstance(logs, FlightLog) else list(logs)
    rows_a, rows_v, rows_w = [], [], []
    for log in logs:
        log.require_gt("fit-aero")
        log.require_rotors("fit-aero")
        u = resample(log, rate)
        gt, rotors = u.require_gt(), u.require_rotors()
        sos = butter(2, cutoff, fs=rate, output="sos")
        rows_a.append(sosfiltfilt(sos, u.imu.acc, axis=0))
        rows_v.append(Rotation.from_quat(gt.q).inv().apply(gt.v))
        rows_w.append(np.mean(rotors.speed**2, axis=1))
    acc, v, w2 = np.concatenate(rows_a), np.concatenate(rows_v), np.concatenate(rows_w)
    reg = regressors(v, w2)
    one = np.ones((w2.size, 1))
    params, bias, r2, rmse, bound = [], [], [], [], []
    for j, cols in enumerate(AXIS_TERMS):  # each axis: its three terms and a constant offset
        A = np.hstack([reg[:, j, cols], one])
        scale = np.abs(A).max(axis=0) + 1e-12  # conditioning: ω² columns are ~1e6
        res = lsq_linear(A / scale, acc[:, j], bounds=([0, 0, 0, -np.inf], [np.inf] * 4))
        x = res.x / scale
        pred = A @ x
        ss_res = np.sum((acc[:, j] - pred) ** 2)
        ss_tot = np.sum((acc[:, j] - acc[:, j].mean()) ** 2)
        params.append(x[:3])
        bound.append(res.active_mask[:3] == -1)
        bias.append(x[3])
        r2.append(1 - ss_res / ss_tot)
        rmse.append(np.sqrt(ss_res / acc.shape[0]))
    (lx, k1, k2), (ly, k3, k4), (alpha, k5, k6) = params
    return AeroFit(AeroCoeffs(lx, ly, k1, k2, k3, k4, k5, k6, alpha), np.array(bias),
                   np.array(r2), np.array(rmse), int(acc.shape[0]), np.array(bound))
