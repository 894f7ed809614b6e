"""IMU calibration against ground truth: the constant accelerometer and gyroscope biases of a
platform, fitted on flights with motion capture (its training flights), used as the filter's
bias prior. Heading is unobservable from body-velocity updates, so the gyroscope's z bias is
otherwise integrated into heading drift for the whole flight."""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from aeroio.data.sequence import from_log
from aeroio.errors import AeroioError
from aeroio.geometry import GRAVITY
from aeroio.log.types import FlightLog


def bias_residuals(log: FlightLog, rate: float = 100.0) -> tuple[np.ndarray, np.ndarray]:
    """Per-interval residuals of the IMU against ground truth on the ``rate`` Hz grid:
    accelerometer ã − Rᵀ(v̇ − g) (m/s², body) and gyroscope ω̃ − Log(R_kᵀ R_{k+1})/Δt (rad/s,
    body), each (N−1, 3), at interval midpoints (IMU averaged over the interval)."""
    s = from_log(log, rate)
    if len(s) < 3:
        raise AeroioError(f"{log.origin}: too short to fit IMU biases")
    dt = np.diff(s.t)[:, None]
    R = Rotation.from_quat(s.q)
    w_gt = (R[:-1].inv() * R[1:]).as_rotvec() / dt
    w_imu = 0.5 * (s.gyr[1:] + s.gyr[:-1])
    a_w = np.diff(s.v_w, axis=0) / dt - GRAVITY  # specific force in the world frame
    R_mid = R[:-1] * Rotation.from_rotvec(0.5 * (R[:-1].inv() * R[1:]).as_rotvec())
    a_imu = 0.5 * (s.acc[1:] + s.acc[:-1])
    return a_imu - R_mid.inv().apply(a_w), w_imu - w_gt


def fit_biases(logs: list[FlightLog], rate: float = 100.0) -> dict:
    """Constant biases over ``logs``: the median residual of each log (robust to spikes of the
    differentiated ground truth), averaged over logs; and their spread between logs.
    Returns ``acc_bias`` (3,) m/s², ``gyr_bias`` (3,) rad/s, ``acc_spread``, ``gyr_spread``
    (3,) (std between logs; zeros for one log) and ``per_log`` biases."""
    if not logs:
        raise AeroioError("no flights with ground truth to fit IMU biases on")
    per_a, per_g = [], []
    for log in logs:
        ra, rg = bias_residuals(log, rate)
        per_a.append(np.median(ra, axis=0))
        per_g.append(np.median(rg, axis=0))
    ba, bg = np.array(per_a), np.array(per_g)
    return {"acc_bias": ba.mean(axis=0), "gyr_bias": bg.mean(axis=0),
            "acc_spread": ba.std(axis=0), "gyr_spread": bg.std(axis=0),
            "per_log": {"acc": ba.tolist(), "gyr": bg.tolist()}}


def platform_prior(fit: dict) -> tuple[np.ndarray, np.ndarray]:
    """(b_a, b_g) usable as a prior for *other* flights of the platform: per axis the mean bias
    where the flights agree on it (spread between flights below half its magnitude), zero where
    they do not — a bias that changes from flight to flight (turn-on bias) is not the
    platform's."""
    def consistent(mean, spread):
        return np.where(spread < 0.5 * np.abs(mean), mean, 0.0)

    return (consistent(fit["acc_bias"], fit["acc_spread"]),
            consistent(fit["gyr_bias"], fit["gyr_spread"]))
