"""Trajectory metrics with the paper's definitions (Sec. IV-A), all three axes, no alignment by
default:

* ATE = sqrt(mean_k |p̂_k − p_k|²) over all timestamps (m); AVE the same on velocity (m/s);
* RTE = sqrt(mean_k |(p̂_{k+Δ} − p̂_k) − (p_{k+Δ} − p_k)|²) over all pairs Δ = 5 s apart (m);
  RVE the same on velocity (m/s);
* orientation error: RMS of the rotation angle of R̂_k R_kᵀ, degrees.

Ground truth is interpolated at the estimate's timestamps (linear; slerp for attitude).
Optional alignment before the errors are taken (for runs that do not start from ground truth):
``yaw`` (rotation about world z plus translation, closed form) or ``se3`` (Umeyama 1991 without
scale); velocity and attitude are rotated with the same rotation."""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from aeroio.errors import AeroioError
from aeroio.geometry import TIME_TOL
from aeroio.log.types import GroundTruth


@dataclass(frozen=True)
class Metrics:
    ate: float
    """m."""
    rte: float
    """m (NaN when the run is shorter than the interval)."""
    ave: float
    """m/s."""
    rve: float
    """m/s."""
    att_deg: float
    """RMS attitude error, degrees (NaN when the method has no attitude)."""

    def as_dict(self) -> dict[str, float]:
        return asdict(self)


def overlap(t: np.ndarray, gt: GroundTruth) -> np.ndarray:
    """Mask (K,) of the estimate times ``t`` (K,) s inside the reference's span: metrics are
    taken over the overlap (a flight controller's reference often starts late or ends early).
    Fewer than two samples in common is an error."""
    inside = (t >= gt.t[0] - TIME_TOL) & (t <= gt.t[-1] + TIME_TOL)
    if int(inside.sum()) < 2:
        raise AeroioError(f"the estimate ({t[0]:.3f}..{t[-1]:.3f} s) and the reference "
                          f"({gt.t[0]:.3f}..{gt.t[-1]:.3f} s) do not overlap")
    return inside


def gt_at(gt: GroundTruth, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Ground truth p, q (x,y,z,w), v interpolated at ``t`` (must lie inside the GT span)."""
    if t[0] < gt.t[0] - TIME_TOL or t[-1] > gt.t[-1] + TIME_TOL:
        raise AeroioError("estimate timestamps extend beyond the ground truth")
    return gt.at(t)


def rmse(err: np.ndarray) -> float:
    """sqrt(mean_k |e_k|²) of (K, 3) errors: every axis counts."""
    return float(np.sqrt(np.mean(np.sum(err**2, axis=1))))


def relative_rmse(t: np.ndarray, est: np.ndarray, ref: np.ndarray, delta: float = 5.0) -> float:
    """RMSE of (est(t+Δ) − est(t)) − (ref(t+Δ) − ref(t)) over every sample t with t+Δ inside."""
    j = np.searchsorted(t, t + delta - TIME_TOL)
    ok = j < t.size
    if not ok.any():
        return float("nan")
    i = np.flatnonzero(ok)
    j = j[ok]
    d = (est[j] - est[i]) - (ref[j] - ref[i])
    return rmse(d)


ALIGNMENTS = ("none", "yaw", "se3")


def alignment(p: np.ndarray, p_ref: np.ndarray, kind: str) -> tuple[np.ndarray, np.ndarray]:
    """Rotation (3, 3) and translation (3,) minimising Σ|R p + t − p_ref|² (R about z only for
    ``yaw``; identity for ``none``)."""
    if kind == "none":
        return np.eye(3), np.zeros(3)
    mu, mu_ref = p.mean(axis=0), p_ref.mean(axis=0)
    a, b = p - mu, p_ref - mu_ref
    if kind == "yaw":
        yaw = np.arctan2(np.sum(a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]),
                         np.sum(a[:, 0] * b[:, 0] + a[:, 1] * b[:, 1]))
        c, s = np.cos(yaw), np.sin(yaw)
        R = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    elif kind == "se3":
        U, _, Vt = np.linalg.svd(b.T @ a)
        D = np.diag([1.0, 1.0, np.sign(np.linalg.det(U @ Vt))])
        R = U @ D @ Vt
    else:
        raise AeroioError(f"unknown alignment {kind!r} ({', '.join(ALIGNMENTS)})")
    return R, mu_ref - R @ mu


def compute(t: np.ndarray, p: np.ndarray, v: np.ndarray, gt: GroundTruth,
            q: np.ndarray | None = None, delta: float = 5.0, align: str = "none") -> Metrics:
    """Metrics of an estimate (t (K,), p (K,3) m world, v (K,3) m/s world, q optional) against
    ``gt`` over the span both cover (:func:`overlap`), after the optional ``align``ment."""
    keep = overlap(t, gt)
    if not keep.all():
        t, p, v = t[keep], p[keep], v[keep]
        q = None if q is None else q[keep]
    pg, qg, vg = gt_at(gt, t)
    R, tr = alignment(p, pg, align)
    p, v = p @ R.T + tr, v @ R.T
    if q is not None and align != "none":
        q = (Rotation.from_matrix(R) * Rotation.from_quat(q)).as_quat()
    att = float("nan")
    if q is not None:
        ang = (Rotation.from_quat(q) * Rotation.from_quat(qg).inv()).magnitude()
        att = float(np.degrees(np.sqrt(np.mean(ang**2))))
    return Metrics(rmse(p - pg), relative_rmse(t, p, pg, delta), rmse(v - vg),
                   relative_rmse(t, v, vg, delta), att)


def heading_error_deg(t: np.ndarray, q: np.ndarray, gt: GroundTruth) -> np.ndarray:
    """(K,) heading error of an attitude estimate, degrees: the ZYX yaw of R̂_k R_kᵀ, its turn
    about world z (the part velocity updates cannot observe), unwrapped."""
    _, qg, _ = gt_at(gt, t)
    d = Rotation.from_quat(q) * Rotation.from_quat(qg).inv()
    yaw = d.as_euler("ZYX")[:, 0]
    return np.degrees(np.unwrap(yaw))


def heading_drift_deg_per_min(t: np.ndarray, q: np.ndarray, gt: GroundTruth) -> float:
    """Least-squares slope of the heading error over time, °/min."""
    e = heading_error_deg(t, q, gt)
    if t.size < 2:
        return float("nan")
    return float(np.polyfit(t - t[0], e, 1)[0] * 60.0)


def nav_nees(t: np.ndarray, q: np.ndarray, v: np.ndarray, p: np.ndarray, P: np.ndarray,
             gt: GroundTruth) -> np.ndarray:
    """(K,) normalised estimation error squared of the navigation states (left attitude error
    δθ = Log(R R̂ᵀ), δv, δp: 9 degrees of freedom, ideal mean 9) with the filter's (K, 15, 15)
    covariances ``P`` in δθ, δv, δp, δb_a, δb_g order."""
    pg, qg, vg = gt_at(gt, t)
    e = np.column_stack([(Rotation.from_quat(qg) * Rotation.from_quat(q).inv()).as_rotvec(),
                         vg - v, pg - p])
    return np.einsum("ki,kij,kj->k", e, np.linalg.inv(P[:, :9, :9]), e)
