"""PX4 ULog: the two shared real logs pass the convention checks, and synthetic ULog files written
with pyulog's own writer (an analytic flight in PX4's FRD/NED conventions, into the shared
sample's message formats) read back to the flight they were made from."""

import copy

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from aeroio.errors import LogError
from aeroio.log.checks import check_conventions
from aeroio.readers import detect_format, read_log
from tests.conftest import analytic_log, varying_rotors

EVENTS = "px4/sample_px4_events.ulg"
TRUTH = "px4/sample_logging_tagged_and_default_params.ulg"


@pytest.mark.parametrize("name", [EVENTS, TRUTH])
def test_real_px4_logs_pass_the_convention_checks(shared_data, name):
    path = shared_data / name
    assert detect_format(path) == "px4"
    log = read_log(path)
    rep = check_conventions(log)
    assert rep.passed, rep.problems()
    assert rep.hover_force[2] == pytest.approx(9.81, abs=0.3)  # FRD −9.8 became FLU +9.8
    assert 240 < 1 / np.median(np.diff(log.imu.t)) < 260  # sensor_combined, 250 Hz
    if name == TRUTH:
        assert "simulator's truth" in " ".join(log.conversions) and log.rotors is None
    else:
        assert "not motion capture" in " ".join(log.conversions)
        assert log.rotors.n_motors == 4  # 6 esc slots of which 4 report a speed
        assert 300 < log.rotors.speed.max() < 360  # ~3300 RPM → rad/s


def test_slow_esc_status_is_reported_by_inspect(shared_data, capsys):
    from aeroio.cli import main

    assert main(["inspect", str(shared_data / EVENTS)]) == 0
    out = capsys.readouterr().out
    assert "rotors rate         4.0 Hz" in out and "too slow" in out


def test_gps_reference_is_the_faster_gps_topic(shared_data):
    log = read_log(shared_data / EVENTS, "px4-gps")
    assert log.source == "px4-gps"
    assert 15 < 1 / np.median(np.diff(log.gt.t)) < 25  # vehicle_gps_position 19 Hz, not 1 Hz
    assert "GPS velocity" in " ".join(log.conversions)


NED_ENU = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
FRD = np.diag([1.0, -1.0, -1.0])


def _write_ulog(template, flight, path, *, rpm_scale=1.0, drop=(), esc_slots=6, patch=None):
    """``flight`` (aeroio conventions) as a PX4 log: FRD body, NED world, w-first quaternions,
    µs stamps, RPM — written by pyulog into the template's formats, other topics dropped."""
    from pyulog import ULog

    u = copy.deepcopy(template)
    keep = {"sensor_combined", "esc_status", "vehicle_local_position", "vehicle_attitude"}
    keep -= set(drop)
    u._data_list = [d for d in u.data_list if d.name in keep and d.multi_id == 0]
    t_us = np.round(flight.imu.t * 1e6 + 1e6).astype(np.uint64)
    R_ned_frd = NED_ENU @ Rotation.from_quat(flight.gt.q).as_matrix() @ FRD  # FRD→NED
    q = Rotation.from_matrix(R_ned_frd).as_quat()[:, [3, 0, 1, 2]]
    cols = {
        "sensor_combined": {"timestamp": t_us, "accelerometer_timestamp_relative": 0,
                            **{f"accelerometer_m_s2[{i}]": (flight.imu.acc @ FRD)[:, i]
                               for i in range(3)},
                            **{f"gyro_rad[{i}]": (flight.imu.gyr @ FRD)[:, i] for i in range(3)}},
        "vehicle_attitude": {"timestamp": t_us, "timestamp_sample": t_us,
                             **{f"q[{i}]": q[:, i] for i in range(4)}},
        "vehicle_local_position": {"timestamp": t_us, "timestamp_sample": t_us,
                                   **dict(zip("xyz", (flight.gt.p @ NED_ENU).T, strict=True)),
                                   **dict(zip(("vx", "vy", "vz"), (flight.gt.v @ NED_ENU).T,
                                              strict=True))},
        "esc_status": {"timestamp": t_us, "esc_count": esc_slots,
                       **{f"esc[{i}].esc_rpm": np.round(flight.rotors.speed[:, i] * 60
                                                        / (2 * np.pi) * rpm_scale)
                          for i in range(4)}},
    }
    for topic, fields in (patch or {}).items():
        cols[topic].update(fields)
    for d in u.data_list:
        n = t_us.size
        for k, v in list(d.data.items()):
            want = cols[d.name].get(k, 0)
            d.data[k] = np.broadcast_to(np.asarray(want), (n,)).astype(v.dtype).copy()
    u.write_ulog(str(path))
    back = {d.name: d.data["timestamp"].size for d in ULog(str(path)).data_list}
    assert back == {d.name: t_us.size for d in u.data_list}


@pytest.fixture(scope="module")
def template(shared_data):
    from pyulog import ULog

    return ULog(str(shared_data / EVENTS))


@pytest.fixture(scope="module")
def flight():
    return varying_rotors(analytic_log(duration=12.0, rate=100.0), 1500.0, 200.0, 0.05)


def test_synthetic_ulog_reads_back_to_the_flight_in_aeroio_conventions(tmp_path, template,
                                                                       flight):
    path = tmp_path / "f.ulg"
    _write_ulog(template, flight, path)
    log = read_log(path)
    t0 = 1.0  # the writer's boot offset
    np.testing.assert_allclose(log.imu.t - t0, flight.imu.t, atol=1e-6)
    np.testing.assert_allclose(log.imu.acc, flight.imu.acc, atol=1e-5)
    np.testing.assert_allclose(log.imu.gyr, flight.imu.gyr, atol=1e-5)
    np.testing.assert_allclose(log.gt.p, flight.gt.p, atol=1e-5)
    np.testing.assert_allclose(log.gt.v, flight.gt.v, atol=1e-5)
    dq = Rotation.from_quat(log.gt.q).inv() * Rotation.from_quat(flight.gt.q)
    assert np.max(dq.magnitude()) < 1e-5
    # esc_count 6, slots 4 and 5 never report: four motors, RPM → rad/s within rounding
    assert log.rotors.n_motors == 4
    np.testing.assert_allclose(log.rotors.speed, flight.rotors.speed, atol=0.06)
    assert check_conventions(log).passed


def test_an_accelerometer_sampled_after_the_gyroscope_is_read_at_the_gyroscopes_times(
        tmp_path, template, flight):
    """sensor_combined stamps the accelerometer ``accelerometer_timestamp_relative`` µs after
    the gyroscope: written 5 ms late (the flight's acceleration at t + 5 ms), it reads back
    at t."""
    t = flight.imu.t
    late = np.stack([np.interp(t + 0.005, t, flight.imu.acc[:, i]) for i in range(3)], 1)
    _write_ulog(template, flight, tmp_path / "late.ulg", patch={"sensor_combined": {
        "accelerometer_timestamp_relative": 5000,
        **{f"accelerometer_m_s2[{i}]": (late @ FRD)[:, i] for i in range(3)}}})
    acc = read_log(tmp_path / "late.ulg").imu.acc
    inner = slice(2, -2)
    err = np.abs(acc[inner] - flight.imu.acc[inner]).max()
    shift = np.abs(late[inner] - flight.imu.acc[inner]).max()  # the error of ignoring it
    assert shift > 0.005 and err < 0.1 * shift


def test_synthetic_ulog_without_esc_status_or_reference(tmp_path, template, flight):
    _write_ulog(template, flight, tmp_path / "a.ulg", drop={"esc_status"})
    assert read_log(tmp_path / "a.ulg").rotors is None
    _write_ulog(template, flight, tmp_path / "b.ulg", drop={"vehicle_attitude"})
    with pytest.raises(LogError, match=r"b\.ulg: gt: no reference trajectory"):
        read_log(tmp_path / "b.ulg")
    _write_ulog(template, flight, tmp_path / "c.ulg", drop={"sensor_combined"})
    with pytest.raises(LogError, match=r"c\.ulg: imu: no IMU topic"):
        read_log(tmp_path / "c.ulg")


def test_corrupt_or_truncated_ulog_is_one_line(tmp_path, template, flight):
    path = tmp_path / "f.ulg"
    _write_ulog(template, flight, path)
    raw = path.read_bytes()
    (tmp_path / "junk.ulg").write_bytes(b"not a ulog at all" * 10)
    with pytest.raises(LogError, match=r"junk\.ulg: not a readable ULog file"):
        read_log(tmp_path / "junk.ulg")
    (tmp_path / "cut.ulg").write_bytes(raw[: len(raw) // 3])
    try:  # pyulog reads what a cut file holds; what it holds must still be a checked log
        log = read_log(tmp_path / "cut.ulg")
    except LogError as e:
        assert "cut.ulg" in str(e) and "\n" not in str(e)
    else:
        assert log.duration < 12.0 and check_conventions(log).passed


def test_nan_in_a_ulog_is_named(tmp_path, template, flight):
    acc_y = -flight.imu.acc[:, 1]  # FRD
    acc_y[300] = np.nan
    _write_ulog(template, flight, tmp_path / "n.ulg",
                patch={"sensor_combined": {"accelerometer_m_s2[1]": acc_y}})
    with pytest.raises(LogError, match=r"n\.ulg: imu\.acc\[300\]: non-finite"):
        read_log(tmp_path / "n.ulg")
