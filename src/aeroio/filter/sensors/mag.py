"""Magnetometer: heading (default) or the 3-axis field, calibrated from the log itself.

Calibration (:func:`fit_calibration`): hard iron (an offset) and soft iron (a symmetric matrix)
such that |A (m − b)| = 1 for the undisturbed field, fitted by least squares to all of the log's
samples; an ellipsoid where the samples cover enough attitudes, else a sphere whose centre is
held at zero along the directions the flight never turned about (a flight that only yaws sees a
circle, which fixes no offset along its axis). The world field m_w (unit) is the calibrated field
at the filter's start mapped by the start attitude, so the magnetometer holds the heading the
filter started with (geographic where the start is, with the declination inside m_w).

Updates, at ``mag_rate`` Hz (the mean of each interval's calibrated samples):

* heading (:data:`Kind.HEADING`): with u = R̂ m_b the tilt-compensated field, r = ψ(m_w) −
  ψ(u) wrapped to (−π, π]; R = Exp(δθ) R̂ moves u by δθ × u, so H_θ = (−u_z u_x / h²,
  −u_z u_y / h², 1), h² = u_x² + u_y² (a tilt error moves a tilt-compensated heading by the
  field's inclination); σ ``mag_sigma`` rad;
* field (:data:`Kind.MAGNETOMETER`, ``mag_3d``): h = Rᵀ m_w, H_θ = Rᵀ[m_w]×; σ ``mag_sigma``
  per axis, in units of the field.

A sample whose calibrated magnitude is off 1 by more than ``mag_gate`` is disturbed (motor
currents, steel) and dropped before the χ² gate sees it."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit
from scipy.spatial.transform import Rotation

from aeroio.errors import AeroioError
from aeroio.filter.config import FilterConfig
from aeroio.filter.kinds import Kind
from aeroio.filter.measurements import Measurements
from aeroio.filter.sensors.baro import binned
from aeroio.geometry import TIME_TOL, mm3, mv3, skew
from aeroio.log.types import FlightLog

WEAK_SPREAD = 0.25
"""A principal direction whose spread of the field is below this fraction of the largest is
one the flight never turned about: the offset along it is held at zero."""
ANCHOR_S = 0.5
"""s: the samples after the filter's start that define the world field."""


@njit(cache=True, nogil=True)
def observe_heading(R, v, p, bg, bh, z, aux, H, r):
    """z (3,) calibrated body field, aux (3,) world field: r = ψ(m_w) − ψ(R z) wrapped, H_θ as
    the module docstring says (at u = R z)."""
    u = mv3(R, z)
    h2 = u[0] * u[0] + u[1] * u[1]
    d = np.arctan2(aux[1], aux[0]) - np.arctan2(u[1], u[0])
    r[0] = np.arctan2(np.sin(d), np.cos(d))
    H[0, 0] = -u[2] * u[0] / h2
    H[0, 1] = -u[2] * u[1] / h2
    H[0, 2] = 1.0


@njit(cache=True, nogil=True)
def observe_field(R, v, p, bg, bh, z, aux, H, r):
    """z (3,) calibrated body field, aux (3,) world field: h = Rᵀ m_w, H_θ = Rᵀ[m_w]×."""
    RT = R.T.copy()
    H[:, 0:3] = mm3(RT, skew(aux))
    r[:] = z - mv3(RT, aux)


@dataclass(frozen=True)
class MagCalibration:
    """m_cal = A (m − offset), unit for the undisturbed field: offset (3,) µT, A (3, 3) 1/µT;
    how it was fitted and the rms of |m_cal| − 1 over the log."""

    offset: np.ndarray
    A: np.ndarray
    how: str
    residual: float

    def apply(self, field: np.ndarray) -> np.ndarray:
        """(N, 3) calibrated field (unit) of raw samples (N, 3) µT body."""
        return (np.asarray(field, np.float64) - self.offset) @ self.A.T


def _sphere(m: np.ndarray, weak: np.ndarray) -> tuple[np.ndarray, float]:
    """Centre b (3,) and radius of |m − b|² = r² by least squares (|m|² = 2 mᵀb + c), with b
    along each of the directions ``weak`` (k, 3) held at zero."""
    basis = np.linalg.svd(weak)[2][weak.shape[0]:] if weak.size else np.eye(3)
    M = np.column_stack([2 * m @ basis.T, np.ones(len(m))])
    sol = np.linalg.lstsq(M, np.sum(m * m, axis=1), rcond=None)[0]
    b = basis.T @ sol[:-1]
    return b, float(np.sqrt(max(sol[-1] + b @ b, 1e-12)))


def _ellipsoid(m: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
    """(offset, A) of the algebraic ellipsoid fit xᵀMx + 2gᵀx = 1, or None when it is not an
    ellipsoid."""
    x, y, z = m.T
    D = np.column_stack([x * x, y * y, z * z, 2 * x * y, 2 * x * z, 2 * y * z, 2 * x, 2 * y,
                         2 * z])
    s = np.linalg.lstsq(D, np.ones(len(m)), rcond=None)[0]
    M = np.array([[s[0], s[3], s[4]], [s[3], s[1], s[5]], [s[4], s[5], s[2]]])
    g = s[6:9]
    try:
        b = -np.linalg.solve(M, g)
    except np.linalg.LinAlgError:
        return None
    k = 1.0 + b @ M @ b
    w, V = np.linalg.eigh(M / k)
    if k <= 0 or w.min() <= 0:
        return None
    return b, V @ np.diag(np.sqrt(w)) @ V.T


def fit_calibration(field: np.ndarray, origin: str = "<memory>") -> MagCalibration:
    """Hard and soft iron from raw samples ``field`` (N, 3) µT body (module docstring)."""
    m = np.asarray(field, np.float64)
    if m.shape[0] < 20:
        raise AeroioError(f"{origin}: {m.shape[0]} magnetometer samples are too few to "
                          "calibrate it (use --no-mag)")
    m = m[:: max(1, m.shape[0] // 20000)]
    c = m - m.mean(axis=0)
    w, V = np.linalg.eigh(c.T @ c / len(c))
    spread = np.sqrt(np.maximum(w, 0) / max(w.max(), 1e-30))
    weak = V[:, spread < WEAK_SPREAD].T
    fits = []
    if not weak.size:
        e = _ellipsoid(m)
        if e is not None:
            fits.append((*e, "ellipsoid (hard and soft iron)"))
    b, r = _sphere(m, weak)
    fits.append((b, np.eye(3) / r, "sphere (hard iron)" if not weak.size else
                 f"sphere (hard iron; offset held along {len(weak)} direction(s) the flight "
                 "did not turn about)"))
    best = None
    for off, A, how in fits:
        res = float(np.sqrt(np.mean((np.linalg.norm((m - off) @ A.T, axis=1) - 1) ** 2)))
        if best is None or res < best.residual:
            best = MagCalibration(off, A, how, res)
    assert best is not None
    return best


def measurements(log: FlightLog, cfg: FilterConfig, t0: float, q0: np.ndarray,
                 cal: MagCalibration | None = None) -> Measurements:
    """Heading (or 3-axis) updates from the log's magnetometer from the filter's start ``t0``
    s with attitude ``q0`` (4,) x,y,z,w body→world; ``cal``: the calibration (default: fitted
    on this log)."""
    g = log.mag
    if g is None or g.t[-1] < t0 + ANCHOR_S:
        return Measurements.concat([])
    cal = fit_calibration(g.field, log.origin) if cal is None else cal
    m = cal.apply(g.field)
    norm = np.linalg.norm(m, axis=1)
    ok = np.abs(norm - 1.0) <= cfg.mag_gate
    start = (g.t >= t0 - TIME_TOL) & (g.t <= t0 + ANCHOR_S) & ok
    if not start.any():
        return Measurements.concat([])
    m_w = Rotation.from_quat(q0).apply(m[start].mean(axis=0))
    m_w /= np.linalg.norm(m_w)
    if np.hypot(m_w[0], m_w[1]) < 0.05:
        raise AeroioError(f"{log.origin}: the magnetic field is vertical here (no heading "
                          "from it; use --no-mag)")
    t, z = binned(g.t[ok], m[ok] / norm[ok, None], cfg.mag_rate, t0)
    if cfg.mag_3d:
        kind, S = Kind.MAGNETOMETER, np.tile(np.eye(3) * cfg.mag_sigma**2, (t.size, 1, 1))
    else:
        kind, S = Kind.HEADING, np.full(t.size, cfg.mag_sigma**2)
    return Measurements.make(kind, t, z, S, f"magnetometer ({cal.how})",
                             aux=np.tile(m_w, (t.size, 1)))
