"""The compiled core of the error-state EKF (paper Sec. III-D), one convention throughout:

* nominal state R (body→world), v, p (world), b_a, b_g;
* error state δx = [δθ, δv, δp, δb_a, δb_g] (15,), with a **left (world-frame)** attitude error
  R = Exp(δθ) R̂ (the paper's δθ = Log(R R̂⁻¹)).

Propagation with IMU sample (ã, ω̃) over dt, â = ã − b̂_a, φ = (ω̃ − b̂_g) dt (paper eq. 4):
    R ← R Exp(φ);  v ← v + (g + R â) dt;  p ← p + v dt + ½ (g + R â) dt²
Error transition A (eq. 5), non-identity blocks:
    A_θ,bg = −R J_l(φ) dt;  A_v,θ = −[R â]× dt;  A_v,ba = −R dt
    A_p,θ = −½ [R â]× dt²;  A_p,v = I dt;  A_p,ba = −½ R dt²
Noise n = [n_a, n_g, w_a, w_g] with W = diag(σ_a²/dt, σ_g²/dt, σ_wa² dt, σ_wg² dt) for white-noise
densities σ_a (m/s²/√Hz), σ_g (rad/s/√Hz) and bias random walks σ_wa (m/s³/√Hz), σ_wg
(rad/s²/√Hz); B_θ,g = −R J_l dt, B_v,a = −R dt, B_p,a = −½ R dt², B_ba = B_bg = I (eq. 6).

Body-velocity update (eqs. 7-9): h(x) = Rᵀ v, H = [Rᵀ[v]×, Rᵀ, 0, 0, 0]; Joseph-form covariance
update, symmetrised; χ² gate on the normalised innovation squared; error reset with
G_θθ = I + ½[δθ]× for the left attitude error.

Gate recovery (:func:`gated_update`): a filter whose state has drifted rejects every update that
would bring it back. After ``recover_after`` consecutive rejections the velocity covariance is
inflated by the innovation seen in the world frame, P_vv ← P_vv + R (r rᵀ + Σ) Rᵀ, which makes
the innovation consistent again, and the update is applied (status 2, "recovered").
"""

from __future__ import annotations

from enum import IntEnum

import numpy as np
from numba import njit

from aeroio.geometry import GRAVITY, exp_so3, left_jacobian, skew


@njit(cache=True, nogil=True)
def propagate(R, v, p, ba, bg, P, acc, gyr, dt, noise):
    """One IMU step in place. noise = (σ_a, σ_g, σ_wa, σ_wg) continuous-time densities."""
    a_hat = acc - ba
    phi = (gyr - bg) * dt
    Ra = R @ a_hat
    acc_w = Ra + GRAVITY
    Jl = left_jacobian(phi)
    RJ = R @ Jl
    # A (15×15) and B·W·Bᵀ, written blockwise
    A = np.eye(15)
    A[0:3, 12:15] = -RJ * dt
    S = skew(Ra)
    A[3:6, 0:3] = -S * dt
    A[3:6, 9:12] = -R * dt
    A[6:9, 0:3] = -0.5 * S * dt * dt
    A[6:9, 3:6] = np.eye(3) * dt
    A[6:9, 9:12] = -0.5 * R * dt * dt
    Q = np.zeros((15, 15))
    qa = noise[0] ** 2 / dt
    qg = noise[1] ** 2 / dt
    Q[0:3, 0:3] = qg * (RJ @ RJ.T) * dt * dt
    Q[3:6, 3:6] = qa * np.eye(3) * dt * dt  # R Rᵀ = I
    Q[3:6, 6:9] = qa * np.eye(3) * 0.5 * dt**3
    Q[6:9, 3:6] = Q[3:6, 6:9]
    Q[6:9, 6:9] = qa * np.eye(3) * 0.25 * dt**4
    Q[9:12, 9:12] = noise[2] ** 2 * dt * np.eye(3)
    Q[12:15, 12:15] = noise[3] ** 2 * dt * np.eye(3)
    Pn = A @ P @ A.T + Q
    P[:, :] = 0.5 * (Pn + Pn.T)
    p += v * dt + 0.5 * acc_w * dt * dt
    v += acc_w * dt
    R[:, :] = R @ exp_so3(phi)
    # keep R orthonormal (SVD projection is cheap at 3×3)
    U, _, Vt = np.linalg.svd(R)
    R[:, :] = U @ Vt


@njit(cache=True, nogil=True)
def velocity_update(R, v, p, ba, bg, P, z, Sigma, gate, mask):
    """Body-velocity update in place. ``mask`` (15,) of 1/0 selects the error-state components
    the update may correct; the others are Schmidt "consider" states (their gain rows are
    zeroed and the Joseph form keeps the covariance right for that gain). Returns (accepted,
    NIS, innovation (3,))."""
    H = np.zeros((3, 15))
    RT = R.T.copy()
    H[:, 0:3] = RT @ skew(v)
    H[:, 3:6] = RT
    r = z - RT @ v
    S = H @ P @ H.T + Sigma
    Sinv = np.linalg.inv(S)
    nis = r @ Sinv @ r
    if gate > 0 and nis > gate:
        return False, nis, r
    K = (P @ H.T @ Sinv) * mask.reshape(15, 1)
    dx = K @ r
    IKH = np.eye(15) - K @ H
    Pn = IKH @ P @ IKH.T + K @ Sigma @ K.T
    G = np.eye(15)
    G[0:3, 0:3] += 0.5 * skew(dx[0:3])
    Pn = G @ Pn @ G.T
    P[:, :] = 0.5 * (Pn + Pn.T)
    R[:, :] = exp_so3(dx[0:3]) @ R
    v += dx[3:6]
    p += dx[6:9]
    ba += dx[9:12]
    bg += dx[12:15]
    return True, nis, r


class UpdateStatus(IntEnum):
    """What became of a measurement (stored as a float in the update records)."""

    OUTSIDE = -1
    """Outside the filter's run (before its start)."""
    GATED = 0
    """Rejected by the χ² gate."""
    ACCEPTED = 1
    RECOVERED = 2
    """Applied by gate recovery after consecutive rejections."""


STATUS_OUTSIDE, STATUS_GATED, STATUS_ACCEPTED, STATUS_RECOVERED = (float(s) for s in UpdateStatus)
"""The codes as the compiled loops write them."""


@njit(cache=True, nogil=True)
def gated_update(R, v, p, ba, bg, P, z, Sigma, gate, mask, n_rejected, recover_after):
    """Velocity update with the χ² gate and gate recovery (module docstring), in place.
    ``n_rejected``: consecutive rejections before this one. Returns (status, NIS, innovation,
    consecutive rejections after this one)."""
    ok, nis, r = velocity_update(R, v, p, ba, bg, P, z, Sigma, gate, mask)
    if ok:
        return STATUS_ACCEPTED, nis, r, 0
    if recover_after <= 0 or n_rejected + 1 < recover_after:
        return STATUS_GATED, nis, r, n_rejected + 1
    rw = R @ r
    P[3:6, 3:6] += np.outer(rw, rw) + R @ Sigma @ R.T
    velocity_update(R, v, p, ba, bg, P, z, Sigma, 0.0, mask)
    return STATUS_RECOVERED, nis, r, 0


@njit(cache=True, nogil=True)
def _record(k, t, R, v, p, ba, bg, P, T, X, Pd, Pf):
    T[k] = t
    for a in range(3):
        for b in range(3):
            X[k, 3 * a + b] = R[a, b]
    X[k, 9:12] = v
    X[k, 12:15] = p
    X[k, 15:18] = ba
    X[k, 18:21] = bg
    for a in range(15):
        Pd[k, a] = P[a, a]
    if Pf.shape[0] > 0:
        Pf[k] = P


@njit(cache=True, nogil=True)
def run_events(R, v, p, ba, bg, P, t_imu, acc, gyr, t_meas, z, Sig, noise, gate, mask, i0,
               out_every, full_cov, recover_after, tol, n_rejected):
    """Filter from IMU sample ``i0`` (the state is at t_imu[i0]) to the last sample — the one
    loop that applies measurements, for a whole flight offline and for the streaming filter's
    roll-back-and-replay (:mod:`aeroio.realtime.rollback`).

    Each measurement is applied exactly at its timestamp: at an IMU timestamp before that
    sample's propagation, between two samples by splitting the interval there (the IMU sample is
    held over its interval). States are recorded (posterior) at every ``out_every``-th IMU
    timestamp. Times closer than ``tol`` s count as equal. Returns T (K,), X (K, 21) = R
    row-major, v, p, b_a, b_g, P diagonal (K, 15) and per-measurement records (M, 6) = status
    (``STATUS_*``), NIS, innovation (3), time; the full covariance (K, 15, 15) when
    ``full_cov``; and the consecutive gate rejections at the end (``n_rejected``: before the
    start, for gate recovery)."""
    n = t_imu.size
    m = t_meas.size
    T = np.empty(n // out_every + 2)
    X = np.empty((T.size, 21))
    Pd = np.empty((T.size, 15))
    Pf = np.empty((T.size if full_cov else 0, 15, 15))
    upd = np.full((m, 6), np.nan)
    upd[:, 0] = STATUS_OUTSIDE
    upd[:, 5] = t_meas
    j = 0
    n_rej = n_rejected
    while j < m and t_meas[j] < t_imu[i0] - tol:
        j += 1
    k = 0
    for i in range(i0, n):
        t = t_imu[i]
        t_end = t_imu[i + 1] if i + 1 < n else t
        while True:
            while j < m and t_meas[j] <= t + tol:
                status, nis, r, n_rej = gated_update(R, v, p, ba, bg, P, z[j], Sig[j], gate,
                                                     mask, n_rej, recover_after)
                upd[j, 0] = status
                upd[j, 1] = nis
                upd[j, 2:5] = r
                j += 1
            if t == t_imu[i] and (i - i0) % out_every == 0:
                _record(k, t, R, v, p, ba, bg, P, T, X, Pd, Pf)
                k += 1
            if t >= t_end:
                break
            stop = t_end
            if j < m and t_meas[j] < t_end - tol:
                stop = t_meas[j]
            propagate(R, v, p, ba, bg, P, acc[i], gyr[i], stop - t, noise)
            t = stop if stop < t_end else t_end
    return T[:k], X[:k], Pd[:k], upd, Pf[:k] if full_cov else Pf, n_rej
