"""Heading drift and NEES on estimates with known errors."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from aeroio.eval.metrics import heading_drift_deg_per_min, heading_error_deg, nav_nees
from aeroio.log.types import GroundTruth


def _gt(n=601):
    t = np.linspace(0, 60, n)
    q = Rotation.from_euler("ZYX", np.column_stack([0.5 * t, 0.1 + 0 * t, -0.2 + 0 * t])).as_quat()
    p = np.column_stack([np.cos(t), np.sin(t), 0 * t])
    return GroundTruth(t, p, q, np.gradient(p, t, axis=0))


def test_heading_drift_of_a_constant_yaw_rate_error():
    gt = _gt()
    rate = np.radians(3.0) / 60  # 3°/min about world z
    err = Rotation.from_rotvec(np.outer(rate * gt.t, [0, 0, 1.0]))
    q = (err * Rotation.from_quat(gt.q)).as_quat()
    np.testing.assert_allclose(heading_error_deg(gt.t, q, gt), 3.0 * gt.t / 60, atol=1e-6)
    assert heading_drift_deg_per_min(gt.t, q, gt) == pytest.approx(3.0, rel=1e-6)


def test_nees_of_errors_drawn_from_the_covariance_averages_the_dimension():
    gt = _gt(4001)
    rng = np.random.default_rng(0)
    A = rng.normal(size=(15, 15))
    P = A @ A.T * 1e-3 + np.eye(15) * 1e-4
    e = rng.multivariate_normal(np.zeros(15), P, size=gt.t.size)[:, :9]
    q = (Rotation.from_rotvec(-e[:, :3]) * Rotation.from_quat(gt.q)).as_quat()
    nees = nav_nees(gt.t, q, gt.v - e[:, 3:6], gt.p - e[:, 6:9],
                    np.broadcast_to(P, (gt.t.size, 15, 15)), gt)
    assert nees.mean() == pytest.approx(9.0, rel=0.05)
