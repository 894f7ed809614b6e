import numpy as np

from aeroio.log.checks import check_conventions
from aeroio.log.types import Imu, Rotors


def test_consistent_flight_passes(circle_log):
    rep = check_conventions(circle_log)
    assert rep.passed, rep.problems()
    np.testing.assert_allclose(rep.accel_correlation, 1.0, atol=1e-3)


def test_level_flight_judged_by_offset_on_unexcited_axis():
    from tests.conftest import analytic_log

    rep = check_conventions(analytic_log(heave=0.0))
    assert np.isnan(rep.accel_correlation[2]) and rep.passed, rep.problems()
    flat = analytic_log(heave=0.0)
    imu = flat.imu
    bad = check_conventions(flat.replace(imu=Imu(imu.t, imu.acc * [1, 1, -1], imu.gyr)))
    assert any("differ by" in p for p in bad.problems())


def test_upside_down_imu_fails(circle_log):
    """An IMU left in forward-right-down (a reader that forgot the conversion) must fail."""
    flip = np.diag([1.0, -1.0, -1.0])
    imu = circle_log.imu
    rep = check_conventions(circle_log.replace(imu=Imu(imu.t, imu.acc @ flip, imu.gyr @ flip)))
    assert not rep.passed
    text = " ".join(rep.problems())
    assert "specific force on body z" in text and "disagree on y" in text


def test_swapped_axes_fail(circle_log):
    imu = circle_log.imu
    rep = check_conventions(circle_log.replace(imu=Imu(imu.t, imu.acc[:, [2, 1, 0]], imu.gyr)))
    text = " ".join(rep.problems())
    assert "specific force on body z" in text and "disagree on z" in text


def test_rotor_units_wrong_fail(circle_log):
    r = circle_log.rotors
    rpm = check_conventions(circle_log.replace(rotors=Rotors(r.t, r.speed * 60 / (2 * np.pi))))
    assert any("rotor speeds" in p for p in rpm.problems())
    krpm = check_conventions(circle_log.replace(rotors=Rotors(r.t, r.speed / 1e4)))
    assert not krpm.passed
