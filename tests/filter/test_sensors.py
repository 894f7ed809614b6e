"""The aiding sensors: each sensor's preparation (calibration, anchoring, averaging, detection)
against values computed here, and what each does to the filter on a simulated flight with the
shipped settings."""

import dataclasses

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from aeroio.errors import AeroioError
from aeroio.filter.config import FilterConfig
from aeroio.filter.kinds import Kind
from aeroio.filter.measurements import Measurements
from aeroio.filter.pipeline import OdometryOptions, run_odometry
from aeroio.filter.sensors import baro, gps, mag, standstill
from aeroio.filter.settings import filter_config
from aeroio.geometry import G0, heading
from aeroio.log.types import Barometer, FlightLog, Gps, Imu, Magnetometer, Rotors
from aeroio.models.inference import Predictor
from aeroio.models.shipped import shipped_checkpoint
from aeroio.sim.simulate import SimConfig, simulate
from aeroio.sim.trajectories import TrajectoryConfig

FIELD = np.array([0.0, 20.0, -44.6])  # µT ENU


def _raw_field(n, rng, hard, soft, motor, load, spread=np.pi):
    """Body fields of ``n`` attitudes (rotations up to ``spread`` rad) through soft iron
    (I + soft), hard iron and a motor term ∝ load, with 0.1 µT noise."""
    R = Rotation.from_rotvec(rng.uniform(-1, 1, (n, 3)) * spread / np.sqrt(3))
    m = R.inv().apply(FIELD) @ (np.eye(3) + soft).T + hard + np.outer(load, motor)
    return m + rng.normal(0, 0.1, m.shape)


def test_calibration_recovers_hard_and_soft_iron_and_the_motor_term():
    rng = np.random.default_rng(0)
    soft = np.array([[0.04, 0.01, 0.0], [0.01, -0.03, 0.02], [0.0, 0.02, 0.02]])
    hard, motor = np.array([12.0, -8.0, 20.0]), np.array([0.5, -0.3, 2.5])
    load = rng.uniform(0.0, 1.6, 4000)
    raw = _raw_field(4000, rng, hard, soft, motor, load)
    cal = mag.fit_calibration(raw, load)
    assert "ellipsoid and motor term" in cal.how
    np.testing.assert_allclose(cal.offset, hard, atol=0.3)
    np.testing.assert_allclose(cal.motor, motor, atol=0.3)
    np.testing.assert_allclose(np.linalg.norm(cal.apply(raw, load), axis=1), 1.0, atol=0.01)
    # the calibrated field is the true one up to scale and a rotation-free map: directions kept
    true_dir = (np.linalg.solve(np.eye(3) + soft, (raw - hard - np.outer(load, motor)).T).T)
    true_dir /= np.linalg.norm(true_dir, axis=1)[:, None]
    got = cal.apply(raw, load)
    got /= np.linalg.norm(got, axis=1)[:, None]
    assert np.degrees(np.arccos(np.clip((got * true_dir).sum(1), -1, 1))).max() < 1.0


def test_a_calibration_file_reads_back_to_the_last_bit_and_bad_ones_are_named(tmp_path):
    """What ``aeroio run`` writes (NAME.mag.json) and ``live --mag-calibration`` reads: every
    value back exactly, so a live session calibrates as the run did; a missing, undecodable,
    foreign or malformed file is one error naming it."""
    rng = np.random.default_rng(2)
    soft = np.array([[0.04, 0.01, 0.0], [0.01, -0.03, 0.02], [0.0, 0.02, 0.02]])
    load = rng.uniform(0.0, 1.6, 2000)
    raw = _raw_field(2000, rng, np.array([12.0, -8.0, 20.0]), soft, np.array([0.5, -0.3, 2.5]),
                     load)
    cal = dataclasses.replace(mag.fit_calibration(raw, load), load_ref=1.7e6 / 3)
    back = mag.MagCalibration.load(cal.save(tmp_path / "v.mag.json"))
    for name in ("offset", "A", "motor"):
        assert np.array_equal(getattr(back, name), getattr(cal, name))
    assert (back.load_ref, back.how, back.residual) == (cal.load_ref, cal.how, cal.residual)
    assert np.array_equal(back.apply(raw, load), cal.apply(raw, load))
    logged = mag.as_logged(raw)  # no residual (NaN) survives too
    assert np.isnan(mag.MagCalibration.load(logged.save(tmp_path / "l.json")).residual)
    good = (tmp_path / "v.mag.json").read_text()
    cases = {"missing.json": None, "garbage.json": "{not json",
             "foreign.json": '{"kind": "filter"}',
             "short.json": good.replace('"offset_uT": [', '"offset_uT": [1.0, '),
             "singular.json": good.replace('"load_ref": ', '"A_per_uT": [[0,0,0],[0,0,0],'
                                                          '[0,0,0]], "load_ref": ')}
    for name, text in cases.items():
        if text is not None:
            (tmp_path / name).write_text(text)
        with pytest.raises(AeroioError, match=name):
            mag.MagCalibration.load(tmp_path / name)


def test_a_field_the_autopilot_calibrated_is_taken_as_logged():
    """Few attitudes (a patch of the sphere) admit an ellipsoid through the patch: the fit
    must not invent hard iron where the logged field already has a constant magnitude."""
    rng = np.random.default_rng(1)
    raw = _raw_field(150, rng, np.zeros(3), np.zeros((3, 3)), np.zeros(3), np.zeros(150),
                     spread=0.6)
    cal = mag.fit_calibration(raw, rng.uniform(0.5, 1.2, 150))
    assert cal.how.startswith("as logged")
    assert np.allclose(cal.offset, 0) and np.allclose(cal.motor, 0)


def test_a_flight_that_only_yaws_fixes_no_offset_along_its_vertical_axis():
    """Body z stays vertical (a flight that only yaws): the body field's z component never
    changes, so hard iron along z cannot be told from the field; it is held at zero there, and
    fitted along x and y, which the yawing turns through every direction."""
    rng = np.random.default_rng(3)
    hard = np.array([6.0, -4.0, 9.0])
    yaw = Rotation.from_euler("z", rng.uniform(-np.pi, np.pi, (3000, 1)))
    raw = yaw.inv().apply(FIELD) + hard + rng.normal(0, 0.1, (3000, 3))
    cal = mag.fit_calibration(raw, None)
    assert abs(cal.offset[2]) < 0.05  # along the principal direction nearest z: held at 0
    np.testing.assert_allclose(cal.offset[:2], hard[:2], atol=0.3)


@pytest.mark.parametrize("psi_deg", [0.0, 75.0, -150.0])
def test_a_start_without_heading_is_turned_to_magnetic_north(psi_deg):
    """A level or tilted vehicle at rest, heading ψ (ENU: 90° is north), its start given with
    heading 0: the magnetometer turns it to ψ; a vertical field (at the magnetic pole) gives
    no heading, and the start stays marked not north."""
    from aeroio.filter.state import InitialState

    tilt = Rotation.from_euler("xy", [4.0, -3.0], degrees=True)
    true = Rotation.from_euler("z", psi_deg, degrees=True) * tilt
    field = np.tile(true.inv().apply(FIELD), (20, 1))
    q0 = (Rotation.from_euler("z", -heading(tilt.as_quat()[None])[0]) * tilt).as_quat()
    init = InitialState(1.0, q0, np.zeros(3), np.zeros(3))
    t = np.linspace(0.6, 1.0, 20)
    out = mag.start_north(init, t, field)
    assert out.north
    err = Rotation.from_quat(out.q) * true.inv()
    assert np.degrees(err.magnitude()) < 1e-6
    pole = np.tile(true.inv().apply([0.0, 0.0, -50.0]), (20, 1))
    assert not mag.start_north(init, t, pole).north


@pytest.mark.parametrize("d_deg", [3.0, 179.0, -179.0, 181.0])
def test_the_heading_residual_is_wrapped_into_a_half_turn(d_deg):
    """World field heading ψ_w, measured field heading ψ_w − d: the residual is d wrapped into
    (−180°, 180°], so that headings either side of south differ by a few degrees, not a turn."""
    R = np.eye(3)
    world = Rotation.from_euler("z", 170.0, degrees=True).apply([1.0, 0.0, -1.0])
    body = Rotation.from_euler("z", -d_deg, degrees=True).apply(world)
    H, r = np.zeros((3, 16)), np.zeros(3)
    mag.observe_heading(R, np.zeros(3), np.zeros(3), np.zeros(3), np.zeros(1), body, world,
                        H, r)
    want = (d_deg + 180.0) % 360.0 - 180.0
    assert np.degrees(r[0]) == pytest.approx(want, abs=1e-9)


@pytest.mark.parametrize("three_axis", [True, False])
def test_disturbed_samples_are_dropped_and_the_world_field_is_the_start_attitudes(three_axis):
    cfg = FilterConfig(mag_3d=three_axis)
    cal = mag.MagCalibration(np.zeros(3), np.eye(3) / np.linalg.norm(FIELD), "given", 0.0)
    q0 = Rotation.from_euler("z", 30, degrees=True).as_quat()
    body = Rotation.from_quat(q0).inv().apply(FIELD)
    u = mag.MagUpdates(cfg, 0.0, q0, cal)
    items = []
    for k in range(200):
        f = body + (np.array([30.0, 0, 0]) if 100 <= k < 110 else 0.0)  # 30 µT disturbance
        items += u.add(k * 0.02, f)
    items += u.close()
    assert u.disturbed == 10
    m_w = items[0][4]
    np.testing.assert_allclose(m_w, FIELD / np.linalg.norm(FIELD), atol=1e-12)
    assert {i[1] for i in items} == {Kind.MAGNETOMETER if three_axis else Kind.HEADING}
    assert len(items) == 38  # 4 s at 10 Hz, less the two intervals all disturbed
    with pytest.raises(AeroioError, match="vertical"):  # no heading at the magnetic pole
        v = mag.MagUpdates(cfg, 0.0, np.array([0, 0, 0, 1.0]), cal)
        for k in range(40):
            v.add(k * 0.02, np.array([0, 0, -np.linalg.norm(FIELD)]))


@pytest.mark.parametrize("three_axis", [True, False])
def test_an_update_averages_unit_directions_not_magnitudes(three_axis):
    """Calibrated samples 8 % strong (inside the gate, a field the calibration misjudged):
    each interval's measurement is the mean of their directions, a unit vector along the body
    field, so the magnitude error does not reach the attitude."""
    cfg = FilterConfig(mag_3d=three_axis)
    cal = mag.MagCalibration(np.zeros(3), 1.08 * np.eye(3) / np.linalg.norm(FIELD), "given", 0.0)
    q0 = Rotation.from_euler("z", -70, degrees=True).as_quat()
    body = Rotation.from_quat(q0).inv().apply(FIELD)
    u = mag.MagUpdates(cfg, 0.0, q0, cal)
    items = [x for k in range(100) for x in u.add(k * 0.02, body)] + u.close()
    assert u.disturbed == 0 and len(items) > 10
    for it in items:
        np.testing.assert_allclose(it[2], body / np.linalg.norm(body), atol=1e-12)


def test_a_block_of_magnetometer_samples_gives_what_they_give_one_by_one():
    """``add_block`` (the offline path) against ``add`` (the streaming one) over samples that
    start before the filter, cross the anchoring half second, carry disturbances and a motor
    term, cut into blocks of every size: the same updates, digit for digit."""
    rng = np.random.default_rng(3)
    n = 400
    t = np.sort(rng.uniform(-0.3, 6.0, n))
    load = rng.uniform(0.2, 1.4, n)
    raw = _raw_field(n, rng, np.array([5.0, -3, 8]), np.zeros((3, 3)),
                     np.array([0.4, 0, 1.5]), load, spread=0.3)
    raw[rng.random(n) < 0.1] += np.array([25.0, 0, 0])  # disturbed
    cal = mag.fit_calibration(raw, load)
    q0 = Rotation.from_euler("z", 40, degrees=True).as_quat()
    one = mag.MagUpdates(FilterConfig(), 0.0, q0, cal)
    want = [x for k in range(n) for x in one.add(t[k], raw[k], load[k])] + one.close()
    cuts = np.sort(rng.choice(np.arange(1, n), 30, replace=False))
    blocks = mag.MagUpdates(FilterConfig(), 0.0, q0, cal)
    got = [x for a, b in zip([0, *cuts], [*cuts, n], strict=True)
           for x in blocks.add_block(t[a:b], raw[a:b], load[a:b])] + blocks.close()
    assert blocks.disturbed == one.disturbed > 0 and len(got) == len(want) > 40
    for g, w in zip(got, want, strict=True):
        assert g[:2] == w[:2]
        for x, y in zip(g[2:], w[2:], strict=True):
            np.testing.assert_array_equal(x, y)


def test_baro_heights_are_taken_about_the_start_and_averaged_per_interval():
    cfg = FilterConfig(baro_rate=10.0)
    t = np.arange(0.0, 2.0, 0.02)
    h = 480.0 + 3.0 * t
    u = baro.BaroUpdates(cfg, 0.51, np.array([0.0, 0.0, 2.0]))
    items = [x for k in range(t.size) for x in u.add(t[k], h[k])] + u.close()
    t_m = np.array([i[0] for i in items])
    z = np.array([i[2][0] for i in items])
    # each interval [0.51 + k/10, 0.51 + (k+1)/10): the mean of its samples' times and heights
    for k in range(t_m.size):
        sel = (t >= 0.51 + k / 10 - 1e-9) & (t < 0.51 + (k + 1) / 10 - 1e-9)
        assert t_m[k] == pytest.approx(t[sel].mean(), abs=1e-12)
    np.testing.assert_allclose(z, 2.0 + 3.0 * (t_m - 0.51), atol=1e-9)
    assert items[0][3][0, 0] == cfg.baro_sigma**2 and items[0][1] == Kind.HEIGHT


@pytest.mark.parametrize("t0", [0.35, 0.05])
def test_gps_positions_are_anchored_at_the_start_and_applied_at_their_instant(t0):
    """Fixes of a vehicle at 2 m/s east, datum 100 m off: every position update is the start
    position plus the motion since the start, at the fix's own instant (its stamp minus the
    receiver's delay), from the fix that completes the datum on; the datum is the fixes'
    position at the start, integrated back along their velocities."""
    cfg = FilterConfig(gps_delay=0.1)
    tf = np.arange(0.2, 3.0, 0.2)  # stamps; instants 0.1, 0.3, ...
    p = np.column_stack([100 + 2.0 * (tf - 0.1), np.full(tf.size, -50.0), np.zeros(tf.size)])
    v = np.tile([2.0, 0.0, 0.0], (tf.size, 1))
    p0 = np.array([1.0, 2.0, 3.0])
    u = gps.GpsUpdates(cfg, t0, p0, outage=(1.0, 2.0))
    items = [x for k in range(tf.size) for x in u.add(tf[k], p[k], v[k])]
    pos = [i for i in items if i[1] == Kind.GPS_POSITION]
    for tau, _, z, _, _ in pos:
        np.testing.assert_allclose(z, p0 + [2.0 * (tau - t0), 0, 0], atol=1e-9)
        assert not 1.0 <= tau < 2.0
    after = tf[tf - 0.1 >= t0 - 1e-9] - 0.1
    after = after[(after < 1.0) | (after >= 2.0)]  # none from the outage, not even the datum's
    assert pos[0][0] == pytest.approx(after[gps.ANCHOR_FIXES - 1])  # the datum's fixes first
    np.testing.assert_allclose(u.datum, [100 + 2.0 * t0, -50.0, 0.0], atol=1e-9)
    assert np.allclose(np.diag(pos[0][3]), [1.0, 1.0, cfg.gps_alt_sigma**2])  # σ as set
    assert len([i for i in items if i[1] == Kind.GPS_VELOCITY]) == len(pos) + 4


def _still_log(duration=6.0, rotor_speed=0.0, command=False, seed=0):
    rng = np.random.default_rng(seed)
    t = np.arange(0.0, duration, 0.005)
    acc = np.tile([0.0, 0.0, G0], (t.size, 1)) + rng.normal(0, 0.05, (t.size, 3))
    gyr = np.array([0.01, -0.02, 0.005]) + rng.normal(0, 0.002, (t.size, 3))
    tr = np.arange(0.0, duration, 0.01)
    return FlightLog("still", Imu(t, acc, gyr), Rotors(tr, np.full((tr.size, 4), rotor_speed),
                                                       command=command))


def test_standstill_gives_zero_velocity_and_the_gyro_bias_on_the_ground_only():
    cfg = FilterConfig()
    log = _still_log()
    m = standstill.measurements(log, cfg, 0.0)
    zv, zr = m.of(Kind.ZERO_VELOCITY), m.of(Kind.ZERO_RATE)
    assert len(zv) == len(zr) == 11  # every 0.5 s window but the one cut by the log's end
    np.testing.assert_allclose(zr.z, np.tile([0.01, -0.02, 0.005], (11, 1)), atol=5e-4)
    np.testing.assert_allclose(zr.Sigma[0], np.eye(3) * cfg.gyr_noise**2 / 0.5)
    for spinning in (_still_log(rotor_speed=800.0), _still_log(rotor_speed=0.3, command=True)):
        assert len(standstill.measurements(spinning, cfg, 0.0)) == 0  # on the ground, idling
    # a streamed log gives the same windows at the same times
    s = standstill.StillUpdates(cfg, 0.0, False)
    items = []
    for k in range(log.imu.t.size):  # in time order, a rotor packet first on a tie
        if k % 2 == 0:
            s.add_rotor(log.rotors.t[k // 2], log.rotors.speed[k // 2])
        items += s.add_imu(log.imu.t[k], log.imu.acc[k], log.imu.gyr[k])
    items += s.close(log.imu.t[-1])
    np.testing.assert_array_equal([i[0] for i in items], m.t)


@pytest.mark.parametrize("what", ["spread", "mean", "rate", "one motor", "one command"])
def test_a_window_is_still_only_inside_every_documented_limit(what):
    """Each limit of :func:`standstill.still` at 0.8 and 1.25 times its value, the others quiet:
    the spread of |specific force| (ACC_STD), its mean's distance from g (ACC_TOL), the largest
    rate (GYR_MAX), and every motor stopped (ROTOR_STOPPED, COMMAND_STOPPED: one turning motor
    is enough to say the vehicle is not standing still)."""
    n = 50
    sign = np.where(np.arange(n) % 2 == 0, 1.0, -1.0)
    stopped = np.zeros((10, 4))

    def window(k):
        acc, gyr, rot, cmd = np.tile([0.0, 0.0, G0], (n, 1)), np.zeros((n, 3)), stopped, False
        if what == "spread":  # |a| alternates g ± d: std d
            acc[:, 2] += sign * k * standstill.ACC_STD
        elif what == "mean":
            acc[:, 2] += k * standstill.ACC_TOL
        elif what == "rate":
            gyr[n // 2, 1] = k * standstill.GYR_MAX
        else:
            cmd = what == "one command"
            rot = stopped.copy()
            rot[:, 2] = k * (standstill.COMMAND_STOPPED if cmd else standstill.ROTOR_STOPPED)
        return standstill.still(acc, gyr, rot, cmd)

    assert window(0.8) and not window(1.25)


def test_standstill_holds_a_landed_vehicle_and_learns_its_gyro_bias():
    log = _still_log(duration=30.0, seed=2)
    from aeroio.filter.init import static_start

    init = static_start(log)
    init = dataclasses.replace(init, bg=np.zeros(3))  # the start did not estimate the bias
    from aeroio.filter.ekf import run_filter

    cfg = FilterConfig()
    res = run_filter(log, standstill.measurements(log, cfg, init.t), init, cfg)
    off = run_filter(log, Measurements.concat([]), init, cfg)
    assert np.abs(res.v[-1]).max() < 0.01 and np.abs(res.p[-1]).max() < 0.05
    assert np.linalg.norm(off.p[-1]) > 1.0  # without it, dead reckoning drifts
    np.testing.assert_allclose(res.bg[-1], [0.01, -0.02, 0.005], atol=1e-3)


@pytest.fixture(scope="module")
def flight():
    cfg = SimConfig(trajectory=TrajectoryConfig(kind="random"), duration=120, seed=11)
    return simulate(cfg)


@pytest.fixture(scope="module")
def shipped():
    ck = shipped_checkpoint()
    return Predictor.from_checkpoint(str(ck)), filter_config(ck)


def _end_errors(log, res):
    _, q, _ = log.gt.at(res.t[-1])
    p = log.gt.at(res.t[-1])[0][0]
    dyaw = np.degrees(np.angle(np.exp(1j * (heading(res.q[-1:]) - heading(q)))))[0]
    return abs(dyaw), abs(res.p[-1, 2] - p[2]), np.linalg.norm(res.p[-1] - p)


def test_magnetometer_and_barometer_hold_heading_and_height(flight, shipped):
    """The shipped model's settings on a 2-minute simulated flight without GPS: heading and
    height drift without the magnetometer and barometer and hold with them."""
    log, _ = flight
    pred, cfg = shipped
    runs = {}
    for name, kw in (("none", dict(gps=False, mag=False, baro=False)), ("mag+baro",
                                                                        dict(gps=False))):
        res, _ = run_odometry(log, OdometryOptions(), dataclasses.replace(cfg, **kw), pred)
        runs[name] = (_end_errors(log, res), res)
    (yaw0, h0, _), _ = runs["none"]
    (yaw1, h1, _), res = runs["mag+baro"]
    assert yaw1 < 3.0 < yaw0 and h1 < 1.0 < h0, runs
    counts = res.sensor_counts()
    assert counts["mag-field"][0] > 1000 and counts["baro"][0] > 1000
    assert "gps-position" not in counts


def test_a_gps_outage_fuses_gps_until_it_and_again_after(flight, shipped):
    from aeroio.eval.outage import outage_errors

    log, _ = flight
    pred, cfg = shipped
    res, _ = run_odometry(log, OdometryOptions(gps_outage=(40.0, 80.0)), cfg, pred)
    g = res.updates[np.isin(res.updates[:, 6], [Kind.GPS_POSITION, Kind.GPS_VELOCITY])]
    tau = g[:, 5]
    assert not np.any((tau >= 40.0) & (tau < 80.0)) and np.any(tau < 40) and np.any(tau >= 80)
    e = outage_errors(res, log, (40.0, 80.0))
    assert e.reference == "ground truth" and e.length == pytest.approx(40.0)
    p_ref = log.gt.at(40.0 + e.elapsed)[0]
    p_est = np.stack([np.interp(40.0 + e.elapsed, res.t, res.p[:, j]) for j in range(3)], 1)
    np.testing.assert_allclose(e.position, np.linalg.norm(p_est - p_ref, axis=1), rtol=1e-9)
    np.testing.assert_array_equal(e.elapsed, [10.0, 30.0, 40.0])
    full, _ = run_odometry(log, OdometryOptions(), cfg, pred)
    inside = (full.t > 45) & (full.t < 80)
    err = np.linalg.norm(res.p - log.gt.at(res.t)[0], axis=1)
    err_full = np.linalg.norm(full.p - log.gt.at(full.t)[0], axis=1)
    assert err[inside].mean() > 2 * err_full[inside].mean()  # the outage is felt ...
    assert err[res.t > 100].mean() < 2 * err_full[full.t > 100].mean() + 0.5  # ... and healed


def test_measurements_pad_each_kind_and_refuse_what_does_not_agree():
    from aeroio.filter.measurements import from_items, item

    m = from_items([item(1.0, Kind.HEIGHT, 3.0, 0.25), item(2.0, Kind.HEIGHT, 4.0, 0.5)], "test")
    np.testing.assert_array_equal(m.z, [[3.0, 0, 0], [4.0, 0, 0]])
    np.testing.assert_array_equal(m.Sigma[1], np.diag([0.5, 1.0, 1.0]))
    assert set(m.kind) == {Kind.HEIGHT}
    with pytest.raises(AeroioError, match="do not agree"):
        Measurements(np.zeros(2), np.zeros((3, 3)), np.zeros((2, 3, 3)), "bad")
    with pytest.raises(AeroioError, match="unknown kind"):
        Measurements(np.zeros(1), np.zeros((1, 3)), np.zeros((1, 3, 3)), "bad",
                     np.array([99]))


def test_aiding_streams_round_trip_the_native_format_and_crop(tmp_path, flight):
    from aeroio.log.native import read_native, write_native

    log, _ = flight
    back = read_native(write_native(log, tmp_path / "f.h5"))
    for name in ("mag", "baro", "gps"):
        a, b = getattr(log, name), getattr(back, name)
        for k in ("t", *a.fields()):
            np.testing.assert_array_equal(getattr(a, k), getattr(b, k))
    part = log.crop(10.0, 10.3)  # the 5 Hz GPS has one fix there: left out, not refused
    assert part.gps is None and part.baro is not None
    assert isinstance(log.mag, Magnetometer) and isinstance(log.baro, Barometer)
    assert isinstance(log.gps, Gps)
    with pytest.raises(AeroioError, match=r"baro\.height"):
        log.replace(baro=Barometer(log.baro.t, np.where(log.baro.t > 5, np.nan,
                                                        log.baro.height)))


def test_a_sensor_the_log_cannot_give_is_left_out_and_said(shipped):
    """At the magnetic pole the field gives no heading: the run goes on without the
    magnetometer and says why; a log with a handful of magnetometer samples takes the field
    as logged (too few to fit a calibration) instead of failing."""
    from aeroio.sim.aiding import AidingConfig

    pred, cfg = shipped
    polar = SimConfig(duration=6, seed=3, sensors=AidingConfig(field=(0.0, 0.0, -55.0)))
    log, _ = simulate(polar)
    res, _ = run_odometry(log, OdometryOptions(), cfg, pred)
    assert any(n.startswith("magnetometer not fused: ") and "vertical" in n for n in res.notes)
    assert "mag-field" not in res.sensor_counts() and "baro" in res.sensor_counts()
    few = log.replace(mag=Magnetometer(log.mag.t[::40], log.mag.field[::40]))
    assert "too few" in mag.calibrate(few).how
