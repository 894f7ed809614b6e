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


@njit(cache=True, nogil=True)
def exp_so3(phi):
    """Exp: rotation vector (3,) → rotation matrix (3, 3)."""
    th = np.sqrt(phi[0] ** 2 + phi[1] ** 2 + phi[2] ** 2)
    K = skew(phi)
    if th < 1e-5:
        return np.eye(3) + K + 0.5 * (K @ K)
    return np.eye(3) + np.sin(th) / th * K + (1 - np.cos(th)) / th**2 * (K @ K)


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
    th = np.sqrt(phi[0] ** 2 + phi[1] ** 2 + phi[2] ** 2)
    K = skew(phi)
    if th < 1e-5:
        return np.eye(3) + 0.5 * K + (K @ K) / 6.0
    return (np.eye(3) + (1 - np.cos(th)) / th**2 * K
            + (th - np.sin(th)) / th**3 * (K @ K))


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
