"""Metric definitions: hand-computed cases and agreement with evo (GPL-3.0, test oracle only)."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from aeroio.eval.metrics import alignment, compute, relative_rmse
from aeroio.log.types import GroundTruth


def _gt(T=30.0, rate=100.0, seed=0):
    t = np.arange(0, T, 1 / rate)
    rng = np.random.default_rng(seed)
    p = np.cumsum(rng.normal(0, 0.02, (t.size, 3)), axis=0)
    v = np.gradient(p, t, axis=0)
    q = Rotation.from_rotvec(np.outer(np.sin(t), [0.1, 0.2, 0.3])).as_quat()
    return GroundTruth(t, p, q, v)


def test_constant_offset_gives_ate_offset_and_zero_rte():
    gt = _gt()
    off = np.array([0.3, -0.4, 1.2])  # |off| = 1.3
    m = compute(gt.t, gt.p + off, gt.v, gt, gt.q)
    assert m.ate == pytest.approx(1.3, abs=1e-12) and m.rte == pytest.approx(0, abs=1e-12)
    assert m.ave == pytest.approx(0, abs=1e-12) and m.att_deg == pytest.approx(0, abs=1e-6)


def test_constant_velocity_bias_gives_rte_bias_times_interval():
    gt = _gt()
    b = np.array([0.0, 0.06, 0.08])  # |b| = 0.1 m/s
    p = gt.p + np.outer(gt.t, b)
    m = compute(gt.t, p, gt.v + b, gt, delta=5.0)
    assert m.rte == pytest.approx(0.1 * 5.0, rel=1e-9)
    assert m.ave == pytest.approx(0.1, rel=1e-12) and m.rve == pytest.approx(0, abs=1e-12)


def test_every_axis_counts():
    gt = _gt()
    for axis in range(3):
        e = np.zeros(3)
        e[axis] = 0.5
        assert compute(gt.t, gt.p + e, gt.v, gt).ate == pytest.approx(0.5)


def test_ground_truth_interpolated_at_estimate_times():
    gt = _gt()
    t = gt.t[10:-10:3] + 0.004
    p = np.stack([np.interp(t, gt.t, gt.p[:, j]) for j in range(3)], axis=1)
    v = np.stack([np.interp(t, gt.t, gt.v[:, j]) for j in range(3)], axis=1)
    assert compute(t, p, v, gt).ate == pytest.approx(0, abs=1e-12)


@pytest.mark.parametrize("kind", ["yaw", "se3"])
def test_alignment_recovers_a_known_transform(kind):
    gt = _gt()
    R = Rotation.from_euler("z", 0.7) if kind == "yaw" else Rotation.from_euler("xyz",
                                                                               [0.2, -0.3, 0.7])
    tr = np.array([1.0, -2.0, 0.5])
    est = R.inv().apply(gt.p - tr)
    Ra, _ = alignment(est, gt.p, kind)
    np.testing.assert_allclose(Ra, R.as_matrix(), atol=1e-9)
    assert compute(gt.t, est, R.inv().apply(gt.v), gt, align=kind).ate < 1e-9


def test_agreement_with_evo():
    from evo.core import metrics as evo_metrics  # installed by the dev extra
    from evo.core.trajectory import PoseTrajectory3D

    gt = _gt(seed=1)
    rng = np.random.default_rng(5)
    p = gt.p + np.cumsum(rng.normal(0, 0.01, gt.p.shape), axis=0)
    v = gt.v + rng.normal(0, 0.1, gt.v.shape)
    ours = compute(gt.t, p, v, gt, delta=5.0)

    def traj(x, q):  # evo wants w-first quaternions
        return PoseTrajectory3D(x, q[:, [3, 0, 1, 2]], gt.t)

    ident = np.tile([0, 0, 0, 1.0], (gt.t.size, 1))
    for ours_abs, ours_rel, est, ref in ((ours.ate, ours.rte, p, gt.p),
                                         (ours.ave, ours.rve, v, gt.v)):
        ape = evo_metrics.APE(evo_metrics.PoseRelation.translation_part)
        ape.process_data((traj(ref, ident), traj(est, ident)))
        assert ours_abs == pytest.approx(ape.get_statistic(evo_metrics.StatisticsType.rmse),
                                         abs=1e-6)
        rpe = evo_metrics.RPE(evo_metrics.PoseRelation.translation_part, delta=500,
                              delta_unit=evo_metrics.Unit.frames, all_pairs=True)
        rpe.process_data((traj(ref, ident), traj(est, ident)))
        assert ours_rel == pytest.approx(rpe.get_statistic(evo_metrics.StatisticsType.rmse),
                                         abs=1e-6)


def test_relative_rmse_needs_the_interval():
    t = np.arange(0, 3, 0.1)
    assert np.isnan(relative_rmse(t, np.zeros((t.size, 3)), np.zeros((t.size, 3)), 5.0))


def test_relative_metrics_default_to_the_papers_5_s_interval():
    """RTE/RVE without an explicit interval use 5 s (paper Sec. IV-A): a constant velocity bias b
    gives RTE = |b|·5 s exactly."""
    gt = _gt()
    b = np.array([0.0, 0.06, 0.08])
    m = compute(gt.t, gt.p + np.outer(gt.t, b), gt.v + b, gt)
    assert m.rte == pytest.approx(0.5, rel=1e-9)


def test_metrics_are_taken_over_the_overlap_with_the_reference():
    """A flight controller's reference that starts late and ends early: the estimate outside
    its span is not scored (an error there must not count) and the rest scores as it is."""
    gt = _gt(T=30.0)
    inner = GroundTruth(*(x[500:2500] for x in (gt.t, gt.p, gt.q, gt.v)))  # 5..25 s
    p = gt.p.copy()
    p[:500] += 100.0  # wild outside the reference's span
    p[2500:] -= 100.0
    p[500:2500] += np.array([0.0, 0.6, 0.8])  # |offset| = 1 inside it
    m = compute(gt.t, p, gt.v, inner, gt.q)
    assert m.ate == pytest.approx(1.0, abs=1e-9) and m.ave == pytest.approx(0, abs=1e-12)


def test_no_overlap_is_one_line():
    from aeroio.errors import AeroioError

    gt = _gt(T=10.0)
    with pytest.raises(AeroioError, match="do not overlap"):
        compute(gt.t + 100.0, gt.p, gt.v, gt)


def test_attitude_error_is_the_rms_angle():
    """Estimate attitudes off the truth by known angles about varying axes: the metric is
    sqrt(mean(angle²)) in degrees, not the mean angle."""
    gt = _gt(T=4.0)
    angles = np.linspace(0.0, 0.3, gt.t.size) ** 2 * 10  # 0 .. 0.9 rad, unevenly spread
    axes = Rotation.from_rotvec(np.outer(gt.t, [0.3, -0.5, 0.8])).apply([1.0, 0.0, 0.0])
    err = Rotation.from_rotvec(axes * angles[:, None])
    q = (err * Rotation.from_quat(gt.q)).as_quat()
    m = compute(gt.t, gt.p, gt.v, gt, q=q)
    assert m.att_deg == pytest.approx(np.degrees(np.sqrt(np.mean(angles**2))), rel=1e-9)
    assert m.att_deg > 1.1 * np.degrees(np.mean(angles))  # the mean angle is another number
