import numpy as np
import pytest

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


def test_flight_intervals_from_spinning_rotors_and_from_the_imu():
    import numpy as np

    from aeroio.log.checks import flight_intervals
    from aeroio.log.types import Rotors
    from tests.conftest import analytic_log

    log = analytic_log(duration=20.0, rate=100.0)
    t = log.imu.t
    spin = np.where((t > 3.0) & (t < 15.0), 1500.0, 0.0)
    spin[(t > 8.0) & (t < 8.5)] = 0.0  # a pause shorter than 1 s is merged
    how, spans = flight_intervals(log.replace(rotors=Rotors(t, np.repeat(spin[:, None], 4, 1))))
    assert how == "rotors spinning" and len(spans) == 1
    assert spans[0][0] == pytest.approx(3.0, abs=0.02) and spans[0][1] == pytest.approx(15.0,
                                                                                        abs=0.02)
    still = log.replace(imu=log.imu.__class__(t, log.imu.acc, np.zeros_like(log.imu.gyr)),
                        rotors=None)
    assert flight_intervals(still) == ("IMU moving", [])


def test_a_slow_reference_is_judged_by_its_attitude_rate_against_the_gyroscope(circle_log):
    """Below 30 Hz (relayed motion capture) the acceleration check cannot resolve the frame: the
    attitude's rate between reference samples must follow the gyroscope, and a gyroscope left
    in FRD (y and z negated) or with x and y swapped fails on the axes it got wrong."""
    from aeroio.log.types import GroundTruth

    g = circle_log.gt
    slow = circle_log.replace(gt=GroundTruth(g.t[::10], g.p[::10], g.q[::10], g.v[::10]))
    rep = check_conventions(slow)  # 20 Hz
    assert rep.passed and rep.accel_correlation is not None, rep.problems()
    np.testing.assert_allclose(rep.rate_correlation, 1.0, atol=1e-3)
    imu = slow.imu
    for gyr, wrong in ((imu.gyr * [1, -1, -1], "yz"), (imu.gyr[:, [1, 0, 2]], "xy")):
        text = " ".join(check_conventions(slow.replace(imu=Imu(imu.t, imu.acc, gyr))).problems())
        for axis in "xyz":
            assert (f"gyroscope disagree on {axis}" in text) == (axis in wrong), text
