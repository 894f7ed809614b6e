"""Starts from the reference levelled by the accelerometer at rest (aeroio.filter.init): a tilted
reference attitude is replaced by gravity's direction with the reference's heading kept; a
moving or turning start is left as the reference gives it; `aeroio run`'s start does it."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from aeroio.filter.config import FilterConfig
from aeroio.filter.init import REST_SPAN, from_ground_truth, level_at_rest
from aeroio.filter.pipeline import OdometryOptions, initial_state
from aeroio.geometry import GRAVITY, heading
from aeroio.log.types import FlightLog, GroundTruth, Imu


def _resting(tilt_err_deg=(2.0, -1.5, 0.0), yaw_deg=37.0, speed=0.0, spin=0.0,
             duration=2.0) -> tuple[FlightLog, Rotation]:
    """A vehicle resting at a true attitude (roll 4°, pitch −3°, yaw ``yaw_deg``) whose
    accelerometer measures gravity exactly (with vibration), and a reference attitude off by
    ``tilt_err_deg`` (roll, pitch, yaw; body frame). ``speed`` m/s drifts the reference's
    position; ``spin`` rad/s adds a gyro oscillation."""
    t = np.arange(0.0, duration, 0.002)
    true = Rotation.from_euler("ZYX", [yaw_deg, -3.0, 4.0], degrees=True)
    rng = np.random.default_rng(0)
    acc = np.tile(true.inv().apply(-GRAVITY), (t.size, 1)) + 0.5 * np.sin(
        2 * np.pi * 120.0 * t)[:, None] * np.array([1.0, -1.0, 0.5])
    gyr = 0.002 * rng.normal(size=(t.size, 3)) + spin * np.sin(2 * np.pi * 2.0 * t)[:, None]
    ref = true * Rotation.from_euler("xyz", tilt_err_deg, degrees=True)
    v = np.tile([speed, 0.0, 0.0], (t.size, 1))
    gt = GroundTruth(t, v * t[:, None], np.tile(ref.as_quat(), (t.size, 1)), v)
    return FlightLog(name="rest", imu=Imu(t, acc, gyr), gt=gt, source="blackbox"), true


def _up(q: np.ndarray) -> np.ndarray:
    """World up in the body frame."""
    return Rotation.from_quat(q).inv().apply([0.0, 0.0, 1.0])


def _deg(a: Rotation, b: Rotation) -> float:
    return float(np.degrees((a.inv() * b).magnitude()))


@pytest.mark.parametrize("yaw_deg", [37.0, -170.0, 89.0])
def test_a_start_at_rest_takes_gravity_for_roll_and_pitch_and_keeps_the_heading(yaw_deg):
    log, true = _resting(yaw_deg=yaw_deg)
    raw = from_ground_truth(log)
    lev = from_ground_truth(log, level=True)
    assert _deg(Rotation.from_quat(raw.q), true) > 2.0
    # gravity gives roll and pitch exactly (body up is the truth's), the heading is the
    # reference's (whose tilt error moves its ZYX yaw by a tenth of a degree)
    np.testing.assert_allclose(_up(lev.q), _up(true.as_quat()), atol=1e-12)
    assert heading(lev.q[None])[0] == pytest.approx(heading(raw.q[None])[0], abs=1e-9)
    assert _deg(Rotation.from_quat(lev.q), true) < 0.2
    np.testing.assert_array_equal(lev.v, raw.v)
    np.testing.assert_array_equal(lev.p, raw.p)
    assert "accelerometer at rest" in lev.how


def test_a_reference_heading_error_is_kept_not_invented():
    log, true = _resting(tilt_err_deg=(0.0, 0.0, 5.0))
    lev = from_ground_truth(log, level=True)
    assert float(np.degrees(heading(lev.q[None])[0] - heading(true.as_quat()[None])[0])) \
        == pytest.approx(5.0, abs=0.05)


@pytest.mark.parametrize("kw", [dict(speed=0.5), dict(spin=1.0), dict(duration=0.3)])
def test_a_moving_turning_or_short_start_is_left_as_the_reference_gives_it(kw):
    log, _ = _resting(**kw)
    init = from_ground_truth(log)
    assert level_at_rest(log, init) is init


def test_aeroio_runs_start_levels_as_its_filter_settings_say():
    log, true = _resting()
    on = initial_state(log, OdometryOptions(), log.t0, FilterConfig())
    off = initial_state(log, OdometryOptions(), log.t0, FilterConfig(level_at_rest=False))
    np.testing.assert_allclose(_up(on.q), _up(true.as_quat()), atol=1e-12)
    assert _deg(Rotation.from_quat(off.q), true) > 2.0
    assert REST_SPAN < log.duration


def test_indiflight_starts_are_levelled_to_the_accelerometer(shared_data):
    """On the shared test flight LOG00271 the reference's start disagrees with gravity by 1.8°
    (0.3 m/s²); levelled, the mean specific force over the rest is gravity's direction."""
    from aeroio.readers import read_log

    log = read_log(shared_data / "fc" / "indiflight" / "iros2024_LOG00271.BFL")
    raw, lev = from_ground_truth(log), from_ground_truth(log, level=True)
    sel = (log.imu.t >= raw.t) & (log.imu.t <= raw.t + REST_SPAN)
    f = log.imu.acc[sel].mean(axis=0)
    f /= np.linalg.norm(f)

    def off(q):
        return float(np.degrees(np.arccos(np.clip(f @ _up(q), -1, 1))))

    assert off(raw.q) > 1.5 and off(lev.q) < 0.01


@pytest.mark.parametrize("yaw", [0.0, 1.2, -2.9])
def test_a_static_start_takes_tilt_from_gravity_the_yaw_given_and_starts_after_its_window(yaw):
    """``static_start`` over the first second of a vehicle at rest: roll and pitch from the mean
    specific force (gravity's direction, whatever the true heading), the heading as given, the
    gyroscope's mean as its bias, at rest at the given position, at the window's last sample
    (the samples before it were used to align, not filtered)."""
    from aeroio.filter.init import static_start

    log, true = _resting(duration=2.0)
    init = static_start(log, duration=1.0, yaw=yaw, p=np.array([1.0, 2.0, 3.0]))
    t = log.imu.t
    assert init.t == t[t <= t[0] + 1.0][-1]
    assert float(heading(init.q[None])[0]) == pytest.approx(yaw, abs=1e-9)
    np.testing.assert_allclose(_up(init.q), true.inv().apply([0.0, 0.0, 1.0]), atol=1e-3)
    np.testing.assert_allclose(init.bg, log.imu.gyr[t <= t[0] + 1.0].mean(axis=0))
    np.testing.assert_array_equal(init.v, 0.0)
    np.testing.assert_array_equal(init.p, [1.0, 2.0, 3.0])
