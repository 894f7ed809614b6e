"""Gate recovery, consider states, the measurement-covariance model, bias priors, IMU
calibration against ground truth and the per-model filter settings."""

import json
from dataclasses import asdict, replace

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from aeroio.errors import AeroioError
from aeroio.eval.metrics import compute
from aeroio.filter import kernel
from aeroio.filter.calibration import fit_biases
from aeroio.filter.ekf import FilterConfig, run_filter
from aeroio.filter.init import from_ground_truth
from aeroio.filter.kinds import NX, Kind
from aeroio.filter.settings import filter_config, load_settings, save_settings
from aeroio.filter.sources import gt_noisy
from aeroio.filter.state import InitialState
from aeroio.sim.simulate import SimConfig, simulate
from aeroio.sim.trajectories import TrajectoryConfig


@pytest.fixture(scope="module")
def flight():
    return simulate(SimConfig(trajectory=TrajectoryConfig(kind="random", max_speed=4),
                              duration=30, seed=5))


def _off_start(log, dv):
    """A start whose velocity is off by ``dv`` (m/s) while the filter believes it to 1 cm/s:
    every update then looks like an outlier to the χ² gate."""
    gt0 = from_ground_truth(log)
    return replace(gt0, v=gt0.v + dv)


def test_a_drifted_filter_recovers_instead_of_locking_out(flight):
    log, _ = flight
    init = _off_start(log, np.array([6.0, -4.0, 1.0]))
    meas = gt_noisy(log, 20, 0.1, seed=1)
    tight = replace(FilterConfig(), sigma_vel0=0.01)
    locked = run_filter(log, meas, init, replace(tight, recover_after=0))
    rec = run_filter(log, meas, init, tight)
    # without recovery the gate rejects (nearly) everything and the estimate runs away
    assert locked.gated_fraction > 0.9
    m_locked = compute(locked.t, locked.p, locked.v, log.gt)
    m_rec = compute(rec.t, rec.p, rec.v, log.gt)
    assert m_locked.ave > 3.0
    # with recovery: exactly one re-anchoring after `recover_after` rejections, then normal
    status = rec.updates[:, 0]
    first = np.flatnonzero(status >= 0)[0]
    assert np.all(status[first:first + 9] == kernel.STATUS_GATED)
    assert status[first + 9] == kernel.STATUS_RECOVERED and rec.n_recovered == 1
    assert rec.gated_fraction < 0.05 and m_rec.ate < m_locked.ate / 5
    # after the first seconds the velocity is as good as a filter that started right (the
    # position offset gathered while off stays: body velocity does not observe position)
    late = rec.t > rec.t[0] + 5
    err = np.linalg.norm(rec.v[late] - compute_gt_v(log, rec.t[late]), axis=1)
    assert np.sqrt(np.mean(err**2)) < 0.15


def compute_gt_v(log, t):
    return np.stack([np.interp(t, log.gt.t, log.gt.v[:, j]) for j in range(3)], axis=1)


def _state():
    rng = np.random.default_rng(3)
    R = Rotation.from_rotvec([0.2, -0.1, 0.7]).as_matrix()
    v, p = np.array([3.0, 1.0, -0.5]), np.zeros(3)
    A = rng.normal(size=(NX, NX))
    P = A @ A.T * 1e-3 + np.eye(NX) * 1e-3
    return R, v, p, np.zeros(3), np.zeros(3), P


@pytest.mark.parametrize("masked", [[2], [12, 13, 14], [2, 12, 13, 14]])
def test_consider_states_are_not_corrected_and_keep_the_joseph_covariance(masked):
    R, v, p, ba, bg, P = _state()
    z = R.T @ v + np.array([0.3, -0.2, 0.1])
    Sigma = np.diag([0.04, 0.05, 0.06])
    mask = np.ones(NX)
    mask[masked] = 0.0
    R1, v1, p1, ba1, bg1, P1 = R.copy(), v.copy(), p.copy(), ba.copy(), bg.copy(), P.copy()
    bh1 = np.zeros(1)
    ok, _, _ = kernel.update(int(Kind.BODY_VELOCITY), R1, v1, p1, ba1, bg1, bh1, P1, z, Sigma,
                             np.zeros(3), 0.0, mask)
    assert ok
    dtheta = Rotation.from_matrix(R1 @ R.T).as_rotvec()  # left error: R1 = Exp(δθ) R
    dx = np.concatenate([dtheta, v1 - v, p1 - p, ba1 - ba, bg1 - bg, bh1])
    assert np.allclose(dx[masked], 0.0, atol=1e-12)
    # independent computation: suboptimal gain, Joseph form, then the attitude reset G
    H = np.zeros((3, NX))
    H[:, 0:3] = R.T @ np.array([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]])
    H[:, 3:6] = R.T
    K = P @ H.T @ np.linalg.inv(H @ P @ H.T + Sigma) * mask[:, None]
    np.testing.assert_allclose(dx[3:], (K @ (z - R.T @ v))[3:], rtol=1e-9, atol=1e-12)
    IKH = np.eye(NX) - K @ H
    Pj = IKH @ P @ IKH.T + K @ Sigma @ K.T
    G = np.eye(NX)
    d = (K @ (z - R.T @ v))[0:3]
    G[0:3, 0:3] += 0.5 * np.array([[0, -d[2], d[1]], [d[2], 0, -d[0]], [-d[1], d[0], 0]])
    np.testing.assert_allclose(P1, G @ Pj @ G.T, rtol=1e-9, atol=1e-12)


def test_update_mask_follows_the_config():
    assert FilterConfig().update_mask.sum() == NX
    m = FilterConfig(update_heading=False, update_gyr_bias=False).update_mask
    assert m[2] == 0 and np.all(m[12:15] == 0) and m.sum() == NX - 4
    masks = FilterConfig(update_heading=False).masks  # only the network's updates are masked
    assert masks[Kind.BODY_VELOCITY, 2] == 0 and masks[Kind.HEADING].sum() == NX


def test_measurement_covariance_model():
    cfg = FilterConfig(meas_scale=4.0, sigma_scale=(1.0, 2.0, 0.5))
    S = np.array([[0.04, 0.01, 0.0], [0.01, 0.09, 0.0], [0.0, 0.0, 0.16]])
    D = np.diag([1.0, 2.0, 0.5])
    np.testing.assert_allclose(cfg.measurement_cov(S), 4.0 * D @ S @ D)
    np.testing.assert_allclose(cfg.measurement_cov(np.stack([S, S]))[1], 4.0 * D @ S @ D)


@pytest.mark.parametrize("bad", [dict(acc_noise=0), dict(update_rate=-20), dict(gate_prob=1.0),
                                 dict(recover_after=-1), dict(sigma_scale=(1, 2)),
                                 dict(gyr_bias0=(0, 0, float("nan"))), dict(meas_scale="x")])
def test_filter_config_rejects_nonsense(bad):
    with pytest.raises(AeroioError, match="filter option"):
        FilterConfig(**bad)


def test_bias_prior_is_the_start_unless_the_start_estimated_one(flight):
    log, _ = flight
    cfg = FilterConfig(acc_bias0=(0.1, -0.2, 0.3), gyr_bias0=(0.01, 0.02, -0.03))
    meas = gt_noisy(log, 20, 0.1, seed=1)
    res = run_filter(log, meas, from_ground_truth(log), cfg)
    np.testing.assert_allclose(res.ba[0], cfg.acc_bias0)
    np.testing.assert_allclose(res.bg[0], cfg.gyr_bias0)
    gt0 = from_ground_truth(log)
    own = InitialState(gt0.t, gt0.q, gt0.v, gt0.p, bg=np.array([0.001, 0.0, 0.0]))
    res = run_filter(log, meas, own, cfg)
    np.testing.assert_allclose(res.bg[0], [0.001, 0.0, 0.0])
    np.testing.assert_allclose(res.ba[0], cfg.acc_bias0)


def test_bias_fit_recovers_the_simulated_turn_on_biases(flight):
    log, truth = flight
    fit = fit_biases([log])
    np.testing.assert_allclose(fit["gyr_bias"], truth.gyr_bias.mean(axis=0), atol=1.5e-3)
    np.testing.assert_allclose(fit["acc_bias"], truth.acc_bias.mean(axis=0), atol=0.05)
    assert np.all(fit["gyr_spread"] == 0)


def test_settings_round_trip_and_overrides(tmp_path):
    ck = tmp_path / "m.pt"
    ck.write_bytes(b"")
    assert load_settings(ck) is None and filter_config(ck) == FilterConfig()
    (tmp_path / "m.json").write_text(json.dumps({"name": "m", "note": "kept"}))
    cfg = FilterConfig(acc_noise=0.7, sigma_scale=(1.0, 2.0, 3.0), update_heading=False)
    save_settings(ck, cfg, {"objective": 0.9})
    d = json.loads((tmp_path / "m.json").read_text())
    assert d["note"] == "kept" and d["tune"]["objective"] == 0.9
    assert load_settings(ck) == cfg
    assert filter_config(ck, acc_noise=None, meas_scale=3.0) == replace(cfg, meas_scale=3.0)
    d["filter"]["acc_noise"] = -1
    (tmp_path / "m.json").write_text(json.dumps(d))
    with pytest.raises(AeroioError, match=r"m\.json.*acc_noise"):
        load_settings(ck)
    d["filter"] = {**asdict(cfg), "bogus": 1}
    (tmp_path / "m.json").write_text(json.dumps(d))
    with pytest.raises(AeroioError, match="unknown filter option"):
        load_settings(ck)
    (tmp_path / "m.json").write_text("{not json")
    with pytest.raises(AeroioError, match="unreadable"):
        load_settings(ck)


def test_written_results_read_back_exactly_with_epoch_timestamps(flight, tmp_path):
    """Unix-epoch times (1.6e9 s) keep one distinct time per row and every value, times and the
    TUM trajectory included, reads back to the same float64."""
    from aeroio.log.types import GroundTruth, Imu, Rotors

    log, _ = flight
    T0 = 1_640_000_000.0
    shifted = log.replace(
        imu=Imu(log.imu.t + T0, log.imu.acc, log.imu.gyr),
        rotors=Rotors(log.rotors.t + T0, log.rotors.speed),
        gt=GroundTruth(log.gt.t + T0, log.gt.p, log.gt.q, log.gt.v))
    res = run_filter(shifted, gt_noisy(shifted, 20, 0.1, seed=1), from_ground_truth(shifted))
    files = res.write(tmp_path, "epoch")
    for key, cols in (("velocity", np.column_stack([res.t, res.v, res.v_body()])),
                      ("biases", np.column_stack([res.t, res.ba, res.bg, res.bh])),
                      ("covariance", np.column_stack([res.t, res.P_diag])),
                      ("updates", res.updates[:, [5, 0, 1, 2, 3, 4, 6]])):
        back = np.loadtxt(files[key], delimiter=",", skiprows=1)
        assert np.unique(back[:, 0]).size == back.shape[0], key
        np.testing.assert_array_equal(back, cols)
    tum = np.loadtxt(files["trajectory"])  # evo's reading: '#' a comment, spaces between
    np.testing.assert_array_equal(tum, np.column_stack([res.t, res.p, res.q]))
    assert open(files["trajectory"]).readline() == "# t x y z qx qy qz qw\n"


def test_platform_prior_keeps_only_biases_the_flights_agree_on():
    from aeroio.filter.calibration import platform_prior

    fit = {"acc_bias": np.array([0.1, 0.0, -0.3]), "acc_spread": np.array([0.01, 0.2, 0.2]),
           "gyr_bias": np.array([0.005, 0.01, -0.002]),
           "gyr_spread": np.array([0.015, 0.001, 0.0])}
    a, g = platform_prior(fit)
    np.testing.assert_array_equal(a, [0.1, 0.0, 0.0])
    np.testing.assert_array_equal(g, [0.0, 0.01, -0.002])
