"""The reference attitude turned onto the IMU's frame (aeroio.log.align): a known rotation and lag
recovered from synthetic rates, small or ill-determined ones left alone, and the real case (the
Indiflight's March flights) checked against the accelerometer, which the estimate never uses."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from aeroio.geometry import GRAVITY, interp_vectors, slerp_quaternions
from aeroio.log.align import MIN_DEG, align_reference, estimate
from aeroio.log.types import FlightLog, GroundTruth, Imu


def _flight(C: Rotation, lag: float = 0.0, axes=(1.0, 1.0, 1.0), duration: float = 20.0,
            bias=(0.01, -0.02, 0.005), source: str = "blackbox") -> tuple[FlightLog, Rotation]:
    """A tumbling-free flight: body rates a sum of sines on ``axes`` (rad/s), the gyroscope at
    500 Hz with ``bias``, and a reference at 24 Hz whose rigid body is C⁻¹ off the IMU (so that
    (2) recovers it) and whose stamps lag by ``lag`` s. Returns the log and the IMU's true
    attitude at the instants the reference saw."""
    t = np.arange(0.0, duration, 0.002)
    k = np.arange(3)[None, :]
    w = np.asarray(axes) * (np.sin(2 * np.pi * (0.3 + 0.17 * k) * t[:, None] + k)
                            + 0.5 * np.sin(2 * np.pi * (0.9 + 0.11 * k) * t[:, None]))
    R = [Rotation.identity()]
    for i in range(t.size - 1):  # exact strapdown of piecewise-constant rates
        R.append(R[-1] * Rotation.from_rotvec(w[i] * 0.002))
    R = Rotation.concatenate(R)
    q_imu = R.as_quat()
    t_ref = np.arange(0.5, duration - 0.5, 1 / 24.0)
    q_true = slerp_quaternions(t_ref - lag, t, q_imu)
    q_ref = (Rotation.from_quat(q_true) * C.inv()).as_quat()
    f = R.inv().apply(-GRAVITY)
    gt = GroundTruth(t_ref, np.zeros((t_ref.size, 3)), q_ref, np.zeros((t_ref.size, 3)))
    log = FlightLog(name="x", imu=Imu(t, f, w + np.asarray(bias)), gt=gt, source=source)
    return log, Rotation.from_quat(q_true)


def _angle_deg(a: Rotation, b: Rotation) -> np.ndarray:
    return np.degrees((a.inv() * b).magnitude())


@pytest.mark.parametrize("rotvec_deg", [(-5.7, -2.0, -2.5), (3.0, 0.0, 0.0), (0.0, 4.0, 9.0)])
@pytest.mark.parametrize("lag", [0.0, 0.02])
def test_a_known_rotation_and_lag_are_recovered(rotvec_deg, lag):
    C = Rotation.from_rotvec(np.radians(rotvec_deg))
    log, truth = _flight(C, lag)
    found = estimate(log.imu.t, log.imu.gyr, log.gt.t, log.gt.q)
    assert found is not None and found.significant
    assert _angle_deg(Rotation.from_rotvec(found.rotvec), C) < 0.3
    assert found.lag == pytest.approx(lag, abs=0.0051)
    aligned = align_reference(log)
    # (2): the aligned reference is the IMU's attitude
    assert np.max(_angle_deg(Rotation.from_quat(aligned.gt.q), truth)) < 0.3
    assert "turned" in aligned.repairs[-1] and aligned.gt.p is log.gt.p


def test_a_rotation_below_the_threshold_leaves_the_log_as_it_is():
    log, _ = _flight(Rotation.from_rotvec(np.radians([0.6 * MIN_DEG, 0.0, 0.0])))
    found = estimate(log.imu.t, log.imu.gyr, log.gt.t, log.gt.q)
    assert found is not None and not found.significant
    assert found.angle_deg == pytest.approx(0.6 * MIN_DEG, abs=0.2)
    assert align_reference(log) is log


def test_rotation_about_one_axis_alone_does_not_determine_the_others():
    """Turning only about z leaves tilt unobservable from (1): no rotation is applied."""
    log, _ = _flight(Rotation.from_rotvec(np.radians([5.0, 0.0, 0.0])), axes=(0.0, 0.0, 1.0))
    found = estimate(log.imu.t, log.imu.gyr, log.gt.t, log.gt.q)
    assert found is None or not found.significant
    assert align_reference(log) is log


def test_an_estimate_as_reference_and_a_short_one_are_not_aligned():
    C = Rotation.from_rotvec(np.radians([6.0, 0.0, 0.0]))
    log, _ = _flight(C, source="px4")  # the FC's estimate: the IMU's own frame
    assert align_reference(log) is log
    short, _ = _flight(C, duration=3.0)
    assert estimate(short.imu.t, short.imu.gyr, short.gt.t, short.gt.q) is None


def _dead_reckoning_error(log: FlightLog, span: float = 0.5) -> float:
    """m/s: median over the flight of |v(t) + ∫ (R f + g) − v(t + span)|, the reference attitude
    turning the accelerometer into the world — wrong by g·sin(θ) for a rigid body θ off."""
    dt = 0.002
    t = np.arange(log.gt.t[0] + 0.5, log.gt.t[-1] - 0.5, dt)
    R = Rotation.from_quat(slerp_quaternions(t, log.gt.t, log.gt.q))
    a = R.apply(interp_vectors(t, log.imu.t, log.imu.acc)) + GRAVITY
    v = interp_vectors(t, log.gt.t, log.gt.v)
    cum = np.concatenate([np.zeros((1, 3)), np.cumsum(a * dt, axis=0)])
    n = int(span / dt)
    i = np.arange(0, t.size - n, n)
    return float(np.median(np.linalg.norm(v[i] + cum[i + n] - cum[i] - v[i + n], axis=1)))


def test_indiflight_march_rigid_body_is_turned_and_then_agrees_with_the_accelerometer(
        shared_data):
    from aeroio.readers import read_log

    folder = shared_data / "fc" / "indiflight"
    feb = read_log(folder / "iros2024_LOG00231.BFL")
    assert not any("turned" in r for r in feb.repairs)  # 0.6° off: left as it is
    mar = read_log(folder / "iros2024_LOG00258.BFL")
    said = [r for r in mar.repairs if "turned" in r]
    assert len(said) == 1 and "IMU's frame" in said[0]
    raw = mar.replace(gt=GroundTruth(mar.gt.t, mar.gt.p, _unaligned(mar, said[0]), mar.gt.v))
    before, after = _dead_reckoning_error(raw), _dead_reckoning_error(mar)
    assert before > 0.4  # 6.9° of tilt: 1.2 m/s² of gravity over 0.5 s
    assert after < 0.2 and after < before / 3
    assert _dead_reckoning_error(feb) < 0.2


def _unaligned(log: FlightLog, said: str) -> np.ndarray:
    """The reference attitude before (2), from the rotation vector the repair sentence states."""
    inner = said.split("rotation vector ")[1].split("°")[0]
    rv = np.radians([float(x) for x in inner.split(",")])
    return (Rotation.from_quat(log.gt.q) * Rotation.from_rotvec(rv).inv()).as_quat()
