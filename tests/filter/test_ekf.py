"""The filter on whole flights: timing, convergence, consistency, gating, start-up, robustness."""

from dataclasses import replace

import numpy as np
import pytest
from scipy.spatial.transform import Rotation
from scipy.stats import chi2

from aeroio.eval.metrics import compute
from aeroio.filter.ekf import FilterConfig, Measurements, run_filter
from aeroio.filter.init import from_ground_truth, static_start
from aeroio.filter.sources import gt_noisy
from aeroio.filter.state import InitialState
from aeroio.filter.strapdown import preintegration
from aeroio.log.types import FlightLog, Imu
from aeroio.sim.sensors import ImuConfig
from aeroio.sim.simulate import SimConfig, simulate
from aeroio.sim.trajectories import TrajectoryConfig


def _constant_acceleration_log(a=np.array([2.0, -1.0, 0.5]), rate=200.0, T=3.0):
    t = np.arange(0, T, 1 / rate)
    acc = np.tile(a + [0, 0, 9.81], (t.size, 1))
    return FlightLog("const", Imu(t, acc, np.zeros((t.size, 3)))), a


@pytest.mark.parametrize("t_meas", [1.0, 1.0123, 2.4999])
def test_measurement_applied_exactly_at_its_timestamp(t_meas):
    """Noise-free constant acceleration, level attitude: the state at t_meas is exact, so the
    innovation of an exact measurement is zero. Applying it one IMU sample late (the reference
    code's defect) would leave an innovation of |a|·dt ≈ 0.011 m/s."""
    log, a = _constant_acceleration_log()
    v0 = np.array([1.0, 0.0, 0.0])
    init = InitialState(0.0, np.array([0, 0, 0, 1.0]), v0, np.zeros(3))
    z = (v0 + a * t_meas)[None]
    meas = Measurements(np.array([t_meas]), z, np.eye(3)[None] * 1e-4)
    cfg = FilterConfig(acc_noise=1e-6, gyr_noise=1e-8, gate_prob=0)
    res = run_filter(log, meas, init, cfg)
    assert res.n_accepted == 1
    assert np.abs(res.updates[0, 2:5]).max() < 1e-9
    late = Measurements(np.array([t_meas]), (v0 + a * (t_meas - 1 / 200))[None],
                        np.eye(3)[None] * 1e-4)
    res_late = run_filter(log, late, init, cfg)
    assert np.abs(res_late.updates[0, 2:5]).max() > 5e-3


@pytest.fixture(scope="module")
def sim_flight():
    return simulate(SimConfig(trajectory=TrajectoryConfig(kind="random", max_speed=4),
                              duration=60, seed=3))


def test_bounded_position_and_bias_convergence_on_simulated_flight(sim_flight):
    log, truth = sim_flight
    res = run_filter(log, gt_noisy(log, 20, 0.1, seed=1), from_ground_truth(log))
    m = compute(res.t, res.p, res.v, log.gt, res.q)
    assert m.ate < 1.0 and m.ave < 0.15 and m.att_deg < 3
    np.testing.assert_allclose(res.ba[-1], truth.acc_bias[-1], atol=0.03)
    np.testing.assert_allclose(res.bg[-1], truth.gyr_bias[-1], atol=1e-3)
    # the model-based baseline from the same start drifts far more
    t, q, v, p = preintegration(log, from_ground_truth(log))
    assert compute(t, p, v, log.gt, q).ate > 20 * m.ate


def test_shared_dido_flight_with_noisy_ground_truth_velocity(shared_data):
    from aeroio.readers import read_log

    log = read_log(sorted((shared_data / "dido").iterdir())[3])
    res = run_filter(log, gt_noisy(log, 20, 0.1, seed=2), from_ground_truth(log))
    m = compute(res.t, res.p, res.v, log.gt, res.q)
    assert m.ate < 1.0 and m.ave < 0.2, m
    assert np.all(np.isfinite(res.p)) and res.n_rejected <= 0.02 * res.n_accepted


def test_average_nees_lies_inside_chi2_bounds():
    """Monte Carlo over simulated flights whose sensor noise matches the filter's model: the
    average NEES over runs stays inside its two-sided 95 % χ² bounds."""
    imu = ImuConfig(rate=1000.0, acc_vibration=0.0, gyr_vibration=0.0)
    cfg = FilterConfig(acc_noise=imu.acc_noise, gyr_noise=imu.gyr_noise,
                       acc_bias_rw=imu.acc_bias_rw, gyr_bias_rw=imu.gyr_bias_rw,
                       sigma_ba0=imu.acc_bias0, sigma_bg0=imu.gyr_bias0, gate_prob=0)
    runs, every = 24, 250
    nees = []
    for r in range(runs):
        log, truth = simulate(SimConfig(trajectory=TrajectoryConfig(kind="random", max_speed=3),
                                        duration=15, seed=1000 + r, imu=imu))
        rng = np.random.default_rng(r)
        P0 = cfg.P0()
        e0 = rng.multivariate_normal(np.zeros(15), P0[:15, :15])  # no barometer: its bias
        # is a separate state (blocks below)
        gt0 = from_ground_truth(log)
        R0 = Rotation.from_rotvec(-e0[0:3]) * Rotation.from_quat(gt0.q)  # true = Exp(e) est
        init = InitialState(gt0.t, R0.as_quat(), gt0.v - e0[3:6], gt0.p - e0[6:9])
        res = run_filter(log, gt_noisy(log, 20, 0.1, seed=r), init, cfg, out_every=every,
                         full_cov=True)
        k = np.round(res.t * 1000).astype(int)
        X = truth.state[k]
        i_imu = np.round((res.t - log.imu.t[0]) * imu.rate).astype(int)
        e = np.column_stack([
            (Rotation.from_quat(X[:, 6:10]) * Rotation.from_quat(res.q).inv()).as_rotvec(),
            X[:, 3:6] - res.v, X[:, 0:3] - res.p, truth.acc_bias[i_imu] - res.ba,
            truth.gyr_bias[i_imu] - res.bg])
        assert np.all(res.P_full[:, 15, :15] == 0)  # the barometer's bias stays uncoupled
        nees.append(np.einsum("ki,kij,kj->k", e, np.linalg.inv(res.P_full[:, :15, :15]), e))
    avg = np.mean(nees, axis=0)[1:]
    lo, hi = chi2.ppf([0.025, 0.975], 15 * runs) / runs
    inside = np.mean((avg > lo) & (avg < hi))
    assert inside >= 0.9, (inside, avg.round(1), lo, hi)


def test_injected_outliers_are_rejected(sim_flight):
    log, _ = sim_flight
    init = from_ground_truth(log)
    clean = gt_noisy(log, 20, 0.1, seed=4)
    z = clean.z.copy()
    bad = np.arange(50, z.shape[0], 97)
    z[bad] += [4.0, -3.0, 2.0]
    dirty = replace(clean, z=z)
    res = run_filter(log, dirty, init)
    assert set(np.flatnonzero(res.updates[:, 0] == 0)) >= set(bad)
    assert res.n_rejected <= bad.size + 3
    ok = compute(res.t, res.p, res.v, log.gt).ate
    ref = compute(*(lambda r: (r.t, r.p, r.v))(run_filter(log, clean, init)), log.gt).ate
    ungated = run_filter(log, dirty, init, FilterConfig(gate_prob=0))
    assert ungated.n_rejected == 0
    assert ok < 1.2 * ref + 0.05 < compute(ungated.t, ungated.p, ungated.v, log.gt).ate


def test_static_start_without_ground_truth():
    log, truth = simulate(SimConfig(trajectory=TrajectoryConfig(kind="manual", level="low"),
                                    duration=20, seed=8))
    init = static_start(log)
    i = round(init.t * 1000)
    q_true = Rotation.from_quat(truth.state[i, 6:10])
    err = Rotation.from_quat(init.q) * q_true.inv()
    tilt = np.degrees(np.arccos(np.clip(err.apply([0, 0, 1.0])[2], -1, 1)))
    # static alignment cannot see the accelerometer bias: the tilt error is ≈ |b_xy| / g
    b_xy = np.linalg.norm(truth.acc_bias[0, :2])
    assert tilt < np.degrees(b_xy / 9.81) + 0.3, (tilt, np.degrees(b_xy / 9.81))
    np.testing.assert_allclose(init.bg, truth.gyr_bias[0], atol=3e-3)
    res = run_filter(log, gt_noisy(log, 20, 0.1, t_start=init.t), init)
    m = compute(res.t, res.p, res.v, log.gt, res.q, align="yaw")
    assert m.ave < 0.2 and m.ate < 1.5, m


def test_imu_gaps_and_rotor_dropouts_never_produce_nan(sim_flight):
    import torch

    from aeroio.filter.sources import network
    from aeroio.models import build_model
    from aeroio.models.config import ModelConfig
    from aeroio.models.inference import Predictor

    log, _ = sim_flight
    keep = np.ones(log.imu.t.size, bool)
    for start in (2000, 5000, 9000):
        keep[start:start + 8] = False  # 40 ms IMU gaps
    gappy = log.replace(imu=Imu(log.imu.t[keep], log.imu.acc[keep], log.imu.gyr[keep]))
    assert np.diff(log.rotors.t).max() > 0.02  # the simulator dropped rotor packets
    torch.manual_seed(0)
    net = build_model(ModelConfig(), torch.full((4,), 2e6), torch.full((4,), 4e5))
    meas = network(gappy, Predictor(net, ModelConfig()), 20)
    res = run_filter(gappy, meas, from_ground_truth(gappy))
    for x in (res.p, res.v, res.q, res.P_diag, meas.z, meas.Sigma):
        assert np.all(np.isfinite(x))


def test_preintegration_of_an_exact_imu_reproduces_the_analytic_flight(circle_log):
    """IMU preintegration of the closed-form flight's exact specific force and rate from the
    true start follows the true trajectory (only discretisation error remains); a wrong gravity
    sign or frame would be off by metres within seconds."""
    log = circle_log
    t, q, v, p = preintegration(log, from_ground_truth(log))
    m = compute(t, p, v, log.gt, q)
    assert m.ate < 0.05 and m.ave < 0.02 and m.att_deg < 0.1, m


def test_an_attitude_network_without_a_reference_gets_the_gyro_strapdown_not_the_identity():
    """AirIO-style networks take the attitude: a log without a reference feeds them the
    gyroscope integrated from the filter's start (here the true start attitude), which on a
    simulated flight stays close to the truth, where the identity would be far off."""
    from scipy.spatial.transform import Rotation

    from aeroio.data.sequence import from_log
    from aeroio.errors import AeroioError
    from aeroio.filter.sources import network
    from aeroio.geometry import integrate_gyro
    from aeroio.models.inference import Predictor
    from aeroio.models.shipped import shipped_checkpoint
    from aeroio.sim.simulate import SimConfig, simulate
    from aeroio.sim.trajectories import TrajectoryConfig

    log = simulate(SimConfig(trajectory=TrajectoryConfig(kind="random"), duration=12, seed=5))[0]
    pred = Predictor.from_checkpoint(str(shipped_checkpoint("airio-sim")))
    bare = log.replace(gt=None)
    with pytest.raises(AeroioError, match="takes the attitude and the log has no reference"):
        network(bare, pred)
    t0 = 2.0
    q0 = log.gt.at(t0)[1][0]
    got = network(bare, pred, start=(t0, q0, None))
    truth = network(log, pred)  # the reference's attitude
    after = truth.t >= t0  # a window ending before the filter's start has nothing to update
    assert got.t[0] >= t0 and not after.all()
    np.testing.assert_array_equal(got.t, truth.t[after])
    off = np.sqrt(np.mean(np.sum((got.z - truth.z[after]) ** 2, axis=1)))
    seq = from_log(bare, pred.rate, require_gt=False)  # identity attitude over every window
    p_id = pred.predict(seq, stride=5)
    off_identity = np.sqrt(np.mean(np.sum((p_id.mean - truth.z)[after] ** 2, axis=1)))
    assert off < 0.2 * off_identity, (off, off_identity)
    # the strapdown itself, against scipy's rotation composition
    k = int(np.argmin(np.abs(seq.t - t0)))
    q = integrate_gyro(seq.t, seq.gyr, k, Rotation.from_quat(q0).as_matrix())
    R = Rotation.from_quat(q0)
    for j in range(k + 1, min(k + 50, seq.t.size)):
        R = R * Rotation.from_rotvec(seq.gyr[j] * (seq.t[j] - seq.t[j - 1]))
    assert (Rotation.from_quat(q[j]) * R.inv()).magnitude() < 1e-12
