"""Betaflight blackbox CSV exports read through the built-in mapping: counts, deg/s and eRPM/100
with the header's pole count, written here from an analytic flight."""

import numpy as np
import pytest

from aeroio.errors import LogError
from aeroio.readers import detect_format, read_log
from aeroio.readers.betaflight import acc_filter_delay, undelayed
from tests.conftest import analytic_log, varying_rotors


def _write(path, flight, *, poles=12, acc_1g=4096, header=True, erpm=True, motors=True,
           acc_lpf=None):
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
        lines += [f'"acc_lpf_hz","{acc_lpf}"'] if acc_lpf is not None else []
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


@pytest.mark.parametrize("header_value, cutoff", [(1000, 10.0), (2500, 25.0)])
def test_the_accelerometer_filter_delay_is_the_biquads_group_delay(header_value, cutoff):
    """(1) against the group delay of the discrete 2nd-order Butterworth low-pass Betaflight runs
    at 1 kHz, computed by scipy at 1 Hz (well below the cutoff)."""
    from scipy.signal import butter, group_delay

    b, a = butter(2, cutoff, fs=1000.0)
    _, samples = group_delay((b, a), w=[1.0], fs=1000.0)
    got = acc_filter_delay({"acc_lpf_hz": str(header_value)}, "x.bbl")
    assert got == pytest.approx(samples[0] / 1000.0, rel=0.01)
    assert acc_filter_delay({}, "x.bbl") is None
    assert acc_filter_delay({"acc_lpf_hz": "0"}, "x.bbl") == 0.0
    with pytest.raises(LogError, match=r"x\.bbl: header value acc_lpf_hz = 'fast'"):
        acc_filter_delay({"acc_lpf_hz": "fast"}, "x.bbl")
    with pytest.raises(LogError, match=r"x\.bbl: header value acc_lpf_hz = '-100' must be ≥ 0"):
        acc_filter_delay({"acc_lpf_hz": "-100"}, "x.bbl")


def test_undelayed_reads_the_accelerometer_later_and_never_across_a_gap():
    t = np.concatenate([np.arange(0, 1, 0.002), np.arange(1.1, 2, 0.002)])  # a 100 ms gap
    acc = np.stack([np.sin(3 * t), np.cos(2 * t), t], axis=1)
    gyr = np.stack([t, -t, 2 * t], axis=1)
    tk, ak, gk = undelayed(t, acc, gyr, 0.009)
    # every sample kept is the signal 9 ms later, to linear interpolation's error (|x''| dt² / 8)
    want = np.stack([np.sin(3 * (tk + 0.009)), np.cos(2 * (tk + 0.009)), tk + 0.009], axis=1)
    np.testing.assert_allclose(ak, want, atol=9 * 0.002**2 / 8 + 1e-12)
    np.testing.assert_array_equal(gk, gyr[np.isin(t, tk)])
    # dropped: the samples whose later instant falls into the gap or past the end, none else
    last = t[t < 1].max()  # the sample before the gap
    want_dropped = ((t > last - 0.009) & (t <= last)) | (t > t[-1] - 0.009)
    np.testing.assert_array_equal(~np.isin(t, tk), want_dropped)
    assert want_dropped.sum() == 10  # 0.990..0.998 and 1.990..1.998
    assert undelayed(t, acc, gyr, 0.0)[1] is acc
    back = t.copy()
    back[10] = back[9]  # a repeated timestamp: left for the log's own check to name
    assert undelayed(back, acc, gyr, 0.009)[0] is back


def test_an_export_with_the_filter_in_its_header_takes_its_delay_out(tmp_path, flight):
    path = tmp_path / "btfl_002.csv"
    _write(path, flight, acc_lpf=2500)
    log = read_log(path)
    tau = np.sqrt(2) / (2 * np.pi * 25.0)
    want = np.stack([np.interp(log.imu.t - 123e-6 + tau, flight.imu.t, flight.imu.acc[:, i])
                     for i in range(3)], axis=1)
    np.testing.assert_allclose(log.imu.acc, want, atol=1e-5)
    assert log.imu.t[-1] <= flight.imu.t[-1] + 123e-6 - tau + 1e-9
    assert any(c.startswith("accSmooth read 9.0 ms later") for c in log.conversions)


def test_an_export_with_a_repeated_time_is_repaired_and_still_undelayed(tmp_path, flight):
    path = tmp_path / "btfl_003.csv"
    _write(path, flight, acc_lpf=1000)
    lines = path.read_text().splitlines()
    row = next(i for i, x in enumerate(lines) if x.startswith("loopIteration")) + 20
    cells = lines[row].split(",")
    cells[1] = lines[row - 1].split(",")[1]  # the time of the row before, repeated
    lines[row] = ",".join(cells)
    path.write_text("\n".join(lines) + "\n")
    log = read_log(path)  # the repeated row is dropped, as the log's repairs say; the delay is
    # still taken out of every sample (the reader applies it after the repairs)
    assert any("duplicate" in r for r in log.repairs), log.repairs
    tau = np.sqrt(2) / (2 * np.pi * 10.0)
    want = np.stack([np.interp(log.imu.t - 123e-6 + tau, flight.imu.t, flight.imu.acc[:, i])
                     for i in range(3)], axis=1)
    np.testing.assert_allclose(log.imu.acc, want, atol=1e-5)
