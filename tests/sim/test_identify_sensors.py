"""Sensor timing and drift identified from logs: the Allan variance against its closed forms,
a random walk recovered from synthetic sequences, and the latency and bias walks a simulator was
given recovered by fit-platform from its flights."""

import dataclasses

import numpy as np
import pytest

from aeroio.sim.identify import fit_platform
from aeroio.sim.identify_sensors import allan_variance, latency_of, random_walk
from aeroio.sim.sensors import GtConfig, ImuConfig, RotorConfig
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
