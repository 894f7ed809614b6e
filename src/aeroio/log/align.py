"""The reference's body frame turned onto the IMU's.

Motion capture measures the attitude of a rigid body its user defined from markers; aeroio's
body frame is the IMU's (the filter integrates the gyroscope, the network's targets are body
velocities). A rigid body defined a few degrees off the IMU puts that error on every reference
attitude: the filter starts tilted against its accelerometer (6° leaks 1 m/s² of gravity into
the horizontal) and every training target is rotated by it. Indiflight's flights of March 2024
are 6° off; those of February 0.5°.

The rotation ``C`` (IMU body → reference body) is the hand-eye rotation between the two angular
rates, both low-passed at :data:`CUTOFF_HZ` (the reference's attitude may be relayed at 16 Hz):

    ω_ref(t) = C (ω_imu(t − τ) − b_g)                                                    (1)

with the reference's body rate ω_ref = Log(R_kᵀ R_k+1) / Δt, an unknown gyro bias b_g and a time
offset τ scanned over ±:data:`MAX_LAG` s. With the bias free, (1) is the orthogonal Procrustes
(Kabsch) problem on the mean-removed rates. The aligned reference attitude is

    R_world←imu = R_world←ref · C                                                          (2)

Positions and velocities (world frame) are unchanged."""

from __future__ import annotations

import dataclasses
import warnings
from dataclasses import dataclass

import numpy as np

from aeroio.geometry import interp_vectors, slerp_quaternions
from aeroio.log.resample import lowpass

CUTOFF_HZ = 2.0
"""Hz: low-pass of both rates (a quarter of relayed motion capture's ~8 Hz Nyquist)."""
RATE_HZ = 100.0
"""Hz: grid the rates are compared on."""
MAX_RATE = 8.0
"""rad/s: samples turning faster are left out (tumbling throws; gyro saturation, and any lag
left over is worst there)."""
MAX_LAG = 0.05
"""s: time offsets τ of (1) scanned, in steps of :data:`LAG_STEP`."""
LAG_STEP = 0.005
"""s: step of the τ scan."""
MIN_DEG = 2.0
"""°: rotations smaller than this are left as they are (one rigid body's estimates spread by
0.3–0.9° over the flights of one session: below this the correction is noise)."""
MIN_SIGMAS = 5.0
"""A rotation is applied only when it is this many standard errors from zero."""
MIN_SPAN = 3.0
"""s: a reference shorter than this (after the rate limit) is not aligned."""


@dataclass(frozen=True)
class Alignment:
    """The rotation of (1) and how well it is known."""

    rotvec: np.ndarray
    """(3,) rad: C, IMU body → reference body, as a rotation vector."""
    lag: float
    """s: τ of (1), the reference's rate lagging the gyroscope's."""
    sigma_deg: float
    """°: standard error of the rotation angle (samples correlated over 1/(2·cutoff))."""
    residual: float
    """rad/s: RMS of (1)'s residual per axis."""

    @property
    def angle_deg(self) -> float:
        """°: the size of C."""
        return float(np.degrees(np.linalg.norm(self.rotvec)))

    @property
    def significant(self) -> bool:
        """Whether C is large enough and well enough known to apply."""
        return self.angle_deg >= MIN_DEG and self.angle_deg >= MIN_SIGMAS * self.sigma_deg


def estimate(t_imu: np.ndarray, gyr: np.ndarray, t_ref: np.ndarray, q_ref: np.ndarray
             ) -> Alignment | None:
    """The rotation ``C`` of (1) between a gyroscope (``t_imu`` (N,) s, ``gyr`` (N, 3) rad/s, IMU
    body) and a reference attitude (``t_ref`` (K,) s, ``q_ref`` (K, 4) x,y,z,w body→world), or
    None when they overlap too briefly or turn too little for it."""
    from scipy.spatial.transform import Rotation

    a, b = max(t_imu[0], t_ref[0]) + 0.5, min(t_imu[-1], t_ref[-1]) - 0.5
    if b - a < MIN_SPAN:
        return None
    dt = 1.0 / RATE_HZ
    t = np.arange(a, b, dt)
    r = Rotation.from_quat(slerp_quaternions(t, t_ref, q_ref))
    w_ref = lowpass((r[:-1].inv() * r[1:]).as_rotvec() / dt, RATE_HZ, CUTOFF_HZ)
    tm = t[:-1] + dt / 2  # the increments' midpoints
    best: tuple | None = None
    for lag in np.arange(-MAX_LAG, MAX_LAG + LAG_STEP / 2, LAG_STEP):
        w = lowpass(interp_vectors(tm - lag, t_imu, gyr), RATE_HZ, CUTOFF_HZ)
        keep = np.linalg.norm(w, axis=1) < MAX_RATE
        if keep.sum() * dt < MIN_SPAN:
            return None
        x, y = w[keep] - w[keep].mean(0), w_ref[keep] - w_ref[keep].mean(0)
        with warnings.catch_warnings():  # an ill-posed case is caught below, by its information
            warnings.simplefilter("ignore", UserWarning)
            rot, _ = Rotation.align_vectors(y, x)
        cost = float(np.sum((y - rot.apply(x)) ** 2))
        if best is None or cost < best[0]:
            best = (cost, float(lag), rot, x)
    if best is None:
        return None
    cost, lag, rot, x = best
    n = x.shape[0]
    sigma2 = cost / (3 * n)
    # Gauss-Newton information of (1) in the rotation: Σ [Cx]×ᵀ [Cx]× = Σ (|x|² I − x xᵀ),
    # over n / (RATE_HZ / (2 CUTOFF_HZ)) independent samples (the low-pass correlates the rest)
    info = (np.sum(x * x) * np.eye(3) - x.T @ x) * (2.0 * CUTOFF_HZ / RATE_HZ)
    try:
        cov = sigma2 * np.linalg.inv(info)
    except np.linalg.LinAlgError:
        return None
    if not np.all(np.isfinite(cov)) or np.linalg.eigvalsh(info).min() <= 0:
        return None
    rv = rot.as_rotvec()
    axis = rv / max(np.linalg.norm(rv), 1e-12)
    sigma = float(np.degrees(np.sqrt(max(axis @ cov @ axis, 0.0))))
    return Alignment(rotvec=rv, lag=lag, sigma_deg=sigma, residual=float(np.sqrt(sigma2)))


def align_reference(log):
    """``log`` with its reference attitude turned onto the IMU's frame by (2) when the rotation
    of (1) is :attr:`Alignment.significant` (said in its repairs), else ``log`` itself. Only a
    reference attitude that is truth (motion capture) is aligned: a flight controller's estimate
    is the IMU's own frame already."""
    from scipy.spatial.transform import Rotation

    from aeroio.log.types import reference_kind

    if log.gt is None or reference_kind(log.source) != "mocap":
        return log
    found = estimate(log.imu.t, log.imu.gyr, log.gt.t, log.gt.q)
    if found is None or not found.significant:
        return log
    q = (Rotation.from_quat(log.gt.q) * Rotation.from_rotvec(found.rotvec)).as_quat()
    roll, pitch, yaw = np.degrees(found.rotvec)
    said = (f"gt: reference attitude turned {found.angle_deg:.1f}° (± {found.sigma_deg:.1f}°) "
            f"onto the IMU's frame (rotation vector {roll:+.1f}, {pitch:+.1f}, {yaw:+.1f}° "
            "from the gyroscope against the reference's rate: its rigid body is defined off "
            "the IMU)")
    return log.replace(gt=dataclasses.replace(log.gt, q=q), repairs=(*log.repairs, said))
