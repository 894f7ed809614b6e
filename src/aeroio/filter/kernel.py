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

from aeroio.geometry import GRAVITY, exp_and_left_jacobian, exp_so3, mm3, mv3, skew


@njit(cache=True, nogil=True, inline="always")
def _rows(M, P, F, r, c):
    """M[r:r+3, :] += F P[c:c+3, :] (F 3×3): one off-diagonal block of A applied to rows."""
    for i in range(3):
        for k in range(3):
            f = F[i, k]
            for j in range(15):
                M[r + i, j] += f * P[c + k, j]


@njit(cache=True, nogil=True, inline="always")
def _cols(Pn, M, F, r, c):
    """Pn[:, r:r+3] += M[:, c:c+3] Fᵀ: the same block applied to columns."""
    for i in range(15):
        for j in range(3):
            Pn[i, r + j] += M[i, c] * F[j, 0] + M[i, c + 1] * F[j, 1] + M[i, c + 2] * F[j, 2]


@njit(cache=True, nogil=True)
def propagate(R, v, p, ba, bg, P, acc, gyr, dt, noise):
    """One IMU step in place. noise = (σ_a, σ_g, σ_wa, σ_wg) continuous-time densities.

    P ← A P Aᵀ + B W Bᵀ with A = I + N applied block by block (N has six non-zero 3×3 blocks,
    eq. 5): M = A P touches rows of θ, v, p only, M Aᵀ their columns — a quarter of the work of
    dense products, and 3×3 products written out (this step runs at the IMU rate, and again
    for every sample the streaming filter replays)."""
    a_hat = acc - ba
    phi = (gyr - bg) * dt
    Ra = mv3(R, a_hat)
    acc_w = Ra + GRAVITY
    Ex, Jl = exp_and_left_jacobian(phi)
    RJ = mm3(R, Jl)
    S = skew(Ra)
    # the blocks of N (eq. 5), each with its (row, column) block offset
    F_tbg, F_vt, F_vba = -RJ * dt, -S * dt, -R * dt
    F_pt, F_pv, F_pba = -0.5 * S * dt * dt, np.eye(3) * dt, -0.5 * R * dt * dt
    M = P.copy()
    _rows(M, P, F_tbg, 0, 12)
    _rows(M, P, F_vt, 3, 0)
    _rows(M, P, F_vba, 3, 9)
    _rows(M, P, F_pt, 6, 0)
    _rows(M, P, F_pv, 6, 3)
    _rows(M, P, F_pba, 6, 9)
    Pn = M.copy()
    _cols(Pn, M, F_tbg, 0, 12)
    _cols(Pn, M, F_vt, 3, 0)
    _cols(Pn, M, F_vba, 3, 9)
    _cols(Pn, M, F_pt, 6, 0)
    _cols(Pn, M, F_pv, 6, 3)
    _cols(Pn, M, F_pba, 6, 9)
    # B W Bᵀ (eq. 6; R Rᵀ = I)
    qa = noise[0] ** 2 / dt
    qg = noise[1] ** 2 / dt
    G = mm3(RJ, RJ.T)
    for i in range(3):
        for j in range(3):
            Pn[i, j] += qg * G[i, j] * dt * dt
        Pn[3 + i, 3 + i] += qa * dt * dt
        Pn[3 + i, 6 + i] += qa * 0.5 * dt**3
        Pn[6 + i, 3 + i] += qa * 0.5 * dt**3
        Pn[6 + i, 6 + i] += qa * 0.25 * dt**4
        Pn[9 + i, 9 + i] += noise[2] ** 2 * dt
        Pn[12 + i, 12 + i] += noise[3] ** 2 * dt
    for i in range(15):
        for j in range(15):
            P[i, j] = 0.5 * (Pn[i, j] + Pn[j, i])
    p += v * dt + 0.5 * acc_w * dt * dt
    v += acc_w * dt
    # R ← R Exp(φ), kept orthonormal by one Newton-Schulz step towards the polar factor,
    # R (3I − RᵀR) / 2 (the drift per step is at rounding level, so one step restores it)
    Rn = mm3(R, Ex)
    R[:, :] = mm3(Rn, 1.5 * np.eye(3) - 0.5 * mm3(Rn.T, Rn))


@njit(cache=True, nogil=True, inline="always")
def _inv3(S):
    """Inverse of a 3×3 matrix by its adjugate (S is a symmetric positive-definite innovation
    covariance here)."""
    a, b, c = S[0, 0], S[0, 1], S[0, 2]
    d, e, f = S[1, 0], S[1, 1], S[1, 2]
    g, h, k = S[2, 0], S[2, 1], S[2, 2]
    A, B, C = e * k - f * h, f * g - d * k, d * h - e * g
    det = a * A + b * B + c * C
    out = np.empty((3, 3))
    out[0, 0], out[1, 0], out[2, 0] = A / det, B / det, C / det
    out[0, 1], out[1, 1], out[2, 1] = (c * h - b * k) / det, (a * k - c * g) / det, \
        (b * g - a * h) / det
    out[0, 2], out[1, 2], out[2, 2] = (b * f - c * e) / det, (c * d - a * f) / det, \
        (a * e - b * d) / det
    return out


@njit(cache=True, nogil=True)
def velocity_update(R, v, p, ba, bg, P, z, Sigma, gate, mask):
    """Body-velocity update in place. ``mask`` (15,) of 1/0 selects the error-state components
    the update may correct; the others are Schmidt "consider" states (their gain rows are
    zeroed and the Joseph form keeps the covariance right for that gain). Returns (accepted,
    NIS, innovation (3,)).

    H = [Rᵀ[v]×, Rᵀ, 0, 0, 0] is used through its two non-zero blocks, and the Joseph form
    (I − KH) P (I − KH)ᵀ + K Σ Kᵀ as rank-3 corrections: with L = P − K (H P),
    P⁺ = L + (K Σ − L Hᵀ) Kᵀ (the same matrix, without 15×15 products)."""
    RT = R.T.copy()
    H1 = mm3(RT, skew(v))  # ∂h/∂δθ; ∂h/∂δv = Rᵀ
    r = z - mv3(RT, v)
    HP = np.empty((3, 15))
    for i in range(3):
        for j in range(15):
            HP[i, j] = (H1[i, 0] * P[0, j] + H1[i, 1] * P[1, j] + H1[i, 2] * P[2, j]
                        + RT[i, 0] * P[3, j] + RT[i, 1] * P[4, j] + RT[i, 2] * P[5, j])
    S = np.empty((3, 3))
    for i in range(3):
        for j in range(3):
            S[i, j] = (HP[i, 0] * H1[j, 0] + HP[i, 1] * H1[j, 1] + HP[i, 2] * H1[j, 2]
                       + HP[i, 3] * RT[j, 0] + HP[i, 4] * RT[j, 1] + HP[i, 5] * RT[j, 2]
                       + Sigma[i, j])
    Sinv = _inv3(S)
    Sr = mv3(Sinv, r)
    nis = r[0] * Sr[0] + r[1] * Sr[1] + r[2] * Sr[2]
    if gate > 0 and nis > gate:
        return False, nis, r
    K = np.empty((15, 3))  # P Hᵀ S⁻¹ (P symmetric: P Hᵀ = (H P)ᵀ), masked rows
    dx = np.empty(15)
    for i in range(15):
        for j in range(3):
            K[i, j] = mask[i] * (HP[0, i] * Sinv[0, j] + HP[1, i] * Sinv[1, j]
                                 + HP[2, i] * Sinv[2, j])
        dx[i] = K[i, 0] * r[0] + K[i, 1] * r[1] + K[i, 2] * r[2]
    L = P.copy()
    for i in range(15):
        for j in range(15):
            L[i, j] -= K[i, 0] * HP[0, j] + K[i, 1] * HP[1, j] + K[i, 2] * HP[2, j]
    C = np.empty((15, 3))  # K Σ − L Hᵀ
    for i in range(15):
        for j in range(3):
            C[i, j] = (K[i, 0] * Sigma[0, j] + K[i, 1] * Sigma[1, j] + K[i, 2] * Sigma[2, j]
                       - (L[i, 0] * H1[j, 0] + L[i, 1] * H1[j, 1] + L[i, 2] * H1[j, 2]
                          + L[i, 3] * RT[j, 0] + L[i, 4] * RT[j, 1] + L[i, 5] * RT[j, 2]))
    Pn = L
    for i in range(15):
        for j in range(15):
            Pn[i, j] += C[i, 0] * K[j, 0] + C[i, 1] * K[j, 1] + C[i, 2] * K[j, 2]
    # error reset G = I + ½[δθ]× on the attitude block: G Pn Gᵀ, rows then columns
    F = 0.5 * skew(dx[0:3])
    M = Pn.copy()
    _rows(M, Pn, F, 0, 0)
    Pg = M.copy()
    _cols(Pg, M, F, 0, 0)
    for i in range(15):
        for j in range(15):
            P[i, j] = 0.5 * (Pg[i, j] + Pg[j, i])
    R[:, :] = mm3(exp_so3(dx[0:3]), R)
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


@njit(cache=True, nogil=True)
def replay(Xh, Ph, t, acc, gyr, j, n, tau, z, Sig, noise, gate, mask, recover_after, tol,
           n_rejected):
    """The streaming filter's roll-back-and-replay: from the posterior recorded at history row
    ``j`` (``Xh`` (N, 21) records as :func:`run_events` writes them, ``Ph`` (N, 15, 15)), apply
    one measurement (τ s, z (3,), Σ (3, 3)) through :func:`run_events` over the samples of rows
    j..n−1, and write the new posteriors back into those rows. Returns (status, consecutive
    gate rejections)."""
    s = Xh[j]
    R = s[0:9].copy().reshape(3, 3)
    v, p, ba, bg = s[9:12].copy(), s[12:15].copy(), s[15:18].copy(), s[18:21].copy()
    tm = np.empty(1)
    tm[0] = tau
    _, X, _, upd, Pf, n_rej = run_events(
        R, v, p, ba, bg, Ph[j].copy(), t[j:n], acc[j:n], gyr[j:n], tm,
        z.copy().reshape(1, 3), Sig.copy().reshape(1, 3, 3), noise, gate, mask, 0, 1, True,
        recover_after, tol, n_rejected)
    Xh[j:n] = X
    Ph[j:n] = Pf
    return upd[0, 0], n_rej
