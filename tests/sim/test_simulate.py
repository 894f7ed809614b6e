import dataclasses

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from aeroio.errors import AeroioError
from aeroio.log.checks import check_conventions
from aeroio.log.native import read_native
from aeroio.sim.dataset import DatasetConfig, flight_configs, simulate_dataset
from aeroio.sim.fit import fit_aero
from aeroio.sim.params import PRESETS, get_preset
from aeroio.sim.sensors import ImuConfig, RotorConfig, imu, rotor_telemetry
from aeroio.sim.simulate import SimConfig, simulate, simulate_truth
from aeroio.sim.trajectories import MANUAL_LEVELS, TRAJECTORIES, TrajectoryConfig


def test_gt_acceleration_equals_rotated_specific_force_plus_gravity():
    cfg = SimConfig(trajectory=TrajectoryConfig(kind="updown-eight", max_speed=5), duration=10)
    t, X, F = simulate_truth(cfg)
    a_fd = np.gradient(X[:, 3:6], t, axis=0)
    a_imu = Rotation.from_quat(X[:, 6:10]).apply(F) + np.array([0.0, 0.0, -9.81])
    inner = slice(5, -5)
    assert np.abs(a_fd[inner] - a_imu[inner]).max() < 0.05


@pytest.mark.parametrize("platform", list(PRESETS))
@pytest.mark.parametrize("kind", TRAJECTORIES)
def test_every_platform_and_trajectory_passes_convention_checks(platform, kind):
    cfg = SimConfig(platform=platform, duration=12, seed=4,
                    trajectory=TrajectoryConfig(kind=kind, level="medium" if kind == "manual"
                                                else None, max_speed=3.0))
    log, _ = simulate(cfg)
    rep = check_conventions(log)
    assert rep.passed, rep.problems()


@pytest.mark.parametrize("level", list(MANUAL_LEVELS))
def test_manual_levels_reach_their_top_speeds(level):
    _log, truth = simulate(SimConfig(trajectory=TrajectoryConfig(kind="manual", level=level),
                                    duration=60, seed=11))
    top = np.linalg.norm(truth.state[:, 3:6], axis=1).max()
    assert top == pytest.approx(MANUAL_LEVELS[level], rel=0.1)


@pytest.mark.parametrize("kind", ["circle", "eight", "updown-circle", "random"])
def test_patterns_track_their_reference_and_top_speed(kind):
    _, truth = simulate(SimConfig(trajectory=TrajectoryConfig(kind=kind, max_speed=4.0),
                                  duration=30, seed=2))
    speed = np.linalg.norm(truth.state[:, 3:6], axis=1)
    assert speed.max() == pytest.approx(4.0, rel=0.1)


def test_same_seed_bit_identical_different_seed_differs():
    cfg = SimConfig(trajectory=TrajectoryConfig(kind="random"), duration=5, seed=7)
    a, _ = simulate(cfg)
    b, _ = simulate(cfg)
    c, _ = simulate(SimConfig(trajectory=TrajectoryConfig(kind="random"), duration=5, seed=8))
    for s in ("imu", "rotors", "gt"):
        for k, v in a.streams()[s].__dict__.items():
            if isinstance(v, np.ndarray):
                assert np.array_equal(v, b.streams()[s].__dict__[k])
    assert not np.array_equal(a.imu.acc, c.imu.acc)
    assert not np.array_equal(a.gt.p, c.gt.p)


def _allan(x, rate, taus):
    """Overlapping Allan deviation of a rate signal x sampled at ``rate`` Hz."""
    theta = np.cumsum(x) / rate
    out = []
    for tau in taus:
        m = int(tau * rate)
        d = theta[2 * m:] - 2 * theta[m:-m] + theta[:-2 * m]
        out.append(np.sqrt(np.mean(d**2) / (2 * tau**2)))
    return np.array(out)


def test_imu_allan_deviation_matches_density_and_random_walk():
    cfg = ImuConfig(rate=200.0, acc_bias0=0.0, gyr_bias0=0.0, acc_vibration=0.0,
                    gyr_vibration=0.0)
    n = 200_000 * 5  # 1000 s at the 1 kHz truth rate
    t = np.arange(n) / 1000.0
    zero = np.zeros((n, 3))
    _, acc, gyr, _ = imu(t, zero, zero, np.ones(n), cfg, np.random.default_rng(0))
    for x, nd, rw in ((acc, cfg.acc_noise, cfg.acc_bias_rw), (gyr, cfg.gyr_noise,
                                                               cfg.gyr_bias_rw)):
        white = _allan(x[:, 0], cfg.rate, [0.1])[0]
        # σ(τ) = N/√τ for white noise (the random walk adds K√(τ/3), negligible at 0.1 s)
        assert white == pytest.approx(nd / np.sqrt(0.1), rel=0.1)
        long = np.mean([_allan(x[:, j], cfg.rate, [100.0])[0] for j in range(3)])
        expect = np.sqrt((nd / 10) ** 2 + rw**2 * 100 / 3)
        assert long == pytest.approx(expect, rel=0.35)


def test_rotor_telemetry_quantisation_latency_and_dropouts():
    cfg = RotorConfig(rate=200, latency=0.01, drop_prob=0.05, burst_rate=0.5)
    t = np.arange(20001) / 1000.0
    omega = np.tile(1000 + 100 * t[:, None], (1, 4))
    t_p, w = rotor_telemetry(t, omega, cfg, np.random.default_rng(3))
    step = cfg.erpm_step / cfg.pole_pairs * 2 * np.pi / 60
    np.testing.assert_allclose(w / step, np.round(w / step), atol=1e-9)
    np.testing.assert_allclose(w[:, 0], 1000 + 100 * (t_p - 0.01), atol=step / 2 + 1e-9)
    assert t_p.size < 0.97 * 20 * 200 and np.diff(t_p).max() > 0.02


def test_fit_aero_recovers_simulated_coefficients():
    quad = get_preset("neurobem")
    cfg = SimConfig(platform="neurobem", trajectory=TrajectoryConfig(kind="manual",
                                                                     level="medium"),
                    duration=60, seed=5)
    log, _ = simulate(cfg)
    fit = fit_aero(log)
    assert fit.coeffs.alpha == pytest.approx(quad.aero.alpha, rel=0.02)
    assert fit.coeffs.lam_x == pytest.approx(quad.aero.lam_x, rel=0.2)
    assert fit.coeffs.lam_y == pytest.approx(quad.aero.lam_y, rel=0.2)
    assert np.all(fit.r2 > 0.85) and np.all(fit.rmse < 0.15)  # residual = sensor noise


def test_dataset_reproducible_across_worker_counts(tmp_path):
    cfg = DatasetConfig(n_flights=4, duration=4.0, seed=3)
    m1 = simulate_dataset(cfg, tmp_path / "a", workers=1)
    m2 = simulate_dataset(cfg, tmp_path / "b", workers=2)
    assert [f["file"] for f in m1["flights"]] == [f["file"] for f in m2["flights"]]
    for f in m1["flights"]:
        a, b = read_native(tmp_path / "a" / f["file"]), read_native(tmp_path / "b" / f["file"])
        assert np.array_equal(a.imu.acc, b.imu.acc)
    assert {f["split"] for f in m1["flights"]} <= {"train", "val", "test"}
    assert (tmp_path / "a" / "manifest.json").exists()


def test_rotor_dropouts_never_exceed_what_the_readers_bridge():
    from dataclasses import replace

    from aeroio.log.clean import GapPolicy
    from aeroio.sim.sensors import MAX_GAP, RotorConfig, rotor_telemetry

    rng = np.random.default_rng(0)
    t = np.arange(0, 120, 1e-3)
    omega = np.full((t.size, 4), 1500.0)
    cfg = replace(RotorConfig(), rate=100.0, drop_prob=0.3, burst_rate=2.0, burst_length=0.15)
    t_pkt, _ = rotor_telemetry(t, omega, cfg, rng)
    gaps = np.diff(t_pkt)
    assert gaps.max() <= MAX_GAP + 1e-9 < GapPolicy().rotors
    assert np.mean(gaps > 0.015) > 0.2  # still plenty of losses and bursts


def test_motor_commands_invert_the_motor_lag_in_closed_form():
    from aeroio.sim.sensors import motor_commands

    t = np.linspace(0.0, 2.0, 2001)
    w = 1500.0 + 300.0 * np.sin(3.0 * t)[:, None] * np.ones(4)
    u = motor_commands(t, w, 0.03, 3000.0)
    want = (1500.0 + 300.0 * np.sin(3.0 * t) + 0.03 * 900.0 * np.cos(3.0 * t)) / 3000.0
    np.testing.assert_allclose(u[1:-1, 0], want[1:-1], atol=1e-4)


@pytest.mark.parametrize("platform", ["fpv5", "dido"])
def test_simulated_commands_drive_the_true_rotor_speeds_through_the_lag(platform):
    """The command stream, fed through the platform's first-order motor lag (an independent
    discretisation), gives back the simulated rotor speeds."""
    from scipy.signal import lfilter

    cfg = SimConfig(platform=platform, duration=8.0, seed=3,
                    trajectory=TrajectoryConfig(kind="random", max_speed=4.0),
                    rotors=RotorConfig(command=True, rate=250.0, latency=0.0, drop_prob=0.0,
                                       burst_rate=0.0))
    log, truth = simulate(cfg)
    quad = get_preset(platform)
    assert log.rotors.command and 0.0 <= log.rotors.speed.min() <= log.rotors.speed.max() <= 1.0
    assert 245 < 1 / np.median(np.diff(log.rotors.t)) < 255
    dt = 1.0 / cfg.sim_rate
    cmd = np.stack([np.interp(truth.t, log.rotors.t, log.rotors.speed[:, i]) for i in range(4)],
                   axis=1) * quad.omega_max
    a = dt / (quad.motor_tau + dt)  # backward Euler of ω̇ = (ω_cmd − ω)/τ
    w = lfilter([a], [1.0, a - 1.0], cmd, axis=0, zi=(1 - a) * truth.state[:1, 13:17])[0]
    spin = slice(int(0.5 * cfg.sim_rate), None)  # after the start transient
    err = np.abs(w[spin] - truth.state[spin, 13:17])
    # (without the lead τ ω̇ the error is 15–50× larger: median 0.2–0.3 %, max 0.8–1.8 %)
    assert np.median(err) < 0.0005 * quad.hover_speed and err.max() < 0.003 * quad.hover_speed


def test_a_race_data_set_climbs_and_dives_past_ninety_degrees_of_tilt():
    """``vertical`` gives up-down patterns an amplitude of that fraction of their size and
    ``max_accel`` caps every position-mode flight (manual ones fly rate mode, uncapped). At 7 m/s
    the dives tilt the thrust past 90° for more than 1 % of the flight (tilt from the true
    attitude: the angle between body z and world up), which the same flight with the default
    amplitude of 0.5 m does not."""
    base = DatasetConfig(n_flights=6, duration=12.0, seed=4, platforms=("neurobem",),
                         trajectories=("updown-circle", "updown-eight", "manual-high"))
    capped = dataclasses.replace(base, max_accel=40.0)
    race = dataclasses.replace(capped, vertical=0.5)
    for (_, a), (_, b) in zip(flight_configs(base), flight_configs(race), strict=True):
        assert a.seed == b.seed and a.trajectory.max_speed == b.trajectory.max_speed
        if b.trajectory.kind == "manual":
            assert b.trajectory.max_accel is None and a == b
            continue
        assert a.trajectory.height == TrajectoryConfig.height
        assert b.trajectory.height == pytest.approx(0.5 * b.trajectory.size)
        assert b.trajectory.max_accel == 40.0 and a.trajectory.max_accel is None

    def tilts(sim):
        sim = dataclasses.replace(sim, trajectory=dataclasses.replace(sim.trajectory,
                                                                      max_speed=7.0))
        log, _ = simulate(sim)
        up = Rotation.from_quat(log.gt.q).apply([0.0, 0.0, 1.0])[:, 2]
        return np.degrees(np.arccos(np.clip(up, -1, 1)))

    steep, level = tilts(flight_configs(race)[0][1]), tilts(flight_configs(capped)[0][1])
    assert np.percentile(steep, 99) > 90.0 > np.percentile(level, 99)
    for bad, match in ((dict(vertical=-0.1), "--vertical"), (dict(max_accel=0.0), "--max-accel"),
                       (dict(trajectories=("loop",)), "unknown --trajectory 'loop'")):
        with pytest.raises(AeroioError, match=match):
            dataclasses.replace(base, **bad)
