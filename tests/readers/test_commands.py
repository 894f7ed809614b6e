"""Motor commands as the rotor input of logs without ESC telemetry: each reader's source of them
(PX4 actuator_motors / actuator_outputs, Betaflight motor[], a CSV mapping) read as fractions of
the ESC range, checked against the log's other topics, the physics and closed forms."""

import numpy as np
import pandas as pd
import pytest

from aeroio.errors import LogError
from aeroio.log.native import read_native, write_native
from aeroio.log.types import Rotors
from aeroio.readers import read_log
from aeroio.readers.base import command_fraction, motor_columns
from tests.conftest import analytic_log
from tests.readers.test_csvmap import MAPPING
from tests.readers.test_csvmap import _write as write_mapped


def test_motor_columns_are_the_leading_channels_that_share_a_stop_and_move():
    t = np.arange(100)
    motors = 900 + (500 + np.arange(4)) * (t[:, None] > 10)  # stopped at 900, then moving
    servo = np.where(t > 5, 1500.0, 0.0)[:, None]  # another stop value: not a motor
    x = np.concatenate([motors, servo, servo], axis=1)
    assert motor_columns(x) == 4
    assert motor_columns(np.full((10, 3), 1000.0)) == 0  # nothing moves: no motors
    np.testing.assert_allclose(command_fraction(np.array([[900.0, 1500.0, 2100.0]]), 1000.0,
                                                2000.0), [[0.0, 0.5, 1.0]])


def test_px4_commands_match_the_pwm_outputs_over_the_logged_range(shared_data):
    """The octocopter logs actuator_motors (fractions) and actuator_outputs (PWM µs over
    PWM_MAIN_MIN..MAX = 1100..1900): the reader's commands are the fractions, and the PWM
    the ESCs got is 1100 + 800 × command (at the 10 Hz logger's sample times)."""
    from pyulog import ULog

    f = shared_data / "fc" / "px4" / "fsyr_cubeorange_octo_gps_log61.ulg"
    log = read_log(f)
    r = log.rotors
    assert r.command and r.n_motors == 8 and log.platform.n_motors == 8
    assert 9 < 1 / np.median(np.diff(r.t)) < 11
    ulog = ULog(str(f), ["actuator_outputs"])
    out = next(d.data for d in ulog.data_list if d.multi_id == 0)
    pwm = np.interp(r.t, out["timestamp"] * 1e-6, out["output[0]"])
    armed = r.speed[:, 0] > 0.05
    assert np.median(np.abs(1100 + 800 * r.speed[armed, 0] - pwm[armed])) < 15.0
    assert any("motor commands from actuator_motors" in c for c in log.conversions)


def test_px4_falls_back_to_the_pwm_outputs_with_their_per_channel_range():
    from aeroio.readers.px4 import _commands

    t = np.arange(50) * 100_000  # 10 Hz, µs
    out = {"timestamp": t}
    for i in range(6):  # four motors stopped at 900 µs, two servos
        out[f"output[{i}]"] = (np.where(t > 1e6, 1200.0 + 100 * i, 900.0) if i < 4
                               else np.full(t.size, 1500.0))
    params = {"PWM_MAIN_MIN1": 1000, "PWM_MAIN_MAX1": 2000, "PWM_MAIN_MIN": 1075,
              "PWM_MAIN_MAX": 1950}  # channel 1 its own range, the others the global one
    t_s, u, said = _commands({"actuator_outputs": out}, params)
    assert u.shape == (50, 4) and "output[0..3]" in said
    np.testing.assert_allclose(t_s, t * 1e-6)
    np.testing.assert_allclose(u[-1], [(1200 - 1000) / 1000, *((1200 + 100 * np.arange(1, 4)
                                                               - 1075) / 875)])
    assert np.all(u[:10] == 0)


def test_betaflight_motor_outputs_are_the_thrust(shared_data):
    """A Betaflight 4.2 blackbox without eRPM: motor[] over the header's motorOutput range;
    in flight their mean square follows the body-z specific force (thrust ∝ ω², ω ∝ the
    command)."""
    from scipy.signal import butter, sosfiltfilt

    log = read_log(shared_data / "fc" / "betaflight" / "gimbalghost_bf429_gps_btfl_001.bbl")
    r = log.rotors
    assert r.command and r.n_motors == 4 and r.speed.min() >= 0 and r.speed.max() <= 1
    assert any("motorOutput = 158,2047 from the log's header" in c for c in log.conversions)
    fs = 1 / np.median(np.diff(log.imu.t))
    thrust = sosfiltfilt(butter(2, 2.0, fs=fs, output="sos"), log.imu.acc[:, 2])
    u2 = np.interp(log.imu.t, r.t, np.mean(r.speed**2, axis=1))
    flying = u2 > 0.02
    assert np.corrcoef(u2[flying], thrust[flying])[0, 1] > 0.6


def test_mapped_commands_and_their_range(tmp_path):
    src = analytic_log(duration=3.0)
    csv, mapping = write_mapped(tmp_path, src)
    df = pd.read_csv(csv)
    for j in range(4):  # PWM µs in the rows of the rotor packets
        df[f"m{j + 1}"] = np.where(df[f"m{j + 1}"].notna(), 1250.0 + 100 * j, np.nan)
    df.to_csv(csv, index=False)
    mapping.write_text(MAPPING.replace('speed = ["m1", "m2", "m3", "m4"]\nunit = "rpm"',
                                       'command = ["m1", "m2", "m3", "m4"]\n'
                                       'command_range = [1000, 2000]'))
    log = read_log(csv, mapping=mapping)
    assert log.rotors.command
    np.testing.assert_allclose(log.rotors.speed[0], [0.25, 0.35, 0.45, 0.55])
    mapping.write_text(MAPPING.replace('unit = "rpm"', 'command = ["m1"]'))
    with pytest.raises(LogError, match=r"\[rotors\]: needs one of 'speed'"):
        read_log(csv, mapping=mapping)
    mapping.write_text(MAPPING.replace('speed = ["m1", "m2", "m3", "m4"]\nunit = "rpm"',
                                       'command = ["m1", "m2", "m3", "m4"]\n'
                                       'command_range = [2000, 1000]'))
    with pytest.raises(LogError, match="command_range full"):
        read_log(csv, mapping=mapping)


def test_commands_above_full_are_a_unit_error_and_the_kind_survives_a_file(tmp_path):
    src = analytic_log(duration=2.0)
    n = src.rotors.t.size
    with pytest.raises(LogError, match=r"rotors\.speed\[0\]: motor command 1500 above full"):
        src.replace(rotors=Rotors(src.rotors.t, np.full((n, 4), 1500.0), command=True))
    log = src.replace(rotors=Rotors(src.rotors.t, np.full((n, 4), 0.5), command=True))
    back = read_native(write_native(log, tmp_path / "c.h5"))
    assert back.rotors.command and not back.rotors.collective
    np.testing.assert_array_equal(back.rotors.speed, log.rotors.speed)


def test_crazyflie_commands_follow_its_measured_rotor_speeds(shared_data):
    """The benchmark logs both: each motor's command m*_thrust (format crazyflie-cmd) moves with
    the speed its ESC reports (eRPM), as a command must."""
    f = shared_data / "fc" / "crazyflie" / "train_square_20251017_run1.parquet"
    cmd, speed = read_log(f, "crazyflie-cmd"), read_log(f)
    assert cmd.rotors.command and not speed.rotors.command and cmd.source == "crazyflie"
    assert 0.1 < cmd.rotors.speed.min() and cmd.rotors.speed.max() <= 1.0
    np.testing.assert_array_equal(cmd.rotors.t, speed.rotors.t)
    for i in range(4):
        assert np.corrcoef(cmd.rotors.speed[:, i], speed.rotors.speed[:, i])[0, 1] > 0.6
    assert "motor commands: m1..m4_thrust" in " ".join(cmd.conversions)
