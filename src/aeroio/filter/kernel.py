"""The compiled core of the error-state EKF (paper Sec. III-D), one convention throughout:

* nominal state R (body→world), v, p (world), b_a, b_g, b_h (the barometer's bias, m);
* error state δx = [δθ, δv, δp, δb_a, δb_g, δb_h] (16,), with a **left (world-frame)** attitude
  error R = Exp(δθ) R̂ (the paper's δθ = Log(R R̂⁻¹)).

Propagation with IMU sample (ã, ω̃) over dt, â = ã − b̂_a, φ = (ω̃ − b̂_g) dt (paper eq. 4):
    R ← R Exp(φ);  v ← v + (g + R â) dt;  p ← p + v dt + ½ (g + R â) dt²
Error transition A (eq. 5), non-identity blocks:
    A_θ,bg = −R J_l(φ) dt;  A_v,θ = −[R â]× dt;  A_v,ba = −R dt
    A_p,θ = −½ [R â]× dt²;  A_p,v = I dt;  A_p,ba = −½ R dt²
Noise n = [n_a, n_g, w_a, w_g, w_h] with W = diag(σ_a²/dt, σ_g²/dt, σ_wa² dt, σ_wg² dt, σ_wh² dt)
for white-noise densities σ_a (m/s²/√Hz), σ_g (rad/s/√Hz) and bias random walks σ_wa
(m/s³/√Hz), σ_wg (rad/s²/√Hz), σ_wh (m/√s); B_θ,g = −R J_l dt, B_v,a = −R dt, B_p,a = −½ R dt²,
B_ba = B_bg = B_bh = I (eq. 6).

Measurements (:class:`Kind`): one small model each, h(x) and H = ∂h/∂δx (:func:`observe`), over
one shared step (:func:`update`). The network's body velocity is eqs. 7-8: h(x) = Rᵀ v,
H = [Rᵀ[v]×, Rᵀ, 0, 0, 0, 0]. The step is the Joseph-form covariance update (eq. 9),
symmetrised; a χ² gate on the normalised innovation squared; the error reset with
G_θθ = I + ½[δθ]× for the left attitude error.

Gate recovery (:func:`gated_update`): a filter whose state has drifted rejects every update that
would bring it back. After ``recover_after`` consecutive rejections of one kind, the block of
the covariance that kind observes directly is inflated by the innovation,
P_bb ← P_bb + B (r rᵀ + Σ) Bᵀ (for body velocity B = R: P_vv ← P_vv + R (r rᵀ + Σ) Rᵀ; B = I
for the world-frame kinds), which makes the innovation consistent again, and the update is
applied (status 2, "recovered").
"""

from __future__ import annotations

from enum import IntEnum

import numpy as np
from numba import njit

from aeroio.filter.kinds import DIM, NR, NX, RECOVER_BLOCK
from aeroio.filter.sensors import baro, gps, mag, network, standstill
from aeroio.geometry import GRAVITY, exp_and_left_jacobian, exp_so3, mm3, mv3, skew


def _drop_stale_cache() -> None:
    """numba keys a function's cache on its own source file alone; this kernel compiles each
    sensor's ``observe`` into its update, so its cached code is dropped when a sensor module is
    newer than it (an edited sensor would otherwise run its old model)."""
    import glob
    import os

    here = os.path.dirname(__file__)
    sensors = glob.glob(os.path.join(here, "sensors", "*.py"))
    newest = max((os.stat(f).st_mtime_ns for f in sensors), default=0)
    dirs = [os.path.join(here, "__pycache__")]
    if os.environ.get("NUMBA_CACHE_DIR"):
        dirs.append(os.environ["NUMBA_CACHE_DIR"])
    for d in dirs:
        for f in glob.glob(os.path.join(d, "**", "kernel.*.nb[ic]"), recursive=True):
            try:
                if os.stat(f).st_mtime_ns < newest:
                    os.remove(f)
            except OSError:  # another process got there first, or a read-only install
                pass


_drop_stale_cache()


@njit(cache=True, nogil=True, inline="always")
def _rows(M, P, F, r, c):
    """M[r:r+3, :] += F P[c:c+3, :] (F 3×3): one off-diagonal block of A applied to rows."""
    for i in range(3):
        for k in range(3):
            f = F[i, k]
            for j in range(NX):
                M[r + i, j] += f * P[c + k, j]


@njit(cache=True, nogil=True, inline="always")
def _cols(Pn, M, F, r, c):
    """Pn[:, r:r+3] += M[:, c:c+3] Fᵀ: the same block applied to columns."""
    for i in range(NX):
        for j in range(3):
            Pn[i, r + j] += M[i, c] * F[j, 0] + M[i, c + 1] * F[j, 1] + M[i, c + 2] * F[j, 2]


@njit(cache=True, nogil=True)
def propagate(R, v, p, ba, bg, P, acc, gyr, dt, noise):
    """One IMU step in place. noise = (σ_a, σ_g, σ_wa, σ_wg, σ_wh) continuous-time densities
    (σ_wh the barometer bias walk, m/√s; the bias itself is constant between updates).

    P ← A P Aᵀ + B W Bᵀ with A = I + N applied block by block (N has six non-zero 3×3 blocks,
    eq. 5): M = A P touches rows of θ, v, p only, M Aᵀ their columns — a quarter of the work of
    dense products, and 3×3 products written out (this step runs at the IMU rate, and again
    for every sample the streaming filter replays)."""
    if P.shape[0] != NX or P.shape[1] != NX or noise.size != 5:
        raise ValueError("propagate: P must be (NX, NX) and noise hold 5 densities")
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
    Pn[15, 15] += noise[4] ** 2 * dt
    for i in range(NX):
        for j in range(NX):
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
def observe(kind, R, v, p, bg, bh, z, aux, H, r):
    """Innovation ``r`` (3,) and Jacobian ``H`` (3, NX) = ∂h/∂δx (zero beyond the kind's
    dimension; written in place) of a measurement ``z`` of ``kind`` at the nominal state: each
    kind's model lives with its sensor (:mod:`aeroio.filter.sensors`)."""
    H[:, :] = 0.0
    r[:] = 0.0
    if kind == 0:
        network.observe(R, v, p, bg, bh, z, aux, H, r)
    elif kind == 1 or kind == 6:
        gps.observe_velocity(R, v, p, bg, bh, z, aux, H, r)
    elif kind == 2:
        gps.observe_position(R, v, p, bg, bh, z, aux, H, r)
    elif kind == 3:
        baro.observe(R, v, p, bg, bh, z, aux, H, r)
    elif kind == 4:
        mag.observe_heading(R, v, p, bg, bh, z, aux, H, r)
    elif kind == 5:
        mag.observe_field(R, v, p, bg, bh, z, aux, H, r)
    else:
        standstill.observe_rate(R, v, p, bg, bh, z, aux, H, r)


@njit(cache=True, nogil=True)
def update(kind, R, v, p, ba, bg, bh, P, z, Sigma, aux, gate, mask):
    """One measurement of ``kind`` (:class:`~aeroio.filter.kinds.Kind`) in place: the shared
    Joseph-form step (eq. 9) over the kind's model (:func:`observe`). ``Sigma`` (3, 3) is the
    measurement covariance (its rows and columns beyond the kind's dimension are ignored);
    ``mask`` (NX,) of 1/0 selects the error-state components the update may correct, the others
    are Schmidt "consider" states (their gain rows are zeroed, and the Joseph form keeps the
    covariance right for that gain). Returns (accepted, NIS, innovation (3,)).

    A kind of dimension m < 3 is padded to 3: zero rows of H and r and unit rows of S leave the
    gain, the NIS and the posterior those of the m-dimensional update. The Joseph form
    (I − KH) P (I − KH)ᵀ + K Σ Kᵀ is applied as rank-3 corrections: with L = P − K (H P),
    P⁺ = L + (K Σ − L Hᵀ) Kᵀ (the same matrix, without NX × NX products)."""
    if P.shape[0] != NX or P.shape[1] != NX or mask.size != NX:
        raise ValueError("update: P must be (NX, NX) and mask (NX,)")
    m = DIM[kind]
    H = np.empty((3, NX))
    r = np.empty(3)
    observe(kind, R, v, p, bg, bh, z, aux, H, r)
    Sig = np.eye(3)
    Sig[:m, :m] = Sigma[:m, :m]
    HP = np.zeros((3, NX))  # the products written out: a few µs against BLAS calls on
    for a in range(3):  # 3 × 16 blocks (the streaming filter runs this at every update)
        for k in range(NX):
            h = H[a, k]
            if h != 0.0:  # H is sparse: each kind observes a few error-state blocks
                for j in range(NX):
                    HP[a, j] += h * P[k, j]
    S = Sig.copy()
    for a in range(3):
        for b in range(3):
            s = 0.0
            for k in range(NX):
                s += HP[a, k] * H[b, k]
            S[a, b] += s
    Sinv = _inv3(S)
    Sr = mv3(Sinv, r)
    nis = r[0] * Sr[0] + r[1] * Sr[1] + r[2] * Sr[2]
    if gate > 0 and nis > gate:
        return False, nis, r
    K = np.empty((NX, 3))  # P Hᵀ S⁻¹ (P symmetric: P Hᵀ = (H P)ᵀ), masked rows
    dx = np.empty(NX)
    for i in range(NX):
        for j in range(3):
            K[i, j] = mask[i] * (HP[0, i] * Sinv[0, j] + HP[1, i] * Sinv[1, j]
                                 + HP[2, i] * Sinv[2, j])
        dx[i] = K[i, 0] * r[0] + K[i, 1] * r[1] + K[i, 2] * r[2]
    L = np.empty((NX, NX))  # L = P − K (H P)
    for i in range(NX):
        for j in range(NX):
            L[i, j] = P[i, j] - (K[i, 0] * HP[0, j] + K[i, 1] * HP[1, j] + K[i, 2] * HP[2, j])
    C = np.empty((NX, 3))  # C = K Σ − L Hᵀ
    for i in range(NX):
        for b in range(3):
            s = K[i, 0] * Sig[0, b] + K[i, 1] * Sig[1, b] + K[i, 2] * Sig[2, b]
            for k in range(NX):
                s -= L[i, k] * H[b, k]
            C[i, b] = s
    Pn = np.empty((NX, NX))  # P⁺ = L + C Kᵀ
    for i in range(NX):
        for j in range(NX):
            Pn[i, j] = L[i, j] + C[i, 0] * K[j, 0] + C[i, 1] * K[j, 1] + C[i, 2] * K[j, 2]
    # error reset G = I + ½[δθ]× on the attitude block: G Pn Gᵀ, rows then columns
    F = 0.5 * skew(dx[0:3])
    M = Pn.copy()
    _rows(M, Pn, F, 0, 0)
    Pg = M.copy()
    _cols(Pg, M, F, 0, 0)
    for i in range(NX):
        for j in range(NX):
            P[i, j] = 0.5 * (Pg[i, j] + Pg[j, i])
    R[:, :] = mm3(exp_so3(dx[0:3]), R)
    v += dx[3:6]
    p += dx[6:9]
    ba += dx[9:12]
    bg += dx[12:15]
    bh += dx[15:16]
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
def gated_update(kind, R, v, p, ba, bg, bh, P, z, Sigma, aux, gate, mask, n_rejected,
                 recover_after):
    """:func:`update` with the χ² gate and gate recovery (module docstring), in place.
    ``n_rejected``: consecutive rejections of this kind before this one. Returns (status, NIS,
    innovation, consecutive rejections after this one)."""
    ok, nis, r = update(kind, R, v, p, ba, bg, bh, P, z, Sigma, aux, gate, mask)
    if ok:
        return STATUS_ACCEPTED, nis, r, 0
    b = RECOVER_BLOCK[kind]
    if b < 0 or recover_after <= 0 or n_rejected + 1 < recover_after:
        return STATUS_GATED, nis, r, n_rejected + 1
    m = DIM[kind]
    C = np.outer(r[:m], r[:m]) + Sigma[:m, :m]
    if kind == 0:  # the innovation seen in the world frame
        C = R @ C @ R.T
    P[b:b + m, b:b + m] += C
    update(kind, R, v, p, ba, bg, bh, P, z, Sigma, aux, 0.0, mask)
    return STATUS_RECOVERED, nis, r, 0


@njit(cache=True, nogil=True)
def _write_state(R, v, p, ba, bg, bh, x):
    """The nominal state into ``x`` (NR,), the record layout: R row-major, v, p, b_a, b_g,
    b_h."""
    for a in range(3):
        for b in range(3):
            x[3 * a + b] = R[a, b]
    x[9:12] = v
    x[12:15] = p
    x[15:18] = ba
    x[18:21] = bg
    x[21] = bh[0]


@njit(cache=True, nogil=True)
def _record(k, t, R, v, p, ba, bg, bh, P, T, X, Pd, Pf):
    T[k] = t
    _write_state(R, v, p, ba, bg, bh, X[k])
    for a in range(NX):
        Pd[k, a] = P[a, a]
    if Pf.shape[0] > 0:
        Pf[k] = P


@njit(cache=True, nogil=True)
def run_events(x, P, t_imu, acc, gyr, t_meas, kind, z, Sig, aux, noise, gates, masks, recover,
               i0, out_every, full_cov, tol, n_rejected):
    """Filter from IMU sample ``i0`` (the state record ``x`` (NR,) and ``P`` (NX, NX) are at
    t_imu[i0], both updated in place) to the last sample — the one loop that applies
    measurements, for a whole flight offline and for the streaming filter's
    roll-back-and-replay (:mod:`aeroio.realtime.rollback`).

    Measurements: t_meas (M,) s, kind (M,) (:class:`Kind`), z (M, 3), Sig (M, 3, 3), aux (M, 3);
    per kind: gates (N_KINDS,) χ² thresholds (0: none), masks (N_KINDS, NX), recover
    (N_KINDS,) consecutive rejections before gate recovery (0: never), n_rejected (N_KINDS,)
    the rejections before the start (updated in place).

    Each measurement is applied exactly at its timestamp: at an IMU timestamp before that
    sample's propagation, between two samples by splitting the interval there (the IMU sample is
    held over its interval). States are recorded (posterior) at every ``out_every``-th IMU
    timestamp. Times closer than ``tol`` s count as equal. Returns T (K,), X (K, NR) state
    records, P diagonal (K, NX), per-measurement records (M, 7) = status (``STATUS_*``), NIS,
    innovation (3), time, kind; and the full covariance (K, NX, NX) when ``full_cov``."""
    R = x[0:9].copy().reshape(3, 3)
    v, p, ba, bg, bh = (x[9:12].copy(), x[12:15].copy(), x[15:18].copy(), x[18:21].copy(),
                        x[21:22].copy())
    n = t_imu.size
    m = t_meas.size
    T = np.empty(n // out_every + 2)
    X = np.empty((T.size, NR))
    Pd = np.empty((T.size, NX))
    Pf = np.empty((T.size if full_cov else 0, NX, NX))
    upd = np.full((m, 7), np.nan)
    upd[:, 0] = STATUS_OUTSIDE
    upd[:, 5] = t_meas
    for j in range(m):
        upd[j, 6] = kind[j]
    j = 0
    while j < m and t_meas[j] < t_imu[i0] - tol:
        j += 1
    k = 0
    for i in range(i0, n):
        t = t_imu[i]
        t_end = t_imu[i + 1] if i + 1 < n else t
        while True:
            while j < m and t_meas[j] <= t + tol:
                c = kind[j]
                status, nis, r, n_rejected[c] = gated_update(
                    c, R, v, p, ba, bg, bh, P, z[j], Sig[j], aux[j], gates[c], masks[c],
                    n_rejected[c], recover[c])
                upd[j, 0] = status
                upd[j, 1] = nis
                upd[j, 2:5] = r
                j += 1
            if t == t_imu[i] and (i - i0) % out_every == 0:
                _record(k, t, R, v, p, ba, bg, bh, P, T, X, Pd, Pf)
                k += 1
            if t >= t_end:
                break
            stop = t_end
            if j < m and t_meas[j] < t_end - tol:
                stop = t_meas[j]
            propagate(R, v, p, ba, bg, P, acc[i], gyr[i], stop - t, noise)
            t = stop if stop < t_end else t_end
    _write_state(R, v, p, ba, bg, bh, x)
    return T[:k], X[:k], Pd[:k], upd, Pf[:k] if full_cov else Pf


@njit(cache=True, nogil=True)
def propagate_record(R, v, p, ba, bg, bh, P, acc, gyr, dt, noise, x_out, P_out):
    """:func:`propagate` over ``dt`` s (none unless dt > 0), then the posterior written as a
    :func:`run_events` record into ``x_out`` (NR,) and ``P_out`` (NX, NX): the streaming
    filter's step per IMU sample, in one call."""
    if dt > 0:
        propagate(R, v, p, ba, bg, P, acc, gyr, dt, noise)
    _write_state(R, v, p, ba, bg, bh, x_out)
    P_out[:, :] = P


@njit(cache=True, nogil=True)
def update_record(R, v, p, ba, bg, bh, P, kind, z, Sig, aux, gates, masks, recover, n_rejected,
                  x_out, P_out):
    """The gated update :func:`run_events` applies to a measurement at an IMU timestamp, on the
    state in place, then the posterior written as a record into ``x_out`` (NR,) and ``P_out``
    (NX, NX): the streaming filter's update at its newest sample (whose record the state
    equals), without :func:`replay`'s loop and arrays. ``n_rejected`` (N_KINDS,) is updated in
    place. Returns the update's status."""
    status, _, _, n_rejected[kind] = gated_update(
        kind, R, v, p, ba, bg, bh, P, z, Sig, aux, gates[kind], masks[kind], n_rejected[kind],
        recover[kind])
    _write_state(R, v, p, ba, bg, bh, x_out)
    P_out[:, :] = P
    return status


@njit(cache=True, nogil=True)
def replay(Xh, Ph, t, acc, gyr, j, n, tm, kind, z, Sig, aux, noise, gates, masks, recover, tol,
           n_rejected):
    """The streaming filter's roll-back-and-replay: from the posterior recorded at history row
    ``j`` (``Xh`` (N, NR) records as :func:`run_events` writes them, ``Ph`` (N, NX, NX)), apply
    measurements tm (M,) s (in time order, after row j), kind (M,), z (M, 3), Σ (M, 3, 3), aux
    (M, 3) through :func:`run_events` over the samples of rows j..n−1, and write the new
    posteriors back into those rows. ``n_rejected`` (N_KINDS,) is updated in place. Returns
    their update records (M, 7)."""
    _, X, _, upd, Pf = run_events(
        Xh[j].copy(), Ph[j].copy(), t[j:n], acc[j:n], gyr[j:n], tm, kind, z, Sig, aux, noise,
        gates, masks, recover, 0, 1, True, tol, n_rejected)
    Xh[j:n] = X
    Ph[j:n] = Pf
    return upd
