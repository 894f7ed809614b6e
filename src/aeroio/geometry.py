"""Geometry, units and time: the one definition of each (evo's ``core/lie_algebra``, theseus'
``geometry/so3``). The bottom layer of aeroio: it imports nothing of aeroio.

Frames and orders. World frame z up (ENU), body frame forward-left-up (FLU); quaternions in
order **(x, y, z, w)** everywhere (scipy.spatial.transform.Rotation), body→world.

SO(3) maps (numba-compiled, float64): rotation vectors in rad; Exp(φ) = I + sin|φ|/|φ| [φ]× +
(1 − cos|φ|)/|φ|² [φ]×² (Rodrigues); the left Jacobian J_l(φ) = I + (1 − cos|φ|)/|φ|² [φ]× +
(|φ| − sin|φ|)/|φ|³ [φ]×², with J_l(φ) = Exp(φ) J_r(φ). Small angles use the Taylor series
(|φ| < 1e-5)."""

from __future__ import annotations

import numpy as np
from numba import njit

G0 = 9.81
"""Standard gravity magnitude, m/s²."""
GRAVITY = np.array([0.0, 0.0, -G0])
"""Gravity in the world frame, m/s² (z up)."""

TIME_TOL = 1e-6
"""s: timestamps closer than this are the same instant (float64 resolves ~2.4e-7 s at Unix-epoch
times of 1.6e9 s, so a tighter tolerance would compare rounding noise)."""

RPM_TO_RAD_S = 2.0 * np.pi / 60.0
"""Multiply revolutions per minute by this to get rad/s."""
STANDARD_G = 9.80665
"""m/s² per g, the unit accelerometers count in (standard gravity; the world's gravity is
:data:`G0`)."""
MILLI_G = 1e-3 * STANDARD_G
"""m/s² per milli-g, as autopilots scale MAVLink's ``SCALED_IMU``."""
GAUSS_TO_UT = 100.0
"""µT per gauss (PX4's ``vehicle_magnetometer``, MAVLink's ``HIGHRES_IMU``)."""
MILLIGAUSS_TO_UT = 0.1
"""µT per milligauss (ArduPilot's ``MAG``, MAVLink's ``SCALED_IMU``)."""
TESLA_TO_UT = 1e6
"""µT per tesla (ROS ``sensor_msgs/MagneticField``)."""
US_TO_S = 1e-6
"""Multiply µs (flight-controller timestamps) by this to get s."""
NS_TO_S = 1e-9
"""Multiply ns (ROS stamps) by this to get s."""

QUAT_ORDER = "xyzw"
"""Order of quaternion components everywhere in aeroio (scipy.spatial.transform.Rotation)."""

NED_TO_ENU = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
"""Rotation of north-east-down coordinates into east-north-up (x, y swapped, z negated)."""
FRD_TO_FLU = np.diag([1.0, -1.0, -1.0])
"""Rotation of forward-right-down body coordinates into forward-left-up."""


def median_interval(t: np.ndarray) -> float:
    """s: the median interval between the stamps ``t`` (N ≥ 2, s): a stream's nominal period,
    robust to its gaps and jitter."""
    return float(np.median(np.diff(t)))


def median_rate(t: np.ndarray) -> float:
    """Hz: a stream's nominal rate, 1 / :func:`median_interval`."""
    return 1.0 / median_interval(t)


def true_runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """[start, end) index pairs of every run of True in the boolean ``mask`` (N,), in order."""
    edges = np.flatnonzero(np.diff(np.concatenate([[0], np.asarray(mask).astype(np.int8), [0]])))
    return list(zip(edges[::2].tolist(), edges[1::2].tolist(), strict=True))


def erpm_to_rad_s(erpm: np.ndarray, poles: float) -> np.ndarray:
    """Mechanical rad/s of a motor's electrical RPM: an electrical turn is one pole pair's, so
    ω = eRPM / (poles / 2) · 2π/60 for a motor with ``poles`` magnet poles (14 on most racing
    motors: 7000 eRPM is 1000 RPM, 104.7 rad/s)."""
    return np.asarray(erpm, dtype=float) / (poles / 2.0) * RPM_TO_RAD_S


def lerp(tq, t0, x0, t1, x1):
    """Linear interpolation at ``tq`` between samples (t0, x0) and (t1, x1) — the one formula,
    for whole logs (:func:`interp_vectors`) and one grid point at a time (the streaming grid),
    so both give the same bits. ``tq``, ``t0``, ``t1`` scalars or (M,); ``x0``, ``x1`` (k,) or
    (M, k). At or outside an end the end's sample itself (x0 for tq ≤ t0, x1 for tq ≥ t1)."""
    if isinstance(tq, float) and isinstance(t0, float) and isinstance(t1, float):
        if tq <= t0:  # one point (the streaming grid): the same operations, less overhead
            return x0
        return x1 if tq >= t1 else (x1 - x0) / (t1 - t0) * (tq - t0) + x0
    tq, t0, t1 = (np.asarray(a, dtype=np.float64)[..., None] for a in (tq, t0, t1))
    with np.errstate(invalid="ignore", divide="ignore"):
        y = (x1 - x0) / (t1 - t0) * (tq - t0) + x0
    return np.where(tq <= t0, x0, np.where(tq >= t1, x1, y))


def interp_vectors(t_new: np.ndarray, t: np.ndarray, x: np.ndarray) -> np.ndarray:
    """Linear interpolation of (N, k) samples ``x`` at increasing times ``t`` (s) onto ``t_new``
    (M,) → (M, k); held at the ends (as np.interp)."""
    t_new = np.asarray(t_new, dtype=np.float64)
    if t.size == 1:
        return np.repeat(np.asarray(x, dtype=np.float64)[:1], t_new.size, axis=0)
    j = np.clip(np.searchsorted(t, t_new, side="right") - 1, 0, t.size - 2)
    return lerp(t_new, t[j], x[j], t[j + 1], x[j + 1])


@njit(cache=True, nogil=True)
def interval_means(t_new, h, t, x):
    """Mean over [τ − h, τ] of the piecewise-linear signal through the (N, k) samples ``x`` at
    increasing times ``t`` (s), held at the ends (as :func:`interp_vectors`), for each τ of
    ``t_new`` (M,) → (M, k) float64. Exact: each piece's integral is its trapezoid. The one
    formula for whole logs and for the streaming grid, which passes only the samples around τ
    (the same pieces, so the same bits). A box filter of width ``h``: its nulls at multiples of
    1/h stop what lies near them from aliasing to near zero on a grid of that rate."""
    n, k = t.size, x.shape[1]
    out = np.empty((t_new.size, k))
    for m in range(t_new.size):
        b = t_new[m]
        a = b - h
        acc = np.zeros(k)
        if a < t[0]:  # before the first sample: held
            acc += (min(b, t[0]) - a) * x[0]
        j = max(np.searchsorted(t, a, side="right") - 1, 0)
        while j < n - 1 and t[j] < b:
            u, w = max(a, t[j]), min(b, t[j + 1])
            if w > u:
                d = (x[j + 1] - x[j]) / (t[j + 1] - t[j])
                acc += (w - u) * (x[j] + d * (0.5 * (u + w) - t[j]))  # the piece at its middle
            j += 1
        if b > t[n - 1]:  # after the last sample: held
            acc += (b - max(a, t[n - 1])) * x[n - 1]
        out[m] = acc / h
    return out


def slerp_quaternions(t_new: np.ndarray, t: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Slerp of (N, 4) x,y,z,w quaternions at times ``t`` onto ``t_new`` (M,) → (M, 4). For
    few times among many keyframes only the intervals they fall in are built (each result
    depends on its interval's two keyframes alone: the same digits, in O(M log N))."""
    from scipy.spatial.transform import Rotation, Slerp

    t_new, t = np.asarray(t_new, np.float64), np.asarray(t, np.float64)
    if t.size > 2 and 2 * t_new.size < t.size:
        # the interval Slerp itself picks: t[k] < t_new ≤ t[k + 1], t[0] in the first
        k = np.clip(np.searchsorted(t, np.atleast_1d(t_new)) - 1, 0, t.size - 2)
        keep = np.unique(np.concatenate([k, k + 1]))
        t, q = t[keep], np.asarray(q)[keep]
    return Slerp(t, Rotation.from_quat(q))(t_new).as_quat()


def heading(q: np.ndarray) -> np.ndarray:
    """(N,) rad: the heading of body x,y,z,w quaternions ``q`` (N, 4), body→world — the ZYX
    Euler yaw, the direction of body x projected on the horizontal plane:
    atan2(R₁₀, R₀₀) = atan2(2(xy + zw), 1 − 2(y² + z²))."""
    x, y, z, w = np.asarray(q, dtype=np.float64).T
    return np.arctan2(2 * (x * y + z * w), 1 - 2 * (y * y + z * z))


def wxyz_to_xyzw(q: np.ndarray) -> np.ndarray:
    """(..., 4) quaternions w,x,y,z (Hamilton order of PX4, DIDO, evo) → x,y,z,w."""
    return np.asarray(q, dtype=np.float64)[..., [1, 2, 3, 0]]



@njit(cache=True, nogil=True)
def skew(v):
    """[v]×: (3,) → (3, 3) with [v]× w = v × w."""
    S = np.zeros((3, 3))
    S[0, 1], S[0, 2] = -v[2], v[1]
    S[1, 0], S[1, 2] = v[2], -v[0]
    S[2, 0], S[2, 1] = -v[1], v[0]
    return S


@njit(cache=True, nogil=True, inline="always")
def mm3(A, B):
    """A B for 3×3 matrices, written out (no BLAS call: at this size the call costs more)."""
    C = np.empty((3, 3))
    for i in range(3):
        for j in range(3):
            C[i, j] = A[i, 0] * B[0, j] + A[i, 1] * B[1, j] + A[i, 2] * B[2, j]
    return C


@njit(cache=True, nogil=True, inline="always")
def mv3(A, x):
    """A x for a 3×3 matrix and a 3-vector, written out."""
    y = np.empty(3)
    for i in range(3):
        y[i] = A[i, 0] * x[0] + A[i, 1] * x[1] + A[i, 2] * x[2]
    return y


@njit(cache=True, nogil=True)
def exp_and_left_jacobian(phi):
    """(Exp(φ), J_l(φ)), sharing [φ]× and [φ]×² (the filter needs both at every step)."""
    th = np.sqrt(phi[0] ** 2 + phi[1] ** 2 + phi[2] ** 2)
    K = skew(phi)
    K2 = mm3(K, K)
    if th < 1e-5:
        a, b, d = 1.0, 0.5, 1.0 / 6.0
    else:
        a, b, d = np.sin(th) / th, (1 - np.cos(th)) / th**2, (th - np.sin(th)) / th**3
    return np.eye(3) + a * K + b * K2, np.eye(3) + b * K + d * K2


@njit(cache=True, nogil=True)
def exp_so3(phi):
    """Exp: rotation vector (3,) → rotation matrix (3, 3)."""
    return exp_and_left_jacobian(phi)[0]


@njit(cache=True, nogil=True)
def log_so3(R):
    """Log: rotation matrix → rotation vector (3,), |φ| ≤ π."""
    c = min(max((R[0, 0] + R[1, 1] + R[2, 2] - 1) / 2, -1.0), 1.0)
    th = np.arccos(c)
    w = np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])
    if th < 1e-5:
        return 0.5 * w
    if np.pi - th < 1e-4:  # near π: axis from the symmetric part
        i = np.argmax(np.array([R[0, 0], R[1, 1], R[2, 2]]))
        a = np.empty(3)
        a[i] = np.sqrt(max((R[i, i] + 1) / 2, 0.0))
        for j in range(3):
            if j != i:
                a[j] = (R[i, j] + R[j, i]) / (4 * a[i])
        if w @ a < 0:
            a = -a
        return th * a / np.linalg.norm(a)
    return th / (2 * np.sin(th)) * w


@njit(cache=True, nogil=True)
def left_jacobian(phi):
    """J_l(φ) (3, 3)."""
    return exp_and_left_jacobian(phi)[1]


@njit(cache=True, nogil=True)
def matrix_to_quat(R):
    """Rotation matrix → unit quaternion (x, y, z, w) with w ≥ 0 (Shepperd's method: the
    largest of the four candidates is computed first, so it is stable everywhere)."""
    tr = R[0, 0] + R[1, 1] + R[2, 2]
    q = np.empty(4)
    if tr > max(R[0, 0], R[1, 1], R[2, 2]):
        s = 2.0 * np.sqrt(1.0 + tr)
        q[3] = 0.25 * s
        q[0] = (R[2, 1] - R[1, 2]) / s
        q[1] = (R[0, 2] - R[2, 0]) / s
        q[2] = (R[1, 0] - R[0, 1]) / s
    elif R[0, 0] >= R[1, 1] and R[0, 0] >= R[2, 2]:
        s = 2.0 * np.sqrt(1.0 + R[0, 0] - R[1, 1] - R[2, 2])
        q[3] = (R[2, 1] - R[1, 2]) / s
        q[0] = 0.25 * s
        q[1] = (R[0, 1] + R[1, 0]) / s
        q[2] = (R[0, 2] + R[2, 0]) / s
    elif R[1, 1] >= R[2, 2]:
        s = 2.0 * np.sqrt(1.0 + R[1, 1] - R[0, 0] - R[2, 2])
        q[3] = (R[0, 2] - R[2, 0]) / s
        q[0] = (R[0, 1] + R[1, 0]) / s
        q[1] = 0.25 * s
        q[2] = (R[1, 2] + R[2, 1]) / s
    else:
        s = 2.0 * np.sqrt(1.0 + R[2, 2] - R[0, 0] - R[1, 1])
        q[3] = (R[1, 0] - R[0, 1]) / s
        q[0] = (R[0, 2] + R[2, 0]) / s
        q[1] = (R[1, 2] + R[2, 1]) / s
        q[2] = 0.25 * s
    if q[3] < 0:
        q = -q
    return q / np.sqrt(np.sum(q * q))



@njit(cache=True, nogil=True)
def quat_to_matrix(q):
    """Unit quaternion (x, y, z, w) → rotation matrix (3, 3) (the inverse of
    :func:`matrix_to_quat`)."""
    x, y, z, w = q[0], q[1], q[2], q[3]
    R = np.empty((3, 3))
    R[0, 0] = 1.0 - 2.0 * (y * y + z * z)
    R[0, 1] = 2.0 * (x * y - z * w)
    R[0, 2] = 2.0 * (x * z + y * w)
    R[1, 0] = 2.0 * (x * y + z * w)
    R[1, 1] = 1.0 - 2.0 * (x * x + z * z)
    R[1, 2] = 2.0 * (y * z - x * w)
    R[2, 0] = 2.0 * (x * z - y * w)
    R[2, 1] = 2.0 * (y * z + x * w)
    R[2, 2] = 1.0 - 2.0 * (x * x + y * y)
    return R


@njit(cache=True)
def integrate_gyro(t, gyr, anchor, R0):
    """(N, 4) body→world attitudes x,y,z,w at ``t`` (N,) s by strapdown of the body rates ``gyr``
    (N, 3) rad/s alone, equal to the rotation ``R0`` (3, 3) at sample ``anchor``:
    R_k = R_{k−1} Exp(ω_k Δt_k) after it and the inverse steps before it."""
    n = t.size
    R = np.empty((n, 3, 3))
    R[anchor] = R0
    for k in range(anchor + 1, n):
        R[k] = mm3(R[k - 1], exp_so3(gyr[k] * (t[k] - t[k - 1])))
    for k in range(anchor - 1, -1, -1):
        R[k] = mm3(R[k + 1], exp_so3(-gyr[k + 1] * (t[k + 1] - t[k])))
    out = np.empty((n, 4))
    for k in range(n):
        out[k] = matrix_to_quat(R[k])
    return out


WGS84_A = 6378137.0
"""WGS84 semi-major axis, m."""
WGS84_E2 = 6.69437999014e-3
"""WGS84 first eccentricity squared."""


def geodetic_to_enu(lat: np.ndarray, lon: np.ndarray, alt: np.ndarray, lat0: float,
                    lon0: float, alt0: float) -> np.ndarray:
    """(N, 3) m east-north-up about (lat0, lon0, alt0) of WGS84 points lat, lon (N,) degrees,
    alt (N,) m (height on the same datum as alt0): geodetic → ECEF → the local tangent plane
    (exact, not a flat-earth approximation)."""
    def ecef(la, lo, h):
        la, lo = np.radians(la), np.radians(lo)
        n = WGS84_A / np.sqrt(1 - WGS84_E2 * np.sin(la) ** 2)
        return np.stack([(n + h) * np.cos(la) * np.cos(lo), (n + h) * np.cos(la) * np.sin(lo),
                         (n * (1 - WGS84_E2) + h) * np.sin(la)], axis=-1)

    d = ecef(np.asarray(lat, np.float64), np.asarray(lon, np.float64),
             np.asarray(alt, np.float64)) - ecef(lat0, lon0, alt0)
    la, lo = np.radians(lat0), np.radians(lon0)
    R = np.array([[-np.sin(lo), np.cos(lo), 0.0],
                  [-np.sin(la) * np.cos(lo), -np.sin(la) * np.sin(lo), np.cos(la)],
                  [np.cos(la) * np.cos(lo), np.cos(la) * np.sin(lo), np.sin(la)]])
    return d @ R.T


def enu_to_geodetic(p: np.ndarray, lat0: float, lon0: float, alt0: float
                    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """WGS84 latitude, longitude (N,) degrees and altitude (N,) m of east-north-up points
    ``p`` (N, 3) m about (lat0, lon0, alt0): the inverse of :func:`geodetic_to_enu` (ECEF, then
    Bowring's latitude iterated to convergence)."""
    la0, lo0 = np.radians(lat0), np.radians(lon0)
    n0 = WGS84_A / np.sqrt(1 - WGS84_E2 * np.sin(la0) ** 2)
    o = np.array([(n0 + alt0) * np.cos(la0) * np.cos(lo0), (n0 + alt0) * np.cos(la0)
                  * np.sin(lo0), (n0 * (1 - WGS84_E2) + alt0) * np.sin(la0)])
    R = np.array([[-np.sin(lo0), np.cos(lo0), 0.0],
                  [-np.sin(la0) * np.cos(lo0), -np.sin(la0) * np.sin(lo0), np.cos(la0)],
                  [np.cos(la0) * np.cos(lo0), np.cos(la0) * np.sin(lo0), np.sin(la0)]])
    x, y, z = (np.atleast_2d(np.asarray(p, np.float64)) @ R + o).T
    lon = np.arctan2(y, x)
    r = np.hypot(x, y)
    lat = np.arctan2(z, r * (1 - WGS84_E2))
    for _ in range(5):
        n = WGS84_A / np.sqrt(1 - WGS84_E2 * np.sin(lat) ** 2)
        h = r / np.cos(lat) - n
        lat = np.arctan2(z, r * (1 - WGS84_E2 * n / (n + h)))
    n = WGS84_A / np.sqrt(1 - WGS84_E2 * np.sin(lat) ** 2)
    return np.degrees(lat), np.degrees(lon), r / np.cos(lat) - n


def pressure_altitude(hpa):
    """m above the 1013.25 hPa level of the standard atmosphere (ICAO, troposphere) of a
    pressure in hPa (scalar or array): 44330.8 (1 − (p / 1013.25)^0.190263)."""
    return 44330.8 * (1.0 - (np.asarray(hpa, np.float64) / 1013.25) ** 0.190263)
