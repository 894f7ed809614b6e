import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from aeroio.errors import LogError
from aeroio.geometry import slerp_quaternions
from aeroio.log.resample import resample, uniform_grid
from aeroio.log.types import FlightLog, GroundTruth, Imu, Rotors


def test_grid_clipped_to_common_span_and_linear_exact():
    t_imu = np.sort(np.random.default_rng(0).uniform(0, 10, 4000))
    t_rot = np.arange(0.5, 9.5, 0.013)
    lin = lambda t: np.stack([2 * t + 1, -t, 0.5 * t], axis=1)  # noqa: E731
    log = FlightLog("x", Imu(t_imu, lin(t_imu), lin(t_imu)),
                    rotors=Rotors(t_rot, np.abs(lin(t_rot))[:, :2] + 10))
    u = resample(log, 100.0)
    assert u.imu.t[0] == pytest.approx(0.5) and u.imu.t[-1] <= t_rot[-1] + 1e-12
    np.testing.assert_allclose(np.diff(u.imu.t), 0.01, atol=1e-9)
    np.testing.assert_allclose(u.imu.acc, lin(u.imu.t), atol=1e-9)
    assert u.rotors.t is not None and np.array_equal(u.rotors.t, u.imu.t)


@pytest.mark.parametrize("delay", [0.048, 0.1])
def test_a_rotor_delay_takes_each_rotor_sample_that_much_earlier(delay):
    """Telemetry stamped ``delay`` late: on the grid, the rotor value at τ is the one stamped
    τ + delay (np.interp of the stamps, an independent interpolation), and the grid ends where
    the advanced telemetry does."""
    t_imu = np.arange(0.0, 5.0, 1 / 504)
    t_rot = np.arange(0.0, 5.0, 1 / 480) + 1e-4
    w = np.stack([1000 + 300 * np.sin(3 * t_rot), 1200 + 100 * np.cos(7 * t_rot)], axis=1)
    log = FlightLog("x", Imu(t_imu, np.zeros((t_imu.size, 3)), np.zeros((t_imu.size, 3))),
                    rotors=Rotors(t_rot, w))
    u = resample(log, 100.0, rotor_delay=delay)
    assert u.imu.t[0] == pytest.approx(0.0) and u.imu.t[-1] == pytest.approx(
        t_rot[-1] - delay, abs=0.01)
    for k in range(2):
        np.testing.assert_allclose(u.rotors.speed[:, k],
                                   np.interp(u.imu.t + delay, t_rot, w[:, k]), atol=1e-9)


def test_slerp_matches_constant_rate_rotation():
    # constant rate about a tilted axis: R(t) = Exp(w t); slerp between samples is exact
    axis = np.array([1.0, 2.0, -0.5]) / np.linalg.norm([1.0, 2.0, -0.5])
    t = np.arange(0, 2, 0.1)
    q = Rotation.from_rotvec(np.outer(t, 1.3 * axis)).as_quat()
    t_new = np.linspace(0, 1.9, 77)
    expect = Rotation.from_rotvec(np.outer(t_new, 1.3 * axis))
    got = Rotation.from_quat(slerp_quaternions(t_new, t, q))
    assert np.max((expect.inv() * got).magnitude()) < 1e-9


def test_resample_gt_and_errors():
    t = np.arange(0, 1, 0.01)
    log = FlightLog("x", Imu(t, np.zeros((100, 3)), np.zeros((100, 3))),
                    gt=GroundTruth(t + 2, np.zeros((100, 3)), np.tile([0, 0, 0, 1.0], (100, 1)),
                                   np.zeros((100, 3))))
    with pytest.raises(LogError, match="do not overlap"):
        resample(log)
    with pytest.raises(LogError, match="positive"):
        resample(log, -1)
    assert uniform_grid(0.0, 1.0, 10.0).size == 11
