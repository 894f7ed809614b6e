"""ArduPilot DataFlash: small logs written here in the documented binary format (FMT messages,
then 0xA3 0x95 <type> <payload>), read back through pymavlink to the flight they were made
from."""

import struct

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from aeroio.errors import LogError
from aeroio.log.checks import check_conventions
from aeroio.readers import detect_format, read_log
from tests.conftest import analytic_log, varying_rotors

HEAD = b"\xa3\x95"
# name: (type id, format, columns) as ArduPilot 4.x logs them
MESSAGES = {
    "IMU": (10, "QBffffff", "TimeUS,I,GyrX,GyrY,GyrZ,AccX,AccY,AccZ"),
    "ESC": (11, "QBff", "TimeUS,Instance,RPM,RawRPM"),
    "XKF1": (12, "QBccCffffffff", "TimeUS,C,Roll,Pitch,Yaw,VN,VE,VD,dPD,PN,PE,PD,GX"),
    "GPS": (13, "QBBIfffLLf", "TimeUS,I,Status,GMS,Spd,GCrs,VZ,Lat,Lng,Alt"),
    "RCOU": (14, "QHHHHHHHHHHHHHH", "TimeUS," + ",".join(f"C{i}" for i in range(1, 15))),
    "PARM": (15, "QNf", "TimeUS,Name,Value"),
    "MAG": (16, "QBhhh", "TimeUS,I,MagX,MagY,MagZ"),
    "BARO": (17, "QBf", "TimeUS,I,Alt"),
    "ACC": (18, "QBQfff", "TimeUS,I,SampleUS,AccX,AccY,AccZ"),
    "GYR": (19, "QBQfff", "TimeUS,I,SampleUS,GyrX,GyrY,GyrZ"),
}
STRUCT = {"Q": "Q", "B": "B", "f": "f", "c": "h", "C": "H", "I": "I", "L": "i", "H": "H",
          "N": "16s", "h": "h"}
SCALE = {"c": 100, "C": 100, "L": 1e7}


def _fmt_message(type_id, name, fmt, cols):
    length = 3 + struct.calcsize("<" + "".join(STRUCT[c] for c in fmt))
    return HEAD + bytes([128]) + struct.pack("<BB4s16s64s", type_id, length, name.encode(),
                                             fmt.encode(), cols.encode())


def _data_message(name, values):
    type_id, fmt, _ = MESSAGES[name]
    packed = [v.encode() if c == "N" else round(float(v) * SCALE[c]) if c in SCALE
              else (int(v) if c in "QBIH" else round(v) if c == "h" else float(v))
              for c, v in zip(fmt, values, strict=True)]
    return HEAD + bytes([type_id]) + struct.pack("<" + "".join(STRUCT[c] for c in fmt), *packed)


FRD = np.diag([1.0, -1.0, -1.0])
NED_ENU = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
LLA0 = (47.4, 8.5, 420.0)
FIELD = np.array([0.0, 21.0, -43.0])  # µT ENU


def lla(p):
    """WGS84 latitude, longitude (degrees), altitude of ENU offsets p (N, 3) m from LLA0, by the
    meridian and prime-vertical radii (exact to µm over metres)."""
    a, e2 = 6378137.0, 6.69437999014e-3
    phi = np.radians(LLA0[0])
    w = 1 - e2 * np.sin(phi) ** 2
    M, N = a * (1 - e2) / w**1.5, a / np.sqrt(w)
    return (LLA0[0] + np.degrees(p[:, 1] / M), LLA0[1] + np.degrees(p[:, 0] / (N * np.cos(phi))),
            LLA0[2] + p[:, 2])


def write_dataflash(flight, path, *, esc_every=4, skip=(), gps=True, pwm=None, params=None,
                    raw=None):
    """``flight`` (aeroio conventions) as an ArduPilot log: FRD/NED, Euler degrees, µs; ``pwm``
    (N, k) µs at the IMU's times as RCOU C1..Ck every tenth sample (10 Hz), ``params`` as PARM
    messages; ``raw = (i, a)``: the IMU messages only every i-th sample, and the raw samples as
    ArduPilot's IMU_RAW bit logs them: ACC every a-th sample, GYR every sample, stamped
    ``SampleUS`` and logged 1.5 ms later (``TimeUS``)."""
    out = bytearray()
    for name, (tid, fmt, cols) in MESSAGES.items():
        out += _fmt_message(tid, name, fmt, cols)
    for key, value in (params or {}).items():
        out += _data_message("PARM", (1, key, value))
    t_us = np.round(flight.imu.t * 1e6 + 5e6)
    R = NED_ENU @ Rotation.from_quat(flight.gt.q).as_matrix() @ FRD
    ypr = Rotation.from_matrix(R).as_euler("ZYX", degrees=True)
    yaw = np.mod(ypr[:, 0], 360.0)
    p, v = flight.gt.p @ NED_ENU, flight.gt.v @ NED_ENU
    acc, gyr = flight.imu.acc @ FRD, flight.imu.gyr @ FRD
    rpm = flight.rotors.speed * 60 / (2 * np.pi)
    fix = np.column_stack(lla(flight.gt.p))
    mag = Rotation.from_quat(flight.gt.q).inv().apply(FIELD) @ FRD  # body FRD, µT
    baro = flight.gt.p[:, 2] + 3.0
    for k in range(t_us.size):
        if "IMU" not in skip and (raw is None or k % raw[0] == 0):
            out += _data_message("IMU", (t_us[k], 0, *gyr[k], *acc[k]))
            out += _data_message("IMU", (t_us[k], 1, 0, 0, 0, 0, 0, 0))  # a second IMU, ignored
        if raw is not None:
            if k % raw[1] == 0:
                out += _data_message("ACC", (t_us[k] + 1500, 0, t_us[k], *acc[k]))
            out += _data_message("GYR", (t_us[k] + 1500, 0, t_us[k], *gyr[k]))
            out += _data_message("GYR", (t_us[k] + 1500, 1, t_us[k], 0, 0, 0))  # ignored
        if k % esc_every == 0 and "ESC" not in skip:
            for m in range(4):
                out += _data_message("ESC", (t_us[k] + m, m, rpm[k, m], rpm[k, m]))
        if pwm is not None and k % 10 == 0:
            out += _data_message("RCOU", (t_us[k], *pwm[k], *[0] * (14 - pwm.shape[1])))
        if k % 2 == 0 and "XKF1" not in skip:
            out += _data_message("XKF1", (t_us[k], 0, ypr[k, 2], ypr[k, 1], yaw[k], *v[k], 0,
                                          *p[k], 0))
        if gps and k % 20 == 0:
            spd = np.hypot(v[k, 0], v[k, 1])
            crs = np.mod(np.degrees(np.arctan2(v[k, 1], v[k, 0])), 360.0)
            out += _data_message("GPS", (t_us[k], 0, 3, 0, spd, crs, v[k, 2], *fix[k]))
        if k % 5 == 0 and "MAG" not in skip:
            out += _data_message("MAG", (t_us[k], 0, *(mag[k] * 10.0)))  # milligauss
            out += _data_message("BARO", (t_us[k], 0, baro[k]))
    path.write_bytes(bytes(out))


@pytest.fixture(scope="module")
def flight():
    return varying_rotors(analytic_log(duration=10.0, rate=100.0), 1500.0, 200.0, 0.05)


def test_dataflash_log_reads_back_to_the_flight(tmp_path, flight):
    path = tmp_path / "flight.bin"
    write_dataflash(flight, path)
    assert detect_format(path) == "ardupilot"
    log = read_log(path)
    np.testing.assert_allclose(log.imu.t - 5.0, flight.imu.t, atol=1e-6)
    np.testing.assert_allclose(log.imu.acc, flight.imu.acc, atol=1e-5)
    np.testing.assert_allclose(log.imu.gyr, flight.imu.gyr, atol=1e-5)
    k = slice(None, None, 2)
    np.testing.assert_allclose(log.gt.p, flight.gt.p[k], atol=1e-5)
    np.testing.assert_allclose(log.gt.v, flight.gt.v[k], atol=1e-5)
    # Euler angles are logged in centidegrees (Roll, Pitch) and C-scaled yaw: 0.01° resolution
    dq = Rotation.from_quat(log.gt.q).inv() * Rotation.from_quat(flight.gt.q[k])
    assert np.degrees(dq.magnitude()).max() < 0.02
    assert log.rotors.n_motors == 4
    np.testing.assert_allclose(log.rotors.speed, flight.rotors.speed[::4], rtol=2e-3)
    assert "not motion capture" in " ".join(log.conversions)
    assert check_conventions(log).passed


def test_a_slow_imu_message_gives_way_to_the_raw_samples(tmp_path):
    """The default 25 Hz IMU messages, and the raw samples of the IMU_RAW bit (accelerometer at
    400 Hz, gyroscope at 800 Hz): the accelerometer's sample times, its samples, and the
    gyroscope's mean over each accelerometer interval centred on its sample, which for this
    smooth flight is the true rate there (to 3e-8 rad/s; a mean over the interval before the
    sample is 6e-5 off)."""
    flight = analytic_log(duration=3.0, rate=800.0)
    path = tmp_path / "raw.bin"
    write_dataflash(flight, path, esc_every=8, gps=False, skip={"MAG"}, raw=(32, 2))
    log = read_log(path)
    np.testing.assert_allclose(log.imu.t - 5.0, flight.imu.t[::2], atol=1e-6)  # SampleUS
    np.testing.assert_allclose(log.imu.acc, flight.imu.acc[::2], atol=1e-5)
    np.testing.assert_allclose(log.imu.gyr[1:-1], flight.imu.gyr[2:-2:2], atol=1e-5)
    said = " ".join(log.conversions)
    assert "ACC at 400 Hz sets the times, GYR at 800 Hz averaged" in said
    assert check_conventions(log).passed
    write_dataflash(flight, tmp_path / "slow.bin", esc_every=8, gps=False, skip={"MAG"},
                    raw=(32, 10**9))  # one ACC sample: no raw IMU to fall back on
    with pytest.raises(LogError, match=r"slow\.bin: imu: IMU logged at 25\.0 Hz, too slow .*"
                       r"IMU_FAST bit .* IMU_RAW bit"):
        read_log(tmp_path / "slow.bin")


def test_gps_reference_from_speed_course_and_vertical_speed(tmp_path, flight):
    path = tmp_path / "flight.bin"
    write_dataflash(flight, path)
    log = read_log(path, "ardupilot-gps")
    assert log.source == "ardupilot-gps"
    np.testing.assert_allclose(log.gt.v, flight.gt.v[::20][: log.gt.t.size], atol=1e-4)


def test_slow_esc_telemetry_is_bridged_and_missing_pieces_are_named(tmp_path, flight):
    write_dataflash(flight, tmp_path / "slow.bin", esc_every=30)  # 3.3 Hz, gaps of 300 ms
    assert read_log(tmp_path / "slow.bin").rotors.t.size == 34
    write_dataflash(flight, tmp_path / "noesc.bin", skip={"ESC"})
    assert read_log(tmp_path / "noesc.bin").rotors is None
    write_dataflash(flight, tmp_path / "noimu.bin", skip={"IMU"})
    with pytest.raises(LogError, match=r"noimu\.bin: imu: no IMU messages"):
        read_log(tmp_path / "noimu.bin")
    write_dataflash(flight, tmp_path / "noekf.bin", skip={"XKF1"})
    with pytest.raises(LogError, match=r"noekf\.bin: gt: no EKF estimate"):
        read_log(tmp_path / "noekf.bin")
    write_dataflash(flight, tmp_path / "nogps.bin", gps=False)
    with pytest.raises(LogError, match=r"nogps\.bin: GPS: fewer than two GPS messages"):
        read_log(tmp_path / "nogps.bin", "ardupilot-gps")


def test_garbage_and_truncated_dataflash(tmp_path, flight, capsys):
    (tmp_path / "junk.bin").write_bytes(b"\x00\x01garbage" * 100)
    with pytest.raises(LogError, match=r"junk\.bin: not a DataFlash log \(no valid message"):
        read_log(tmp_path / "junk.bin")
    assert capsys.readouterr().out == ""  # DFReader's per-byte complaints are not printed
    write_dataflash(flight, tmp_path / "f.bin")
    raw = (tmp_path / "f.bin").read_bytes()
    (tmp_path / "cut.bin").write_bytes(raw[: len(raw) // 2 + 7])
    log = read_log(tmp_path / "cut.bin")  # what a cut log holds is read and checked
    assert 3.0 < log.duration < 6.0 and check_conventions(log).passed


@pytest.mark.parametrize(("params", "lo", "hi"), [
    ({"MOT_PWM_MIN": 1100.0, "MOT_PWM_MAX": 1900.0, "RC3_MIN": 1000.0, "RC3_MAX": 2000.0},
     1100.0, 1900.0),
    # MOT_PWM_MIN/MAX left at 0: ArduPilot takes the throttle channel's range
    ({"MOT_PWM_MIN": 0.0, "MOT_PWM_MAX": 0.0, "RC3_MIN": 1092.0, "RC3_MAX": 1893.0},
     1092.0, 1893.0),
])
def test_without_esc_telemetry_rcou_gives_the_motor_commands(tmp_path, flight, params, lo, hi):
    """Four motor channels (stopped at 1000 µs, then moving) and a servo at 1500 µs: the motors
    are the leading channels, as fractions of the motors' PWM range."""
    n = flight.imu.t.size
    motors = 1000.0 + np.round(700 * (0.5 + 0.4 * np.sin(0.01 * np.arange(n)[:, None]
                                                          + np.arange(4))))
    motors[:50] = 1000.0  # disarmed at the start
    pwm = np.concatenate([motors, np.full((n, 1), 1500.0)], axis=1)
    write_dataflash(flight, tmp_path / "cmd.bin", skip={"ESC"}, pwm=pwm, params=params)
    log = read_log(tmp_path / "cmd.bin")
    assert log.rotors.command and log.rotors.n_motors == 4
    want = np.clip((motors[::10] - lo) / (hi - lo), 0.0, 1.0)
    np.testing.assert_allclose(log.rotors.speed, want, atol=1e-12)
    assert any(f"RCOU C1..C4 PWM µs over {lo:g}..{hi:g}" in c for c in log.conversions)


def test_magnetometer_barometer_and_gps_read_into_the_aiding_streams(tmp_path, flight):
    path = tmp_path / "flight.bin"
    write_dataflash(flight, path)
    log = read_log(path)
    k = slice(None, None, 5)
    np.testing.assert_allclose(log.mag.t - 5.0, flight.imu.t[k], atol=1e-6)
    body = Rotation.from_quat(flight.gt.q[k]).inv().apply(FIELD)  # FLU, µT
    np.testing.assert_allclose(log.mag.field, body, atol=0.06)  # 1 mG steps
    np.testing.assert_allclose(log.baro.height, flight.gt.p[k, 2] + 3.0, atol=1e-4)
    g = slice(None, None, 20)
    np.testing.assert_allclose(log.gps.p, flight.gt.p[g] - flight.gt.p[0], atol=0.02)
    np.testing.assert_allclose(log.gps.v, flight.gt.v[g], atol=1e-3)
    said = " ".join(log.conversions)
    assert "magnetometer from MAG" in said and "GPS from GPS" in said
