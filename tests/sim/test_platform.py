"""fit-platform: a platform identified from a simulated log recovers the simulator's
parameters; the fitted platform's simulated IMU spectrum matches held-out real flights; the
platform file round-trips and drives `simulate --platform`."""

import dataclasses
import json

import numpy as np
import pytest

from aeroio.errors import AeroioError
from aeroio.sim.identify import fit_platform, spectrum_match
from aeroio.sim.params import get_preset
from aeroio.sim.platform import PlatformModel, load_platform
from aeroio.sim.sensors import GtConfig, ImuConfig, RotorConfig
from aeroio.sim.simulate import SimConfig, simulate, with_platform
from aeroio.sim.trajectories import TrajectoryConfig

TRUE = SimConfig(platform="dido", duration=60.0, seed=5,
                 imu=ImuConfig(rate=400.0, acc_noise=0.02, gyr_noise=2e-3, acc_vibration=0.5,
                               gyr_vibration=0.03),
                 rotors=RotorConfig(rate=100.0, drop_prob=0.05, burst_rate=0.0),
                 gt=GtConfig(rate=100.0, pos_noise=0.002))


@pytest.fixture(scope="module")
def fitted():
    log, _ = simulate(TRUE)
    return log, fit_platform([log], base="dido")


def _hover_std(rho, vib, rate):
    return np.sqrt(rho**2 * rate + vib**2)  # white density over the band plus vibration


def test_a_platform_fitted_from_a_simulated_log_recovers_the_simulator(fitted):
    _, m = fitted
    t = TRUE.imu
    assert m.imu.rate == 400.0 and m.rotors.rate == 100.0 and m.gt.rate == 100.0
    # the noise at hover (white plus vibration) within 10 %; its split between the two terms is
    # poorly conditioned over one flight's narrow rotor-speed range
    for rho, vib, rho0, vib0 in ((m.imu.acc_noise, m.imu.acc_vibration, t.acc_noise,
                                  t.acc_vibration),
                                 (m.imu.gyr_noise, m.imu.gyr_vibration, t.gyr_noise,
                                  t.gyr_vibration)):
        assert _hover_std(rho, vib, 400) == pytest.approx(_hover_std(rho0, vib0, 400), rel=0.1)
    assert m.rotors.erpm_step / m.rotors.pole_pairs == pytest.approx(
        TRUE.rotors.erpm_step / TRUE.rotors.pole_pairs, rel=1e-3)
    assert m.rotors.drop_prob == pytest.approx(0.05, abs=0.015)
    assert m.gt.pos_noise == pytest.approx(0.002, rel=0.2)
    assert m.aero.alpha == pytest.approx(get_preset("dido").aero.alpha, rel=0.05)
    assert 0.1 < m.imu.acc_bias0 < 0.3  # three draws of σ 0.1 plus nothing systematic
    # a circle at constant thrust cannot show the telemetry's latency: the default is kept
    assert m.fit["rotor_latency_ms"] == ["flat"] and "rotor telemetry latency" in m.fit[
        "not_identified"]


def test_the_fitted_platform_reproduces_the_imu_spectrum(fitted, tmp_path):
    log, m = fitted
    path = m.save(tmp_path / "p.toml")
    sim, _ = simulate(with_platform(SimConfig(platform=str(path), duration=60.0, seed=11)))
    _, _, _, db = spectrum_match([log], sim)
    assert db < 3.0
    # a platform with ten times the vibration does not
    loud = dataclasses.replace(m, imu=dataclasses.replace(m.imu, acc_vibration=5.0))
    sim2, _ = simulate(with_platform(SimConfig(platform=str(loud.save(tmp_path / "q.toml")),
                                               duration=30.0, seed=11)))
    assert spectrum_match([log], sim2)[3] > 10.0


def test_platform_file_round_trip_and_errors(fitted, tmp_path):
    _, m = fitted
    back = PlatformModel.load(m.save(tmp_path / "p.toml"))
    assert back.imu == m.imu and back.rotors == m.rotors and back.gt == m.gt
    assert back.aero == m.aero and back.omega_max == m.omega_max
    quad, model = load_platform(str(tmp_path / "p.toml"))
    assert quad.c_T == pytest.approx(m.aero.alpha * get_preset("dido").mass)
    assert model is not None and load_platform("dido")[1] is None
    (tmp_path / "bad.toml").write_text('base = "dido"\n[imu]\nwobble = 1\n')
    with pytest.raises(AeroioError, match=r"bad\.toml: .*wobble"):
        PlatformModel.load(tmp_path / "bad.toml")
    with pytest.raises(AeroioError, match="platform file not found"):
        load_platform(str(tmp_path / "none.toml"))


def test_fit_platform_and_simulate_through_the_cli(tmp_path, sim_files, capsys):
    from aeroio.cli import main
    from aeroio.readers import read_log

    out = tmp_path / "quad.toml"
    assert main(["fit-platform", str(sim_files / "f0.h5"), str(sim_files / "f1.h5"), "-o",
                 str(out)]) == 0
    text = capsys.readouterr().out
    assert "m/s²/√Hz" in text and "IMU spectrum" in text and "not identified" in text
    assert out.with_suffix(".spectrum.png").exists()
    assert "routes" in text and out.with_suffix(".routes.npz").exists()  # the logs' paths
    assert PlatformModel.load(out).randomise.routes == str(out.with_suffix(".routes.npz"))
    assert main(["simulate", "-o", str(tmp_path / "f.h5"), "--platform", str(out),
                 "--duration", "5"]) == 0
    log = read_log(tmp_path / "f.h5")
    assert 1 / np.median(np.diff(log.imu.t)) == pytest.approx(PlatformModel.load(out).imu.rate,
                                                             rel=1e-6)
    # --first: the training part of flights split in time, nothing after it
    whole = sum(read_log(sim_files / f).duration for f in ("f0.h5", "f1.h5"))
    assert main(["fit-platform", str(sim_files / "f0.h5"), str(sim_files / "f1.h5"), "-o",
                 str(out), "--first", "0.5", "--no-check"]) == 0
    assert "the first 50 % of each" in capsys.readouterr().out
    fitted = PlatformModel.load(out)
    assert fitted.fit["seconds"] == pytest.approx(whole / 2, abs=0.05)
    # --beyond: the simulated envelope as a multiple of the logs' top speed and acceleration
    assert main(["fit-platform", str(sim_files / "f0.h5"), str(sim_files / "f1.h5"), "-o",
                 str(out), "--first", "0.5", "--no-check", "--beyond", "2.8"]) == 0
    env = PlatformModel.load(out).randomise
    assert env.beyond == 2.8 and fitted.randomise.beyond == 1.25
    assert env.speed_max == fitted.randomise.speed_max
    assert env.top_accel == pytest.approx(2.8 * fitted.randomise.accel_max)
    assert f"within {env.top_accel:.1f} m/s²" in capsys.readouterr().out
    assert main(["fit-platform", str(sim_files / "f0.h5"), "-o", str(out), "--beyond",
                 "0.5"]) == 2


@pytest.mark.shared_data
def test_blackbird_platform_matches_a_held_out_flight(shared_data):
    """Fitted on clover train, the simulated IMU spectrum is within 3 dB of clover test's."""
    from aeroio.readers import read_log

    root = shared_data / "blackbird/clover/yawForward/maxSpeed5p0"
    m = fit_platform([read_log(root / "train")], base="blackbird")
    import tempfile
    from pathlib import Path

    with tempfile.TemporaryDirectory() as d:
        path = m.save(Path(d) / "bb.toml")
        sim, _ = simulate(with_platform(SimConfig(platform=str(path), duration=60.0, seed=3)))
    assert spectrum_match([read_log(root / "test")], sim)[3] < 3.0


def test_a_collective_platform_simulates_collective_telemetry(fitted, tmp_path):
    _, m = fitted
    coll = dataclasses.replace(m, rotors=dataclasses.replace(m.rotors, collective=True))
    cfg = with_platform(SimConfig(platform=str(coll.save(tmp_path / "c.toml")), duration=5.0))
    log, truth = simulate(cfg)
    assert log.rotors.collective
    w = log.rotors.speed
    np.testing.assert_allclose(w, w[:, :1].repeat(4, axis=1))
    # the collective column keeps Σωᵢ²: the truth's mean square speed
    w_true = np.sqrt(np.mean(truth.state[:, 13:17] ** 2, axis=1))
    assert np.median(w[:, 0]) == pytest.approx(np.median(w_true), rel=0.01)


def test_the_thrust_acceleration_relation_is_identified_and_simulated(tmp_path):
    """A platform whose IMU reads 0.5 m/s² high on body z. Over one flight's narrow rotor-speed
    band the offset and α trade off, but their relation a_z = 4αω² + b is what a network learns:
    the fit reproduces it, and the platform it writes simulates it."""
    cfg = dataclasses.replace(TRUE, duration=40.0,
                              imu=dataclasses.replace(TRUE.imu, acc_offset=(0.0, 0.0, 0.5),
                                                      acc_bias0=0.0))
    log, _ = simulate(cfg)
    w2 = float(np.median(np.mean(log.rotors.speed**2, axis=1)))
    alpha = get_preset("dido").aero.alpha

    def relation(m):
        return 4 * m.aero.alpha * w2 + m.force_offset[2] + m.imu.acc_offset[2]

    m = fit_platform([log], base="dido")
    assert relation(m) == pytest.approx(4 * alpha * w2 + 0.5, abs=0.25)  # drag and motion
    assert m.imu.acc_offset[2] == pytest.approx(0.5, abs=0.1)  # the sensor's, not the vehicle's
    # the same flight without the offset (its turn-on bias zeroed too) fits 0.5 m/s² lower
    plain = dataclasses.replace(cfg, imu=dataclasses.replace(cfg.imu, acc_offset=(0, 0, 0)))
    assert relation(m) - relation(fit_platform([simulate(plain)[0]], base="dido")) == \
        pytest.approx(0.5, abs=0.05)
    sim, _ = simulate(with_platform(SimConfig(platform=str(m.save(tmp_path / "o.toml")),
                                              duration=40.0, seed=2)))
    assert relation(fit_platform([sim], base="dido")) == pytest.approx(relation(m), abs=0.2)


def test_domain_randomisation_spreads_each_flight_as_the_file_says(fitted, tmp_path):
    from aeroio.sim.platform import Randomisation

    log, fit = fitted
    top = np.percentile(np.linalg.norm(log.gt.v, axis=1), 99.5)
    assert fit.randomise.speed_max == pytest.approx(top, abs=0.01)  # the logs' envelope
    assert fit.draw(np.random.default_rng(0))[0] == fit.aero  # off unless the file sets it
    m = dataclasses.replace(fit, randomise=dataclasses.replace(
        fit.randomise, drag=0.25, alpha=0.05, acc_offset=0.1, noise=0.3, latency=0.01,
        force_offset=0.5))
    m = PlatformModel.load(m.save(tmp_path / "spread.toml"))  # as the file says
    rng = np.random.default_rng(0)
    draws = [m.draw(rng) for _ in range(400)]
    for name, spread in (("k1", m.randomise.drag), ("alpha", m.randomise.alpha)):
        ratio = np.log([getattr(d.aero, name) / getattr(m.aero, name) for d in draws])
        assert ratio.mean() == pytest.approx(0.0, abs=0.03)
        assert ratio.std() == pytest.approx(spread, rel=0.15)
    off = np.array([d.imu.acc_offset for d in draws]) - np.asarray(m.imu.acc_offset)
    assert off.std(axis=0) == pytest.approx([m.randomise.acc_offset] * 3, rel=0.15)
    force = np.array([d.force_offset for d in draws]) - np.asarray(m.force_offset)
    assert np.abs(force.mean(axis=0)).max() < 0.08
    assert force.std(axis=0) == pytest.approx([m.randomise.force_offset] * 3, rel=0.15)
    lat = np.array([d.rotors.latency for d in draws])
    # uniform within ± the spread, below zero too (an IMU that lags the telemetry)
    assert lat.min() >= m.rotors.latency - m.randomise.latency - 1e-12
    assert lat.max() <= m.rotors.latency + m.randomise.latency + 1e-12
    assert lat.min() < 0 < lat.max()
    still = dataclasses.replace(m, randomise=Randomisation(drag=0, alpha=0, acc_offset=0,
                                                           noise=0, latency=0))
    aero, imu, rotors, force_offset = still.draw(rng)  # no spread: the fitted values
    assert aero == m.aero and imu == m.imu and rotors == m.rotors
    assert force_offset == m.force_offset
    with pytest.raises(AeroioError, match=r"randomise\.drag must be a number ≥ 0"):
        Randomisation(drag=-1)


def test_a_data_set_of_a_platform_covers_its_envelope_and_records_each_flight(fitted,
                                                                              tmp_path):
    from aeroio.sim.dataset import DatasetConfig, flight_configs

    _, fit = fitted
    # a fast platform (the logs reached 8 m/s) with randomised aerodynamics
    m = dataclasses.replace(fit, randomise=dataclasses.replace(fit.randomise, speed_max=8.0,
                                                               drag=0.25, force_offset=0.5))
    path = str(m.save(tmp_path / "p.toml"))
    cfg = DatasetConfig(n_flights=12, duration=5.0, seed=3, platforms=(path,),
                        trajectories=("circle", "random"))
    flights = flight_configs(cfg)
    speeds = [s.trajectory.top_speed for _, s in flights]
    assert m.randomise.top_speed == 10.0
    assert min(speeds) >= 1.0 and max(speeds) <= 10.0
    assert max(speeds) > 8.0  # beyond what the logs flew
    assert len({s.aero.k1 for _, s in flights}) == 12  # every flight its own aerodynamics
    assert [s for _, s in flight_configs(cfg)] == [s for _, s in flights]  # reproducible
    again = SimConfig.from_dict(json.loads(flights[0][1].to_json()))
    assert again == flights[0][1]  # the manifest reproduces the flight
    first = flights[0][1]
    quad = load_platform(path, first.aero, first.force_offset)[0]
    assert quad.c_T == pytest.approx(first.aero.alpha * get_preset("dido").mass)
    assert len({s.force_offset for _, s in flights}) == 12  # and its own force offset
    assert quad.force_offset == first.force_offset != m.force_offset
    # which the flight flies: nearly hovering, its thrust and offset carry g
    _, truth = simulate(dataclasses.replace(first, duration=4.0, trajectory=TrajectoryConfig(
        kind="circle", max_speed=0.2)))
    w = np.sqrt(np.mean(truth.state[-1000:, 13:17] ** 2))
    assert 4 * first.aero.alpha * w**2 + first.force_offset[2] == pytest.approx(9.81, abs=0.15)
    # a slow platform keeps the generic speed range (what transferred on DIDO)
    slow = dataclasses.replace(fit, randomise=dataclasses.replace(fit.randomise, speed_max=1.9))
    assert slow.randomise.top_speed == 6.0


def test_the_noise_shape_of_the_logs_is_identified_and_simulated(tmp_path):
    """A frame resonance (×3 amplitude around 30 Hz) in a simulated IMU's x axis, and a z axis
    10 dB quieter than x and y, are found by fit-platform, per axis, and reproduced by its
    platform; white noise of the same variance is not."""
    freq = tuple(float(f) for f in np.linspace(0, 200, 81))
    bump = [float(1 + 2 * np.exp(-((f - 30) / 4) ** 2)) for f in freq]
    flat = [1.0] * len(freq)
    quiet = [10 ** (-10 / 20)] * len(freq)
    true = dataclasses.replace(TRUE, duration=40.0, imu=dataclasses.replace(
        TRUE.imu, shape_freq=freq, acc_shape=tuple(bump + flat + quiet),
        gyr_shape=tuple(bump + flat + quiet)))
    log, _ = simulate(true)
    m = fit_platform([log], base="dido")
    f, g = np.array(m.imu.shape_freq), np.reshape(m.imu.acc_shape, (3, -1))
    band = (f > 60) & (f < 180)
    peak, level = g[0, np.abs(f - 30) < 2].mean(), g[:, band].mean(axis=1)
    assert peak / level[0] == pytest.approx(3.0, rel=0.2)
    assert 20 * np.log10(level[2] / level[1]) == pytest.approx(-10.0, abs=1.0)
    assert level[0] == pytest.approx(level[1], rel=0.1)
    assert np.mean(g[:, f >= 6] ** 2) == pytest.approx(1.0, rel=1e-3)  # variance kept
    shaped = simulate(with_platform(SimConfig(platform=str(m.save(tmp_path / "s.toml")),
                                              duration=40.0, seed=12)))[0]
    white = dataclasses.replace(m, imu=dataclasses.replace(m.imu, acc_shape=(), gyr_shape=()))
    plain = simulate(with_platform(SimConfig(platform=str(white.save(tmp_path / "w.toml")),
                                             duration=40.0, seed=12)))[0]
    assert spectrum_match([log], shaped)[3] < 1.5 < spectrum_match([log], plain)[3]
    with pytest.raises(AeroioError, match="one value ≥ 0 per increasing shape_freq"):
        ImuConfig(shape_freq=(0.0, 10.0), acc_shape=(1.0,))
    with pytest.raises(AeroioError, match="three runs of them"):
        ImuConfig(shape_freq=(0.0, 10.0), acc_shape=(1.0,) * 4)


def _yaw_forward(offset: float | None, speed: float = 4.0, seed: int = 0) -> SimConfig:

    return SimConfig(platform="blackbird", duration=30.0, seed=seed,
                     trajectory=TrajectoryConfig(kind="eight", max_speed=speed, size=4.0,
                                                 heading_offset=offset))


@pytest.mark.parametrize("offset", [82.0, -30.0])
def test_a_heading_locked_to_the_velocity_is_identified(offset):
    from aeroio.sim.identify import heading_lock

    found, r = heading_lock([simulate(_yaw_forward(offset))[0]])
    assert r > 0.95 and found == pytest.approx(offset, abs=2.0)
    free, r_free = heading_lock([simulate(_yaw_forward(None))[0]])  # the slow yaw oscillation
    assert free is None and r_free < 0.7
    slow = _yaw_forward(offset, speed=0.8)  # nothing fast enough to tell
    assert heading_lock([simulate(slow)[0]]) == (None, 0.0)


def test_the_envelope_heading_and_acceleration_reach_the_data_set(fitted, tmp_path):
    from aeroio.sim.dataset import DatasetConfig, flight_configs
    from aeroio.sim.platform import Randomisation

    log, m = fitted
    acc = np.gradient(log.gt.v, log.gt.t, axis=0)
    # the logs' largest acceleration (motion, not the reference's noise: v low-passed at 5 Hz)
    assert 0.5 * np.percentile(np.linalg.norm(acc, axis=1), 99.5) < m.randomise.accel_max \
        <= 1.05 * np.percentile(np.linalg.norm(acc, axis=1), 99.5)
    assert m.randomise.heading_offset is None  # the simulated flight's heading wanders
    yf = fit_platform([simulate(_yaw_forward(82.0))[0]], base="blackbird")
    assert yf.randomise.heading_offset == pytest.approx(82.0, abs=2.0)
    assert yf.fit["heading_lock_r"] > 0.95
    path = str(yf.save(tmp_path / "yf.toml"))
    assert PlatformModel.load(path).randomise == yf.randomise
    cfg = DatasetConfig(n_flights=6, duration=5.0, seed=1, platforms=(path,),
                        trajectories=("circle", "random", "manual-low"))
    for _, sim in flight_configs(cfg):
        traj = sim.trajectory
        if traj.kind == "manual":  # a pilot's heading stays free; the level within the envelope
            assert traj.heading_offset is None and traj.max_accel is None
            assert traj.top_speed == min(5.0, yf.randomise.top_speed)
        else:
            assert traj.heading_offset == yf.randomise.heading_offset
            assert traj.max_accel == pytest.approx(1.25 * yf.randomise.accel_max)
    for bad, msg in (({"heading_offset": 200.0}, "heading_offset must be in"),
                     ({"heading_offset": True}, "heading_offset must be in"),
                     ({"accel_max": 0.0}, "accel_max must be > 0")):
        with pytest.raises(AeroioError, match=msg):
            Randomisation(**bad)


def test_the_turn_on_bias_is_the_spread_over_logs_not_the_offset_every_flight_has():
    # five flights of one vehicle: a systematic accelerometer offset of 0.4 m/s² on x plus a
    # turn-on bias of σ 0.1 m/s² drawn per flight
    base = dataclasses.replace(TRUE, duration=20.0,
                               imu=dataclasses.replace(TRUE.imu, acc_offset=(0.4, 0.0, 0.0)))
    logs = [simulate(dataclasses.replace(base, seed=s))[0] for s in range(5)]
    m = fit_platform(logs, base="dido")
    assert 0.05 < m.imu.acc_bias0 < 0.16  # the offset is not counted again
    assert m.imu.acc_offset[0] == pytest.approx(0.4, abs=0.12)
    one = fit_platform(logs[:1], base="dido")  # one log shows no spread: its whole bias
    assert one.imu.acc_bias0 > 0.2


def test_a_force_offset_of_the_vehicle_is_simulated_in_its_motion_not_its_accelerometer(
        tmp_path):
    """A vehicle whose thrust map has a constant (+0.8 m/s² on body z): its accelerometer agrees
    with its motion, and it hovers on lower rotor speeds. fit-platform puts the constant in the
    dynamics, and the platform it writes flies the same way."""
    true = dataclasses.replace(PlatformModel(base="dido", aero=get_preset("dido").aero),
                               force_offset=(0.0, 0.0, 0.8), imu=dataclasses.replace(
                                   TRUE.imu, acc_bias0=0.0), rotors=TRUE.rotors, gt=TRUE.gt)
    path = str(true.save(tmp_path / "true.toml"))
    assert PlatformModel.load(path).force_offset == (0.0, 0.0, 0.8)
    quad = load_platform(path)[0]
    assert quad.hover_speed == pytest.approx(np.sqrt((9.81 - 0.8) / (4 * true.aero.alpha)),
                                             rel=1e-3)
    log, truth = simulate(with_platform(SimConfig(platform=path, duration=40.0, seed=5)))
    f_motion = truth.specific_force  # the accelerometer reads the motion's specific force
    assert np.mean(f_motion[:, 2]) == pytest.approx(9.81, abs=0.3)
    m = fit_platform([log], base="dido")
    assert np.allclose(m.imu.acc_offset, 0.0, atol=0.1)
    w2 = float(np.median(np.mean(log.rotors.speed**2, axis=1)))
    assert 4 * m.aero.alpha * w2 + m.force_offset[2] == pytest.approx(
        4 * true.aero.alpha * w2 + 0.8, abs=0.25)
    with pytest.raises(AeroioError, match="force_offset must be three numbers"):
        PlatformModel(force_offset=(0.0, 1.0))  # type: ignore[arg-type]


def test_a_noise_shape_per_axis_gives_each_axis_its_own_spectrum():
    """Three runs of gains shape x, y and z apart (against the PSD of the shaped noise, by
    Welch); one run shapes all axes alike."""
    from scipy.signal import welch

    from aeroio.sim.sensors import shape_noise

    rng = np.random.default_rng(1)
    noise = rng.normal(size=(200_000, 3))
    freq = (0.0, 50.0, 100.0, 200.0)
    per_axis = (1.0, 1.0, 1.0, 1.0) + (2.0, 2.0, 2.0, 2.0) + (1.0, 1.0, 0.1, 0.1)
    out = shape_noise(noise, 400.0, freq, per_axis)
    f, p = welch(out, fs=400.0, axis=0, nperseg=1024)
    low, high = (f > 5) & (f < 40), (f > 110) & (f < 190)
    np.testing.assert_allclose(p[low].mean(axis=0) / p[low, 0].mean(), [1.0, 4.0, 1.0],
                               rtol=0.05)
    assert p[high, 2].mean() / p[high, 0].mean() == pytest.approx(0.01, rel=0.1)
    same = shape_noise(noise, 400.0, freq, per_axis[:4])
    np.testing.assert_allclose(same, noise, atol=1e-9)  # gain 1 everywhere: unchanged


def test_fit_platform_judges_its_noise_model_on_logs_held_back_in_turn():
    """Two logs of one IMU: each held back is predicted by the other's noise model within a
    dB on every axis. A second vehicle whose z axis is 10 dB quieter is 10 dB off on z, not on
    x and y (in-sample, the fit would hide that)."""
    freq = (0.0, 200.0)
    quiet_z = dataclasses.replace(TRUE.imu, shape_freq=freq,
                                  acc_shape=(1.0, 1.0, 1.0, 1.0, 0.316, 0.316))
    a = simulate(dataclasses.replace(TRUE, duration=30.0, seed=21))[0]
    b = simulate(dataclasses.replace(TRUE, duration=30.0, seed=22))[0]
    c = simulate(dataclasses.replace(TRUE, duration=30.0, seed=23, imu=quiet_z))[0]
    same = np.array(fit_platform([a, b], base="dido").fit["acc_spectrum_holdout_db"])
    assert np.all(same < 1.0), same
    other = np.array(fit_platform([a, c], base="dido").fit["acc_spectrum_holdout_db"])
    assert np.all(other[:2] < 1.0) and other[2] == pytest.approx(10.0, abs=1.5), other
    assert "acc_spectrum_holdout_db" not in fit_platform([a], base="dido").fit


def test_jittered_imu_stamps_do_not_change_the_fitted_noise_shape(fitted):
    """A computer that stamps its IMU messages on arrival jitters the stamps, not the samples
    (DIDO: 1.4 ms RMS at a 2.4 ms period). The noise is judged on the samples as taken:
    interpolating them at the jittered stamps would add the stamps' error times the signal's
    slope, here a 120 Hz rotor line's, across the band (DIDO's quiet z axis 8 dB louder)."""
    log, _ = fitted
    imu = log.imu
    tone = np.zeros_like(imu.acc)
    tone[:, 2] = 5.0 * np.sin(2 * np.pi * 120.0 * imu.t)
    lined = dataclasses.replace(log, imu=dataclasses.replace(imu, acc=imu.acc + tone))
    period = float(np.median(np.diff(imu.t)))
    jitter = np.random.default_rng(0).uniform(-0.4, 0.4, imu.t.size) * period
    jitter[[0, -1]] = 0.0
    jittered = dataclasses.replace(lined, imu=dataclasses.replace(lined.imu, t=imu.t + jitter))

    def z_over_x(m):  # dB, 30–40 Hz, of the fitted accelerometer shape
        f = np.asarray(m.imu.shape_freq)
        g = np.reshape(m.imu.acc_shape, (3, -1))
        band = (f >= 30) & (f <= 40)
        return 10 * np.log10(np.mean(g[2, band] ** 2) / np.mean(g[0, band] ** 2))

    clean = z_over_x(fit_platform([lined], base="dido"))
    assert z_over_x(fit_platform([jittered], base="dido")) == pytest.approx(clean, abs=1.0)
