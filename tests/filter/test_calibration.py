"""IMU bias calibration against ground truth, checked on a closed-form rotation."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from aeroio.filter.calibration import bias_residuals, fit_biases, platform_prior
from aeroio.geometry import GRAVITY
from aeroio.log.types import FlightLog, GroundTruth, Imu

B_ACC = np.array([0.12, -0.08, 0.05])
B_GYR = np.array([0.004, -0.002, 0.003])


@pytest.fixture(scope="module")
def rolling():
    """Standing still at the origin and rolling at a constant 2 rad/s from −1 to +1 rad, sampled
    at 1 kHz: the specific force is Rᵀ(−g) exactly, the rate (2, 0, 0) rad/s, plus constant
    biases. The body-frame gravity turns 0.01 rad per 100 Hz interval, so an interval's mean
    force compared with the attitude at its start instead of its middle is off by ~0.1 m/s²."""
    t = np.arange(0.0, 1.0 + 5e-4, 1e-3)
    R = Rotation.from_rotvec(np.outer(-1.0 + 2.0 * t, [1.0, 0.0, 0.0]))
    acc = R.inv().apply(-GRAVITY) + B_ACC
    gyr = np.tile([2.0, 0.0, 0.0], (t.size, 1)) + B_GYR
    zeros = np.zeros((t.size, 3))
    return FlightLog("roll", Imu(t, acc, gyr), gt=GroundTruth(t, zeros, R.as_quat(), zeros))


def test_bias_residuals_recover_constant_biases_while_rotating(rolling):
    ra, rg = bias_residuals(rolling)
    # the interval mean of a force turning at 2 rad/s is shorter than the mid-interval force by
    # 1 − cos(0.01) ≈ 5e-5 of g: 5e-4 m/s², far inside the tolerance
    np.testing.assert_allclose(np.median(ra, axis=0), B_ACC, atol=3e-3)
    np.testing.assert_allclose(np.median(rg, axis=0), B_GYR, atol=1e-6)
    np.testing.assert_allclose(ra, np.broadcast_to(B_ACC, ra.shape), atol=3e-3)


def test_fit_biases_over_two_logs_gives_mean_and_spread(rolling):
    other = rolling.replace(name="roll2", imu=Imu(rolling.imu.t, rolling.imu.acc + [0.02, 0, 0],
                                                  rolling.imu.gyr))
    fit = fit_biases([rolling, other])
    np.testing.assert_allclose(fit["acc_bias"], B_ACC + [0.01, 0, 0], atol=3e-3)
    np.testing.assert_allclose(fit["acc_spread"], [0.01, 0, 0], atol=1e-6)
    np.testing.assert_allclose(fit["gyr_bias"], B_GYR, atol=1e-6)


def test_the_platform_prior_keeps_only_the_biases_the_flights_agree_on():
    """Per axis, a bias whose spread between flights is under half its size is the platform's
    (kept); one that changes more from flight to flight is a turn-on bias (zero), whatever its
    sign."""
    mean = np.array([0.10, -0.10, 0.10])
    spread = np.array([0.04, 0.06, 0.15])  # 0.4, 0.6 and 1.5 times the bias
    fit = {"acc_bias": mean, "acc_spread": spread, "gyr_bias": -mean[::-1],
           "gyr_spread": spread[::-1]}
    acc, gyr = platform_prior(fit)
    np.testing.assert_array_equal(acc, [0.10, 0.0, 0.0])
    np.testing.assert_array_equal(gyr, [0.0, 0.0, -0.10])
