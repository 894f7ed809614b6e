"""The blackbox decoder against hand-encoded frames (an independent little encoder written from the
format's description), and on the real Betaflight and Indiflight logs as their flight controllers
wrote them."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from aeroio.errors import LogError
from aeroio.readers import detect_format, read_log
from aeroio.readers.blackbox import SESSION_MARKER, read_sessions
from tests.conftest import fc_logs


def uvb(x: int) -> bytes:
    """Unsigned variable-byte: 7 bits per byte, least significant first, high bit = more."""
    out = bytearray()
    while True:
        b = x & 0x7F
        x >>= 7
        if x:
            out.append(b | 0x80)
        else:
            out.append(b)
            return bytes(out)


def svb(x: int) -> bytes:
    return uvb((x << 1) ^ (x >> 63) if x < 0 else x << 1)


HEADER = [
    "Data version:2", "I interval:32", "P interval:1", "P ratio:32",
    "Field I name:loopIteration,time,gyroADC[0],gyroADC[1],gyroADC[2],motor[0],motor[1],"
    "motor[2],motor[3]",
    "Field I signed:0,0,1,1,1,0,0,0,0",
    "Field I predictor:0,0,0,0,0,11,5,5,5",
    "Field I encoding:1,1,0,0,0,1,0,0,0",
    "Field P predictor:6,2,1,1,1,1,1,1,1",
    "Field P encoding:9,0,7,7,7,8,8,8,8",
    "motorOutput:100,2000",
]


def header() -> bytes:
    return SESSION_MARKER + b"".join(f"H {h}\n".encode() for h in HEADER)


def i_frame(it: int, t: int, g: tuple[int, int, int], m0: int, m1: int) -> bytes:
    # motor[0] is coded against motorOutput's low value (predictor 11), the others against
    # motor[0] (predictor 5); motors 2 and 3 equal motor 1 here
    return (b"I" + uvb(it) + uvb(t) + b"".join(svb(x) for x in g) + uvb(m0 - 100)
            + 3 * svb(m1 - m0))


def p_frame(dt_change: int, dg: tuple[int, int, int], dm: tuple[int, int]) -> bytes:
    # time: straight-line prediction + signed VB; gyro: TAG2_3S32 with 2-bit fields (selector 0)
    assert all(-2 <= d <= 1 for d in dg)
    lead = ((dg[0] & 3) << 4) | ((dg[1] & 3) << 2) | (dg[2] & 3)
    # motors: TAG8_4S16 v2, two 8-bit fields (selector 0b10 per field), then two zero fields
    sel = 0b10 | (0b10 << 2)
    return (b"P" + svb(dt_change) + bytes([lead]) + bytes([sel, dm[0] & 0xFF, dm[1] & 0xFF]))


def test_hand_encoded_frames_decode_to_their_values(tmp_path):
    data = header() + i_frame(0, 1_000_000, (5, -7, 300), 1200, 1150)
    data += p_frame(0, (1, -2, 0), (3, -4))
    data += p_frame(5, (0, 1, -1), (-1, 2))
    data += b"E\xffEnd of log\x00"
    f = tmp_path / "LOG00001.BFL"
    f.write_bytes(data)
    (s,) = read_sessions(f)
    assert s.corrupt == 0 and s.ended
    m = s.main
    assert m.shape == (3, 9)
    # I frame as coded; P frames: previous + delta; the time by straight-line prediction (two
    # equal times predict the same time, then + 5)
    assert m[0].tolist() == [0, 1_000_000, 5, -7, 300, 1200, 1150, 1150, 1150]
    assert m[1].tolist() == [1, 1_000_000, 6, -9, 300, 1203, 1146, 1150, 1150]
    assert m[2].tolist() == [2, 1_000_005, 6, -8, 299, 1202, 1148, 1150, 1150]


def test_a_corrupt_frame_is_skipped_and_decoding_resumes_at_the_next_intra_frame(tmp_path):
    good = i_frame(0, 1000, (1, 2, 3), 1200, 1200) + p_frame(10, (0, 0, 0), (0, 0))
    junk = b"Pzz\x80\x80\x80\x80\x80\x80"  # a P frame whose varint never ends, then noise
    data = header() + good + junk + i_frame(64, 5000, (4, 5, 6), 1300, 1300) + p_frame(
        10, (1, 1, 1), (1, 1))
    f = tmp_path / "x.bbl"
    f.write_bytes(data)
    (s,) = read_sessions(f)
    assert s.corrupt >= 1
    t = s.column("time")
    assert t.tolist()[:2] == [1000, 1010] and 5000 in t.tolist()
    assert np.all(np.diff(t) > 0)


def test_several_sessions_are_found_and_chosen(tmp_path):
    one = header() + i_frame(0, 1000, (0, 0, 0), 1200, 1200) + p_frame(100, (0, 0, 0), (0, 0))
    two = header() + i_frame(0, 9000, (0, 0, 0), 1200, 1200) + b"".join(
        p_frame(100 if k == 0 else 0, (0, 0, 0), (0, 0)) for k in range(20))
    f = tmp_path / "two.bbl"
    f.write_bytes(one + two)
    s = read_sessions(f)
    assert [x.index for x in s] == [1, 2]
    assert s[1].duration > s[0].duration


def test_not_a_blackbox_file_is_one_line(tmp_path):
    f = tmp_path / "x.bfl"
    f.write_bytes(b"\x00" * 100)
    with pytest.raises(LogError, match="no blackbox header"):
        detect_format(f)
    with pytest.raises(LogError, match="not a blackbox log"):
        read_sessions(f)


# ---------------------------------------------------------------------------------------------
# the real logs


def test_every_indiflight_log_decodes_whole_with_mocap_truth(shared_data):
    for f, log in fc_logs(shared_data, "indiflight", "*.BFL", 21, "betaflight"):
        rate = 1 / np.median(np.diff(log.imu.t))
        assert 500 < rate < 510, (f.name, rate)
        assert log.rotors is not None and log.rotors.n_motors == 4
        assert log.gt is not None and log.duration > 7.5
        assert np.linalg.norm(log.gt.v, axis=1).max() < 15, f.name  # glitches dropped
        assert log.platform.name.startswith("Indiflight")
        assert "corrupt" not in " ".join(log.conversions)
        # output times on the log's own clock: the blackbox time field, in s
        assert log.imu.t[0] > 100


def test_indiflight_gyro_agrees_with_the_mocap_attitude_in_flu(shared_data):
    """The body rate from consecutive mocap attitudes (FRD in NED turned to FLU in ENU by the
    reader) against the mean gyro over the same interval: same axes, same signs, same scale."""
    log = read_log(shared_data / "fc" / "indiflight" / "iros2024_LOG00230.BFL")
    g = log.gt
    rel = (Rotation.from_quat(g.q[:-1]).inv() * Rotation.from_quat(g.q[1:])).as_rotvec()
    rate_mocap = rel / np.diff(g.t)[:, None]
    t = log.imu.t
    cum = np.concatenate([np.zeros((1, 3)), np.cumsum(log.imu.gyr[:-1] * np.diff(t)[:, None],
                                                      axis=0)])
    a, b = np.searchsorted(t, g.t[:-1]), np.searchsorted(t, g.t[1:])
    ok = b > a
    gyro = (cum[b[ok]] - cum[a[ok]]) / (t[b[ok]] - t[a[ok]])[:, None]
    for j in range(3):
        c = np.corrcoef(gyro[:, j], rate_mocap[ok][:, j])[0, 1]
        assert c > 0.9, (j, c)
        scale = np.std(gyro[:, j]) / np.std(rate_mocap[ok][:, j])
        assert 0.8 < scale < 1.2, (j, scale)


def test_betaflight_sessions_and_units(shared_data):
    bbl = shared_data / "fc" / "betaflight" / "gimbalghost_bf429_gps_btfl_001.bbl"
    durations = [round(s.duration) for s in read_sessions(bbl)]
    assert durations == [66, 89, 130]
    log = read_log(bbl)
    assert "session 3 of 3" in log.conversions[0] and "others: 1 (66 s), 2 (89 s)" in \
        log.conversions[0]
    assert read_log(bbl, session=1).duration == pytest.approx(65.9, abs=0.2)
    with pytest.raises(LogError, match="holds 3 session"):
        read_log(bbl, session=4)
    # thrust along body +z in m/s² (acc_1G from the header): in flight the median specific
    # force is up, of the order of g, and larger than the sideways components
    med = np.median(log.imu.acc, axis=0)
    assert 7.0 < med[2] < 15.0 and np.all(np.abs(med[:2]) < med[2] / 2), med
    bfl = shared_data / "fc" / "betaflight" / "hedlesschkn_LOG00001.BFL"
    rotors = read_log(bfl).rotors  # no eRPM: the motor commands, over motorOutput 88..2047
    assert rotors.command and rotors.n_motors == 4 and 0.0 <= rotors.speed.min()


def test_a_unit_suffixed_csv_export_reads(shared_data):
    f = shared_data / "fc" / "betaflight" / "hedlesschkn_LOG00001.01.csv"
    assert detect_format(f) == "betaflight"
    log = read_log(f)
    assert log.imu.t[0] == pytest.approx(45.066148)
    # the first row's gyroADC[2] (deg/s) is -1.00 and accSmooth[2] 1866 counts of 2048 per g
    assert log.imu.gyr[0, 2] == pytest.approx(np.radians(-1.0))
    assert log.imu.acc[0, 2] == pytest.approx(1866 / 2048 * 9.80665, rel=1e-3)


def test_indiflight_accelerometer_is_the_filtered_one_and_dead_reckons_better(shared_data):
    """Over 0.5 s windows of the launch (its first 3 s), the velocity change the reader's
    accelerometer integrates (with the reference's attitude) is nearer the reference's than the
    logged ``accUnfiltered``'s, which aliases rotor vibration (all 21 flights: 0.45 against
    0.67 m/s RMS). Checked on two training flights."""
    from aeroio.readers.betaflight import choose_session

    def error(t, acc, gt):
        _, q, v = gt.at(np.clip(t, gt.t[0], gt.t[-1]))
        dv = (Rotation.from_quat(q).apply(acc) + [0, 0, -9.80665]) * np.gradient(t)[:, None]
        c = np.concatenate([np.zeros((1, 3)), np.cumsum(dv, axis=0)])
        e = []
        for t0 in np.arange(gt.t[0] + 0.5, gt.t[0] + 2.5, 0.1):
            i, j = np.searchsorted(t, [t0, t0 + 0.5])
            e.append(np.sum((c[j] - c[i] - (v[j] - v[i])) ** 2))
        return np.sqrt(np.mean(e))

    for name in ("iros2024_LOG00262.BFL", "iros2024_LOG00264.BFL"):
        f = shared_data / "fc" / "indiflight" / name
        log = read_log(f)
        assert any(c.startswith("accSmooth read 9.0 ms later") for c in log.conversions)
        s, _ = choose_session([x for x in read_sessions(f) if x.main.shape[0] >= 2], None,
                              str(f))
        raw = np.stack([s.column(f"accUnfiltered[{i}]") for i in range(3)], 1) / 2048 * 9.80665
        read, unfiltered = error(log.imu.t, log.imu.acc, log.gt), \
            error(s.column("time") * 1e-6, raw, log.gt)
        assert read < 0.7 * unfiltered, (name, read, unfiltered)


def test_erpm_and_accelerometer_counts_read_in_si_units(tmp_path):
    """A hand-encoded session with accSmooth and eRPM fields (Betaflight's bidirectional-DShot
    telemetry, eRPM/100): rotor speeds are eRPM·100 / (motor_poles/2) · 2π/60 rad/s (70 on a
    14-pole motor: 1000 RPM), the accelerometer counts / acc_1G standard g."""
    fields = (["loopIteration", "time"] + [f"gyroADC[{i}]" for i in range(3)]
              + [f"accSmooth[{i}]" for i in range(3)] + [f"motor[{i}]" for i in range(4)]
              + [f"eRPM[{i}]" for i in range(4)])
    n = len(fields)
    head = ["Data version:2", "I interval:32", "P interval:1", "P ratio:32",
            "Field I name:" + ",".join(fields),
            "Field I signed:" + ",".join(["0", "0"] + ["1"] * 6 + ["0"] * 8),
            "Field I predictor:" + ",".join(["0"] * n),
            "Field I encoding:" + ",".join(["1", "1"] + ["0"] * 6 + ["1"] * 8),
            "Field P predictor:" + ",".join(["6"] + ["1"] * (n - 1)),
            "Field P encoding:" + ",".join(["9"] + ["0"] * (n - 1)),
            "motorOutput:100,2000", "acc_1G:2048", "motor_poles:14",
            "Firmware revision:Betaflight 4.4.0"]
    erpm = [70, 80, 90, 100]
    data = SESSION_MARKER + b"".join(f"H {h}\n".encode() for h in head)
    for k in range(0, 320, 32):  # 1 kHz: an I frame, then 31 P frames 1 ms apart, the rest kept
        data += (b"I" + uvb(k) + uvb(1_000_000 + 1000 * k) + b"".join(svb(x) for x in
                                                                       (0, 0, 0, 0, 0, 2048))
                 + b"".join(uvb(x) for x in (1200, 1200, 1200, 1200, *erpm)))
        data += (b"P" + svb(1000) + bytes(n - 2)) * 31
    f = tmp_path / "LOG00001.BFL"
    f.write_bytes(data + b"E\xffEnd of log\x00")
    log = read_log(f)
    rpm = np.array(erpm) * 100 / 7
    np.testing.assert_allclose(log.rotors.speed, np.broadcast_to(rpm * 2 * np.pi / 60,
                                                                 log.rotors.speed.shape))
    np.testing.assert_allclose(log.imu.acc[:, 2], 9.80665)
    assert log.rotors.speed.shape[0] >= 300 and not log.rotors.command
