"""The real flight-controller logs as users bring them: the Crazyflie benchmark's parquet, PX4 and
ArduPilot logs too slow for odometry, logger dropouts, and what inspect recommends."""

import numpy as np
import pytest

from aeroio.cli import main
from aeroio.errors import LogError
from aeroio.geometry import G0
from aeroio.readers import read_log
from tests.conftest import fc_logs


def test_every_crazyflie_run_reads_with_body_specific_force(shared_data):
    for f, log in fc_logs(shared_data, "crazyflie", "*.parquet", 16, "crazyflie"):
        # the estimator's world acceleration with gravity turned into the body frame: thrust
        # along +z about g (these runs fly gently around a hover), small sideways (with the
        # world-frame columns as read, x and y would carry the tilt's share of gravity)
        med = np.median(log.imu.acc, axis=0)
        assert abs(med[2] - G0) < 1.5 and np.all(np.abs(med[:2]) < 0.5), (f.name, med)
        r = log.rotors.speed
        assert 1000 < np.median(r) < 2500 and r.max() < 5000, f.name  # spikes replaced
        assert np.linalg.norm(log.gt.v, axis=1).max() < 6.0, f.name  # mocap glitches dropped


@pytest.mark.parametrize(("name", "rate", "hint"), [
    ("px4/auterion_fmuv3_uavcan_escrpm_lowrate.ulg", "9.6 Hz", "SDLOG_PROFILE"),
    ("ardupilot/beast_copter_log_0038.bin", "25.0 Hz", "IMU_RAW"),
    ("ardupilot/beast_copter_log_0039.bin", "25.0 Hz", "IMU_FAST"),
])
def test_an_imu_too_slow_for_odometry_is_refused_naming_rate_and_parameter(shared_data, capsys,
                                                                          name, rate, hint):
    f = shared_data / "fc" / name
    with pytest.raises(LogError) as e:
        read_log(f)
    msg = str(e.value)
    assert "\n" not in msg and str(f) in msg and rate in msg and hint in msg
    assert main(["inspect", str(f)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and rate in err[0]


def test_a_px4_logger_dropout_is_bridged_and_said(shared_data):
    f = shared_data / "fc" / "px4" / "meng_fmuv4_indoor_vision_offboard.ulg"
    log = read_log(f)
    said = " ".join(log.repairs)
    assert "logger dropouts (longest 320 ms) bridged" in said
    assert "split the log into 2 parts" in said  # the 0.5 s gap is beyond the bridge
    # with the default IMU limit of a research log nothing is bridged: the longest part is read
    from aeroio.log.clean import GapPolicy

    short = read_log(f, policy=GapPolicy())
    assert short.duration < log.duration
    assert np.diff(short.imu.t).max() <= GapPolicy().imu


@pytest.mark.parametrize(("name", "model"), [
    ("indiflight/iros2024_LOG00230.BFL", "aiio-indiflight"),
    ("crazyflie/train_square_20251017_run1.parquet", "aiio-crazyflie"),
    ("px4/fsyr_cubeorange_octo_gps_log61.ulg", "airio-sim"),
    ("px4/ascend_cubeorange_quad_climb_gps.ulg", "airio-sim"),
    ("px4/auterion_x500_v6c_stabilized_nogps.ulg", "airio-sim"),
    ("px4/meng_fmuv4_indoor_vision_offboard.ulg", "airio-sim"),
    ("betaflight/gimbalghost_bf429_gps_btfl_001.bbl", "airio-sim"),
    ("betaflight/hedlesschkn_LOG00001.BFL", "airio-sim"),
])
def test_inspect_passes_every_fast_fc_log_and_recommends_a_model(shared_data, capsys, name,
                                                                 model):
    code = main(["inspect", str(shared_data / "fc" / name)])
    out = capsys.readouterr().out
    assert code == 0, out
    lines = out.splitlines()
    assert lines[-1].startswith(f"recommended model: {model} ")
    for stream in ("imu", "rotors", "gt", "mag", "baro", "gps"):  # absent ones said too
        assert any(line.startswith(f"  {stream} ") for line in lines), stream
    if model == "airio-sim":  # no ESC telemetry in these: the motor commands, said as such
        assert any(line.startswith("  motor command ") for line in lines), out
        assert "motor commands, no rotor speeds" in lines[-1]


def test_run_writes_one_output_set_per_part_of_a_split_log(shared_data, tmp_path, capsys):
    """The indoor PX4 flight has a 0.5 s logger gap beyond the 0.4 s bridge: run says so and
    writes NAME.seg1.* and NAME.seg2.*, each part scored against its own reference."""
    from aeroio.readers import read_parts

    f = shared_data / "fc" / "px4" / "meng_fmuv4_indoor_vision_offboard.ulg"
    parts = read_parts(f)
    assert [p.name for p in parts] == [f"{f.stem}.seg1", f"{f.stem}.seg2"]
    assert parts[0].imu.t[-1] < parts[1].imu.t[0] - 0.4
    assert all(p.gt is not None and np.diff(p.imu.t).max() <= 0.4 for p in parts)
    assert main(["run", str(f), "-m", "airio-sim", "-o", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "split the log into 2 parts" in out and out.count("AVE") == 2
    for k in (1, 2):
        assert (tmp_path / f"{f.stem}.seg{k}.tum").exists()
    # a log in one piece is read as read_log reads it
    one = shared_data / "fc" / "px4" / "ascend_cubeorange_quad_climb_gps.ulg"
    (log,) = read_parts(one)
    assert log.name == one.stem and log.duration == read_log(one).duration


def test_every_indiflight_log_passes_the_checks_and_a_flipped_gyro_fails(shared_data):
    """Relayed 16–24 Hz mocap is judged on its attitude rate against the gyroscope (its twice
    differentiated position disagrees with the IMU in throws even on correct logs); an axis
    flipped by a reader still fails."""
    import re

    from aeroio.cli.logs import latency_line
    from aeroio.log.checks import check_conventions
    from aeroio.log.types import Imu

    for f, log in fc_logs(shared_data, "indiflight", "*.BFL", 21, "betaflight"):
        rep = check_conventions(log)
        assert rep.passed, (f.name, rep.problems())
        assert rep.rate_correlation is not None and np.all(rep.rate_correlation > 0.6), f.name
        # its omega telemetry comes ~48 ms late (docs/results.md); February's flights, at
        # nearly constant thrust, do not show it
        if f.name[-7:-4] in ("257", "264", "272"):
            m = re.search(r"(\d+\.\d) ms: the rotor telemetry lags the IMU .*rotor_delay = "
                          r"0\.0[45]\d", line := latency_line(log))
            assert m and 42 <= float(m[1]) <= 55, (f.name, line)
        elif f.name[-7:-4] == "230":
            assert "not resolved" in latency_line(log), f.name
    flip = np.diag([1.0, -1.0, 1.0])
    bad = log.replace(imu=Imu(log.imu.t, log.imu.acc @ flip, log.imu.gyr @ flip))
    rep = check_conventions(bad)
    assert not rep.passed and rep.rate_correlation[1] < -0.5
    assert any("attitude rate and gyroscope disagree on y" in p for p in rep.problems())


@pytest.mark.parametrize("name", ["fsyr_cubeorange_octo_gps_log61.ulg",
                                  "ascend_cubeorange_quad_climb_gps.ulg"])
def test_px4_aiding_sensors_agree_with_the_autopilots_own_estimate(shared_data, name):
    """The magnetometer, barometer and GPS of real PX4 logs, checked against PX4's estimate
    (which fused them): GPS positions differ from its local position by a constant (the
    datums), GPS velocity matches it, the field's magnitude is the Earth's and its direction in
    the world stays put, the barometer follows the height."""
    from scipy.spatial.transform import Rotation

    from aeroio.readers import read_log

    log = read_log(shared_data / "fc" / "px4" / name)
    g, gt = log.gps, log.gt
    inside = (g.t >= gt.t[0]) & (g.t <= gt.t[-1])
    p_fc, _, v_fc = gt.at(g.t[inside])
    d = g.p[inside] - p_fc
    assert np.all(d[:, :2].std(axis=0) < 1.5), d.std(axis=0)
    assert np.sqrt(np.mean((g.v[inside] - v_fc) ** 2)) < 0.6
    m = log.mag
    norm = np.linalg.norm(m.field, axis=1)
    assert 20 < np.median(norm) < 70  # µT: the Earth's field, gauss × 100
    w = Rotation.from_quat(gt.at(np.clip(m.t, gt.t[0], gt.t[-1]))[1]).apply(m.field)
    assert np.degrees(np.std(np.arctan2(w[:, 1], w[:, 0]))) < 10  # FRD → FLU right
    assert np.median(w[:, 2]) < 0  # the northern hemisphere: the field points down
    b = log.baro
    h_fc = np.interp(b.t, gt.t, gt.p[:, 2])
    assert np.corrcoef(b.height, h_fc)[0, 1] > 0.9
    assert any("GPS from" in c for c in log.conversions)


def test_betaflight_gps_frames_give_fixes_whose_velocity_their_positions_confirm(shared_data):
    """The blackbox G frames of a real Betaflight 4.2 log: positions from the coordinates
    (1e-7°), velocity from speed (cm/s) and course (0.1°): the positions' own differences agree
    with that velocity, which a wrong unit or axis would break."""
    from aeroio.readers import read_log

    log = read_log(shared_data / "fc" / "betaflight" / "gimbalghost_bf429_gps_btfl_001.bbl")
    g = log.gps
    assert g is not None and 4.0 < 1 / np.median(np.diff(g.t)) < 6.0
    vd = np.gradient(g.p, g.t, axis=0)
    for axis in (0, 1):
        assert np.corrcoef(vd[:, axis], g.v[:, axis])[0, 1] > 0.95
    assert 10 < np.linalg.norm(g.v[:, :2], axis=1).max() < 50  # m/s: a 5-inch racer
    assert np.ptp(g.p[:, 2]) < 100  # m of climb, not dm


@pytest.mark.parametrize("n", [258, 271])  # 271 flies 2.4 m east: the relay scales east
def test_indiflight_gps_frames_are_its_motion_capture_relayed_and_left_out(shared_data, n):
    """Indiflight feeds the motion capture to its GPS input: its G frames follow extPos to
    centimetres per axis (east scaled by cos(latitude), the relay's flat-earth conversion).
    Read as a receiver they would fuse the reference into the estimate scored against it; they
    are left out, and said so."""
    from aeroio.readers import read_log
    from aeroio.readers.blackbox import read_sessions

    f = shared_data / "fc" / "indiflight" / f"iros2024_LOG00{n}.BFL"
    assert read_sessions(f)[0].gps.shape[0] > 10  # the frames are there
    log = read_log(f)
    assert log.gps is None and log.gt is not None
    assert any("motion capture relayed as GPS" in c for c in log.conversions)
