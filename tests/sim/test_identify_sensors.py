"""Sensor timing and drift identified from logs: the Allan variance against its closed forms,
a random walk recovered from synthetic sequences, and the latency and bias walks a simulator was
given recovered by fit-platform from its flights."""

import dataclasses

import numpy as np
import pytest

from aeroio.errors import AeroioError
from aeroio.sim.identify import fit_platform
from aeroio.sim.identify_sensors import (
    allan_variance,
    latency_of,
    random_walk,
    rotor_order,
    rotor_order_of,
)
from aeroio.sim.sensors import GtConfig, ImuConfig, RotorConfig, rotor_telemetry
from aeroio.sim.simulate import SimConfig, simulate
from aeroio.sim.trajectories import TrajectoryConfig

RATE = 100.0


def test_allan_variance_of_white_noise_and_of_a_random_walk_match_their_closed_forms():
    rng = np.random.default_rng(0)
    sigma, k = 0.3, 0.02
    n = 400_000
    white = rng.normal(0, sigma, (n, 3))
    tau, av = allan_variance(white, RATE)
    many = n / (tau * RATE) >= 200  # where ≥ 200 clusters make the estimate tight
    assert many.sum() >= 8
    # white noise of std σ: σ²/m for clusters of m samples (IEEE Std 952, N² = σ²/rate)
    assert np.allclose(av[many], sigma**2 / (tau[many] * RATE), rtol=0.15)
    walk = np.cumsum(rng.normal(0, k / np.sqrt(RATE), (n, 3)), axis=0)
    tau, av = allan_variance(walk, RATE)
    sel = many & (tau >= 1.0)  # K²τ/3, exact for clusters much longer than a sample
    assert np.allclose(av[sel], k**2 * tau[sel] / 3, rtol=0.3)


@pytest.mark.parametrize("k", [5e-3, 5e-2])
def test_a_random_walk_under_white_noise_is_recovered(k):
    rng = np.random.default_rng(1)
    n = 60_000  # ten minutes at 100 Hz
    x = (np.cumsum(rng.normal(0, k / np.sqrt(RATE), (n, 3)), axis=0)
         + rng.normal(0, 0.05, (n, 3)))
    assert random_walk(x, RATE) == pytest.approx(k, rel=0.3)
    assert random_walk(rng.normal(0, 0.05, (n, 3)), RATE) < 0.2 * k  # no walk: (near) none


def _flight(latency=0.0, acc_rw=2e-4, gyr_rw=2e-5, duration=40.0, seed=3):
    return simulate(SimConfig(
        platform="dido", duration=duration, seed=seed,
        trajectory=TrajectoryConfig(kind="manual", level="medium"),
        imu=ImuConfig(rate=200.0, acc_bias_rw=acc_rw, gyr_bias_rw=gyr_rw),
        rotors=RotorConfig(rate=100.0, latency=latency, burst_rate=0.0),
        gt=GtConfig(rate=100.0)))[0]


@pytest.mark.parametrize("latency", [-0.02, 0.0, 0.04])
def test_the_rotor_telemetry_latency_is_recovered(latency):
    log = _flight(latency)
    if latency < 0:  # the IMU lags: the packets end before the flight, never after it
        assert log.rotors.t[-1] <= log.imu.t[-1] + 1e-9
    found, rms = latency_of(log)
    assert found == pytest.approx(latency, abs=0.008)
    assert rms.max() > 1.5 * rms.min()  # a real minimum, not a flat curve


def test_fit_platform_identifies_latency_and_bias_walks_and_says_when_it_cannot():
    m = fit_platform([_flight(0.03, acc_rw=2e-2, gyr_rw=2e-3, duration=120.0)], base="dido")
    assert m.rotors.latency == pytest.approx(0.03, abs=0.008)
    assert m.imu.acc_bias_rw == pytest.approx(2e-2, rel=0.35)
    assert 1e-3 < m.imu.gyr_bias_rw < 4e-3
    assert "bias random walk" not in m.fit["not_identified"]
    quiet = fit_platform([_flight(0.0)], base="dido")  # a 40 s flight shows no default walk
    assert quiet.imu.acc_bias_rw == ImuConfig().acc_bias_rw
    assert "accelerometer bias random walk (not resolved" in quiet.fit["not_identified"]
    low, high = quiet.fit["acc_line_hz"][0]
    assert low[0] < high[0]  # slowest third, fastest third of the rotor speeds


def test_a_negative_latency_is_drawn_around_and_not_clipped(tmp_path):
    from aeroio.sim.platform import PlatformModel, Randomisation

    m = PlatformModel(base="dido", rotors=RotorConfig(latency=-0.016),
                      randomise=Randomisation(latency=0.004))
    lat = [m.draw(np.random.default_rng(s))[2].latency for s in range(20)]
    assert all(-0.020 <= x <= -0.012 for x in lat)
    back = PlatformModel.load(m.save(tmp_path / "p.toml"))
    assert dataclasses.astuple(back.rotors) == dataclasses.astuple(m.rotors)


BETAFLIGHT = (3, 0, 1, 2)
"""Betaflight's motor order (rear right, front right, rear left, front left) as the simulator's
rotors (front-right, rear-left, front-left, rear-right)."""


def test_a_rotor_order_permutes_the_logged_columns_and_nothing_else():
    t = np.arange(0, 2, 0.005)
    omega = 1000 + np.outer(t, [1.0, 2.0, 3.0, 4.0]) * 100
    cfg = RotorConfig(rate=50.0, drop_prob=0.0, burst_rate=0.0)
    t0, plain = rotor_telemetry(t, omega, cfg, np.random.default_rng(0))
    t1, mixed = rotor_telemetry(t, omega, dataclasses.replace(cfg, order=BETAFLIGHT),
                                np.random.default_rng(0))
    np.testing.assert_array_equal(t0, t1)
    np.testing.assert_array_equal(mixed, plain[:, list(BETAFLIGHT)])
    # the rear-right rotor (the simulator's 3) is logged first, as Betaflight's motor 1
    np.testing.assert_array_equal(mixed[:, 0], plain[:, 3])


@pytest.mark.parametrize("bad", [(0, 1, 2), (0, 0, 1, 2), (1, 2, 3, 4)])
def test_a_rotor_order_that_is_no_permutation_is_refused(bad):
    with pytest.raises(AeroioError, match="rotor order must list the rotors"):
        RotorConfig(order=bad)


@pytest.mark.parametrize("order", [(0, 1, 2, 3), BETAFLIGHT, (2, 3, 1, 0)])
def test_the_rotor_order_a_simulator_logged_is_recovered(order, tmp_path):
    """The corners come from the roll, pitch and yaw moments of the logged rotors; a platform
    fitted on such a log simulates its flights in the same order, and the order survives the
    platform file."""
    from aeroio.sim.platform import PlatformModel

    log = simulate(SimConfig(
        platform="dido", duration=30.0, seed=5,
        trajectory=TrajectoryConfig(kind="manual", level="medium"),
        imu=ImuConfig(rate=200.0), rotors=RotorConfig(rate=200.0, order=order),
        gt=GtConfig(rate=100.0)))[0]
    assert rotor_order_of(log) == order
    m = fit_platform([log], base="dido")
    assert m.rotors.order == order and "rotor order" not in m.fit["not_identified"]
    assert PlatformModel.load(m.save(tmp_path / "p.toml")).rotors.order == order


def test_a_collective_rotor_speed_names_no_order():
    log = simulate(SimConfig(platform="dido", duration=10.0, seed=5,
                             trajectory=TrajectoryConfig(kind="manual", level="medium"),
                             rotors=RotorConfig(collective=True)))[0]
    assert rotor_order_of(log) is None
    assert rotor_order([log, log]) == (None, [None, None])


@pytest.mark.shared_data
def test_indiflight_blackbox_rotors_are_in_betaflights_motor_order(shared_data):
    """Betaflight numbers a quad X's motors rear right, front right, rear left, front left (its
    documentation's mixer); the Indiflight flights' own rotor speeds and gyroscope say so."""
    from aeroio.readers import read_log

    root = shared_data / "fc/indiflight"
    logs = [read_log(root / f"iros2024_LOG00{n}.BFL") for n in (230, 261)]
    assert rotor_order(logs) == (BETAFLIGHT, [BETAFLIGHT, BETAFLIGHT])
