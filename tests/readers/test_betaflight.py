"""Betaflight blackbox CSV exports read through the built-in mapping: counts, deg/s and eRPM/100
with the header's pole count, written here from an analytic flight."""

import numpy as np
import pytest

from aeroio.errors import LogError
from aeroio.readers import detect_format, read_log
from tests.conftest import analytic_log, varying_rotors


def _write(path, flight, *, poles=12, acc_1g=4096, header=True, erpm=True, motors=True):
    rpm = flight.rotors.speed * 60 / (2 * np.pi)
    cols = ["loopIteration", "time (us)", *[f"gyroADC[{i}]" for i in range(3)],
            *[f"accSmooth[{i}]" for i in range(3)]]
    data = [np.arange(flight.imu.t.size), np.round(flight.imu.t * 1e6 + 123),
            *np.degrees(flight.imu.gyr).T, *(flight.imu.acc / 9.80665 * acc_1g).T]
    if motors:  # DShot values 158..2047, each motor its own constant
        cols += [f"motor[{i}]" for i in range(4)]
        data += [np.full(flight.imu.t.size, 400.0 + 300 * i) for i in range(4)]
    if erpm:
        cols += [f"eRPM[{i}]" for i in range(4)]
        data += [*(rpm * (poles / 2) / 100).T]
    lines = []
    if header:  # Blackbox Explorer's export: the log header as "key","value" rows
        lines += ['"Product","Blackbox flight data recorder by Nicholas Sherlock"',
                  f'"motor_poles","{poles}"', f'"acc_1G","{acc_1g}"',
                  '"motorOutput","158,2047"']
    lines.append(",".join(cols))
    lines += [",".join(f"{x:.6f}" for x in row) for row in np.array(data).T]
    path.write_text("\n".join(lines) + "\n")


@pytest.fixture(scope="module")
def flight():
    return varying_rotors(analytic_log(duration=6.0, rate=500.0), 2500.0, 300.0, 0.01)


def test_explorer_export_reads_back_in_si_units(tmp_path, flight):
    path = tmp_path / "btfl_001.csv"
    _write(path, flight)
    assert detect_format(path) == "betaflight"
    log = read_log(path)
    np.testing.assert_allclose(log.imu.t, flight.imu.t + 123e-6, atol=1e-9)
    np.testing.assert_allclose(log.imu.acc, flight.imu.acc, atol=1e-5)
    np.testing.assert_allclose(log.imu.gyr, flight.imu.gyr, atol=1e-7)
    np.testing.assert_allclose(log.rotors.speed, flight.rotors.speed, rtol=1e-6)
    assert log.gt is None and log.source == "betaflight"
    assert "motor_poles = 12 from the log's header" in log.conversions


def test_decoder_export_without_header_uses_stated_defaults(tmp_path, flight):
    path = tmp_path / "decoded.csv"
    _write(path, flight, poles=14, acc_1g=2048, header=False)
    log = read_log(path)
    np.testing.assert_allclose(log.rotors.speed, flight.rotors.speed, rtol=1e-6)
    assert "motor_poles not in the log's header: assumed 14" in log.conversions


def test_betaflight_without_rpm_reads_the_motor_commands_and_says_so(tmp_path, flight):
    _write(tmp_path / "a.csv", flight, erpm=False)
    log = read_log(tmp_path / "a.csv")
    assert log.rotors.command
    want = (400.0 + 300 * np.arange(4) - 158) / (2047 - 158)  # over the header's motorOutput
    np.testing.assert_allclose(log.rotors.speed, np.tile(want, (flight.imu.t.size, 1)),
                               rtol=1e-9)
    assert any(c.startswith("no rotor speeds (no eRPM") for c in log.conversions)
    assert any("motorOutput = 158,2047 from the log's header" in c for c in log.conversions)


def test_betaflight_without_rpm_or_motors_reads_imu_only_and_says_so(tmp_path, flight):
    _write(tmp_path / "a.csv", flight, erpm=False, motors=False)
    log = read_log(tmp_path / "a.csv")
    assert log.rotors is None
    assert any(c.endswith(": IMU only") for c in log.conversions)
    np.testing.assert_allclose(log.imu.gyr, flight.imu.gyr, atol=1e-7)


def test_betaflight_with_bad_header_is_one_line(tmp_path, flight):
    _write(tmp_path / "b.csv", flight)
    text = (tmp_path / "b.csv").read_text().replace('"motor_poles","12"', '"motor_poles","x"')
    (tmp_path / "b.csv").write_text(text)
    with pytest.raises(LogError, match=r"b\.csv: header value motor_poles = 'x'"):
        read_log(tmp_path / "b.csv")
