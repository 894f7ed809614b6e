"""Streaming odometry: equality with `aeroio run`, rotor-telemetry edge cases."""

from dataclasses import replace

import numpy as np
import pytest

from aeroio.filter.ekf import FilterConfig
from aeroio.filter.init import from_ground_truth
from aeroio.filter.pipeline import OdometryOptions, run_odometry
from aeroio.models.inference import Predictor
from aeroio.realtime.backends import TorchBackend
from aeroio.realtime.events import replay_log
from aeroio.realtime.grid import RotorPolicy
from aeroio.realtime.odometry import Odometry
from aeroio.sim.aiding import AidingConfig
from aeroio.sim.simulate import SimConfig, simulate
from aeroio.sim.trajectories import TrajectoryConfig
from tests.conftest import with_model


@pytest.fixture(scope="module")
def clean_log():
    """The IMU and rotors only: the network's updates come at the IMU sample they are stamped
    with, so every streamed state equals ``aeroio run``'s (the aiding sensors' updates come
    late by nature: their test is below)."""
    cfg = SimConfig(trajectory=TrajectoryConfig(kind="random"), duration=12, seed=3,
                    sensors=AidingConfig(enabled=False))
    cfg = replace(cfg, rotors=replace(cfg.rotors, drop_prob=0.0, burst_rate=0.0))
    return simulate(cfg)[0]


def _odo(ck, log, **kw):
    """The streaming odometry of ``log`` as ``aeroio run`` runs it: the magnetometer calibrated
    on the log (a stream is given its calibration)."""
    from aeroio.filter.sensors.mag import calibrate

    kw.setdefault("mag_calibration", calibrate(log) if log.mag is not None else None)
    return Odometry(TorchBackend.from_checkpoint(ck), FilterConfig(),
                    init=from_ground_truth(log, log.t0), **kw)


def _feed(odo, events):
    states = []
    for kind, t, a, b in events:
        if kind == "rotor":
            odo.add_rotor(t, a)
        else:
            s = odo.add_imu(t, a, b)
            if s is not None:
                states.append(s)
    odo.finish()
    return states


def _events(log, rotor_delay=0.0):
    ev = [(round((t + rotor_delay) * 1e9), 0, ("rotor", t, w, None))
          for t, w in zip(log.rotors.t, log.rotors.speed, strict=True)]
    ev += [(round(t * 1e9), 1, ("imu", t, a, g))
           for t, a, g in zip(log.imu.t, log.imu.acc, log.imu.gyr, strict=True)]
    return [e[2] for e in sorted(ev, key=lambda x: (x[0], x[1]))]


@pytest.fixture(scope="module")
def mean_checkpoint(checkpoints, tmp_path_factory):
    """The tiny AI-IO checkpoint as a network whose IMU is the mean over each grid interval."""
    return with_model(checkpoints["aiio"], tmp_path_factory.mktemp("mean") / "best.pt",
                      imu_resampling="mean")


@pytest.fixture(scope="module")
def delayed_checkpoints(checkpoints, tmp_path_factory):
    """The tiny AI-IO checkpoint as networks whose rotor telemetry is stamped late, with the
    mean IMU: 48 ms (the Indiflight's lag) and 80 ms (beyond the 50 ms hold)."""
    return {delay: with_model(checkpoints["aiio"], tmp_path_factory.mktemp("delayed") / "best.pt",
                              imu_resampling="mean", rotor_delay=delay)
            for delay in (0.048, 0.08)}


@pytest.mark.parametrize("imu", ["sample", "mean", "delay 48 ms", "delay 80 ms"])
def test_streaming_equals_offline_run(clean_log, checkpoints, mean_checkpoint,
                                      delayed_checkpoints, imu):
    """The same states and measurements as ``aeroio run``. A network with a rotor delay D
    gets the packets stamped as logged (D late), so its grid waits for them and a state
    holds the measurements up to D before it: there the measurements and the final state
    (every measurement in) are ``aeroio run``'s."""
    log = clean_log
    ck = {"sample": checkpoints["aiio"], "mean": mean_checkpoint,
          "delay 48 ms": delayed_checkpoints[0.048],
          "delay 80 ms": delayed_checkpoints[0.08]}[imu]
    pred = Predictor.from_checkpoint(str(ck))
    assert pred.cfg.imu_resampling == ("sample" if imu == "sample" else "mean")
    res, meas = run_odometry(log, OdometryOptions(), FilterConfig(), pred)
    odo = _odo(ck, log)
    states = replay_log(odo, log)
    assert len(states) == res.t.size
    np.testing.assert_array_equal([s.t for s in states], res.t)
    np.testing.assert_array_equal([m[0] for m in odo.measurements], meas.t)
    assert np.abs(np.array([m[1] for m in odo.measurements]) - meas.z).max() < 1e-5
    assert np.abs(np.array([m[2] for m in odo.measurements]) - meas.Sigma).max() < 1e-5
    k = slice(None) if pred.cfg.rotor_delay == 0 else slice(-1, None)
    assert np.abs(np.array([s.p for s in states])[k] - res.p[k]).max() < 1e-6
    assert np.abs(np.array([s.v for s in states])[k] - res.v[k]).max() < 1e-6
    if pred.cfg.rotor_delay:  # without the wait, the points would close on held values
        assert odo.state().health.rotor_held is False and odo.health.late == 0


def test_a_network_refuses_a_sequence_whose_imu_it_did_not_take(clean_log, mean_checkpoint):
    from aeroio.data.sequence import from_log
    from aeroio.errors import AeroioError

    pred = Predictor.from_checkpoint(str(mean_checkpoint))
    with pytest.raises(AeroioError, match="resampled by sample, the model by mean"):
        pred.predict(from_log(clean_log, pred.rate, require_gt=False))
    assert pred.predict(pred.sequence(clean_log)).t.size > 0


def test_a_network_refuses_a_sequence_whose_rotor_delay_it_did_not_take(clean_log,
                                                                         delayed_checkpoints):
    from aeroio.data.sequence import from_log
    from aeroio.errors import AeroioError

    pred = Predictor.from_checkpoint(str(delayed_checkpoints[0.048]))
    with pytest.raises(AeroioError, match=r"advanced by 0 s, the model by 0\.048 s"):
        pred.predict(from_log(clean_log, pred.rate, require_gt=False, imu="mean"))
    assert pred.predict(pred.sequence(clean_log)).t.size > 0


def test_late_and_reordered_rotor_packets_give_the_same_result(clean_log, checkpoints):
    log = clean_log
    ref = _odo(checkpoints["aiio"], log)
    _feed(ref, _events(log))
    late = _odo(checkpoints["aiio"], log)  # every packet 20 ms late (< the 50 ms hold)
    states = _feed(late, _events(log, rotor_delay=0.02))
    ev = _events(log)
    rot = [i for i, e in enumerate(ev) if e[0] == "rotor"]
    for a, b in zip(rot[10:-1:7], rot[11::7], strict=False):  # swap neighbouring packets
        ev[a], ev[b] = ev[b], ev[a]
    shuffled = _odo(checkpoints["aiio"], log, rotor=RotorPolicy(reorder=0.01))
    _feed(shuffled, ev)
    for odo in (late, shuffled):
        assert [m[0] for m in odo.measurements] == [m[0] for m in ref.measurements]
        np.testing.assert_allclose(odo.state().p, ref.state().p, atol=1e-9)
        assert odo.state().health.late_dropped == 0
    assert len(states) == np.sum(log.imu.t >= log.t0 - 1e-9)  # one state per IMU sample


def test_too_late_packet_is_dropped_and_counted(clean_log, checkpoints):
    log = clean_log
    odo = _odo(checkpoints["aiio"], log)
    ev = _events(log)
    cut = len(ev) // 2
    _feed(odo, ev[:cut])
    t_old = log.rotors.t[5]
    odo.add_rotor(float(t_old) + 1e-4, log.rotors.speed[5])
    assert odo.state().health.late_dropped == 1


def test_missing_rotor_telemetry_holds_then_skips_and_keeps_propagating(clean_log,
                                                                        checkpoints):
    log = clean_log
    odo = _odo(checkpoints["aiio"], log, rotor=RotorPolicy(hold=0.05))
    ev = _events(log)
    short = (log.rotors.t > 4.0) & (log.rotors.t < 4.03)  # 30 ms: held
    long_ = (log.rotors.t > 7.0) & (log.rotors.t < 7.6)  # 600 ms: stale, updates skipped
    drop = set(log.rotors.t[short | long_].tolist())
    ev = [e for e in ev if not (e[0] == "rotor" and e[1] in drop)]
    states = _feed(odo, ev)
    held_seen = any(s.health.rotor_held for s in states)
    h = odo.state().health
    assert held_seen and h.skipped >= 10
    assert len(states) == np.sum(log.imu.t >= log.t0 - 1e-9)
    assert all(np.all(np.isfinite(s.p)) for s in states)
    in_gap = [s for s in states if 7.3 < s.t < 7.6]
    assert all(s.health.network_skipped for s in in_gap)
    assert not states[-1].health.network_skipped  # updates resume after the gap


def test_bad_streaming_input_is_rejected(clean_log, checkpoints):
    from aeroio.errors import AeroioError

    odo = _odo(checkpoints["aiio"], clean_log)
    odo.add_imu(0.0, np.zeros(3), np.zeros(3))
    with pytest.raises(AeroioError, match="not after the previous"):
        odo.add_imu(0.0, np.zeros(3), np.zeros(3))
    with pytest.raises(AeroioError, match="not finite"):
        odo.add_imu(0.1, np.array([np.nan, 0, 0]), np.zeros(3))
    with pytest.raises(AeroioError, match="finite and ≥ 0"):
        odo.add_rotor(0.1, np.array([-1.0, 0, 0, 0]))


def test_a_command_model_refuses_speeds_in_its_rotor_packets(clean_log, tmp_path):
    """A model trained on motor commands, streamed and exported: a packet above full (rad/s
    sent to it) is one line, a command passes."""
    from aeroio.errors import AeroioError
    from aeroio.models.shipped import shipped_checkpoint
    from aeroio.realtime.backends import OnnxBackend
    from aeroio.realtime.export import export_onnx

    ck = shipped_checkpoint("aiio-sim-cmd")
    odo = _odo(ck, clean_log)
    assert odo.backend.command and not TorchBackend.from_checkpoint(
        shipped_checkpoint("aiio-sim")).command
    odo.add_rotor(0.1, np.full(4, 0.6))
    with pytest.raises(AeroioError, match="1500 above full: this model takes motor commands"):
        odo.add_rotor(0.2, np.full(4, 1500.0))
    assert OnnxBackend(export_onnx(ck, tmp_path / "cmd.onnx")).command


def _shipped_aiio_models():
    """The shipped AI-IO models. The baselines are left out: IMO's predicts displacement (no
    filter), and the AirIO-style network reads the reference's attitude offline (the benchmark
    protocol) but the filter's when streaming, so the two differ by design."""
    import json

    from aeroio.models.shipped import available, weights_dir

    return [n for n in available()
            if json.loads((weights_dir() / f"{n}.json").read_text())["model"]["kind"] == "aiio"]


@pytest.mark.parametrize("name", _shipped_aiio_models())
def test_streaming_equals_offline_under_each_shipped_models_own_settings(clean_log, name):
    """The settings that ship (tuned meas_scale, σ calibration, noises) act in both paths; the
    default FilterConfig() would hide a calibration that only one of them applies."""
    from aeroio.filter.settings import filter_config
    from aeroio.log.types import Rotors
    from aeroio.models.shipped import shipped_checkpoint

    ck = shipped_checkpoint(name)
    cfg = filter_config(ck)
    log = clean_log
    pred = Predictor.from_checkpoint(str(ck))
    if pred.trained_command:  # the command model streams commands
        log = log.replace(rotors=Rotors(log.rotors.t, log.rotors.speed / 3400.0, command=True))
    res, meas = run_odometry(log, OdometryOptions(), cfg, pred)
    odo = Odometry(TorchBackend.from_checkpoint(ck), cfg, init=from_ground_truth(log, log.t0))
    states = replay_log(odo, log)
    np.testing.assert_array_equal([s.t for s in states], res.t)
    # float32 networks batched differently (ensembles, the GRU) agree to ~1e-6 relative; a
    # setting applied in one path only moves the estimate by centimetres or more
    assert np.abs(np.array([s.p for s in states]) - res.p).max() < 1e-4
    assert np.abs(np.array([s.v for s in states]) - res.v).max() < 1e-4
    np.testing.assert_array_equal([m[0] for m in odo.measurements], meas.t)


def test_an_attitude_network_streams_one_attitude_per_window_sample():
    """The AirIO-style network was trained on the attitude of every sample: streaming gives it
    the filter's attitude at the window's end carried back over the window by the gyroscope.
    On a turning flight the attitudes within a window follow the truth's rotation within 3°,
    where one attitude for the whole window would be tens of degrees off at its start."""
    from scipy.spatial.transform import Rotation

    from aeroio.filter.settings import filter_config
    from aeroio.models.shipped import shipped_checkpoint

    cfg = SimConfig(trajectory=TrajectoryConfig(kind="manual", level="medium"), duration=8,
                    seed=4, sensors=AidingConfig(enabled=False))
    log = simulate(cfg)[0]
    ck = shipped_checkpoint("airio-sim")
    backend = TorchBackend.from_checkpoint(ck)
    seen = []
    predict = backend.predict

    def recording(acc, gyr, rot, q):
        seen.append(q[0].astype(np.float64).copy())
        return predict(acc, gyr, rot, q)

    backend.predict = recording
    odo = Odometry(backend, filter_config(ck), init=from_ground_truth(log, log.t0))
    replay_log(odo, log)
    assert len(seen) == len(odo.measurements) > 50
    L, rate = backend.cfg.window, backend.cfg.rate
    worst, spread = 0.0, 0.0
    for q, (tau, *_rest) in zip(seen, odo.measurements, strict=True):
        t = tau + (np.arange(L) - (L - 1)) / rate
        truth = Rotation.from_quat(log.gt.at(t)[1])
        est = Rotation.from_quat(q)
        # each sample's attitude relative to the window's end, against the truth's
        rel_est, rel_true = est[-1].inv() * est, truth[-1].inv() * truth
        worst = max(worst, np.degrees((rel_est * rel_true.inv()).magnitude()).max())
        spread = max(spread, np.degrees(rel_true.magnitude()).max())
    # (the 100 Hz gyroscope integrated over 1 s: 1.9° at worst here; one attitude: 31.6°)
    assert worst < 3.0 and spread > 20.0, (worst, spread)


@pytest.fixture(scope="module")
def norotor_checkpoint(tmp_path_factory, sim_sequences):
    """A tiny AI-IO checkpoint without rotor input (one epoch, 32 windows)."""
    from aeroio.data.splits import split_by_fraction
    from aeroio.models.config import PRESET_MODELS
    from aeroio.train.config import TrainConfig
    from aeroio.train.loop import train

    out = tmp_path_factory.mktemp("norotor")
    cfg = TrainConfig(model=PRESET_MODELS["aiio-norotor"], epochs=1, batch_size=16,
                      max_windows_per_epoch=32, threads=1)
    train(cfg, out, data=split_by_fraction(sim_sequences, (0.7, 0.15, 0.15)))
    return out / "best.pt"


def test_a_network_without_rotor_input_streams_a_log_without_rotors(clean_log,
                                                                   norotor_checkpoint):
    """A vehicle without ESC telemetry runs an IMU-only network: the stream must not wait for
    rotor packets that never come, and it equals `aeroio run` on the same log (which has no
    rotor stream, so both grids start with the IMU)."""
    log = clean_log.replace(rotors=None)
    ck = norotor_checkpoint
    res, meas = run_odometry(log, OdometryOptions(), FilterConfig(),
                             Predictor.from_checkpoint(str(ck)))
    odo = _odo(ck, log)
    states = replay_log(odo, log)
    assert len(meas.t) > 100
    np.testing.assert_array_equal([s.t for s in states], res.t)
    assert np.abs(np.array([s.p for s in states]) - res.p).max() < 1e-6
    np.testing.assert_array_equal([m[0] for m in odo.measurements], meas.t)
    # rotor packets of any motor count are not its input: ignored, not refused
    odo.add_rotor(states[-1].t, np.ones(6))


def test_a_static_start_waits_for_the_first_still_second(checkpoints):
    """A stream joined while the vehicle moves (here 2 s of shaking) starts once one second of
    it is still (by the offline rule's thresholds, which let a last shaking sample in), with
    the gyro bias of that second."""
    from aeroio.geometry import G0

    rng = np.random.default_rng(0)
    odo = Odometry(TorchBackend.from_checkpoint(checkpoints["aiio"]), FilterConfig())
    t = np.arange(0.0, 4.0, 0.005)
    bias = np.array([0.01, -0.02, 0.005])
    started, gyros = None, []
    for ti in t:
        moving = ti < 2.0
        acc = np.array([0.0, 0.0, G0]) + (rng.normal(0, 3.0, 3) if moving else 0.0)
        gyros.append(bias + (rng.normal(0, 1.0, 3) if moving else 0.0))
        s = odo.add_imu(ti, acc, gyros[-1])
        if s is not None and started is None:
            started = s
    assert 2.9 < started.t <= 3.0  # about 1 s after the shaking
    second = (t >= started.t - 1.0 - 1e-9) & (t <= started.t)
    np.testing.assert_allclose(started.bg, np.mean(np.array(gyros)[second], axis=0), atol=1e-12)
    np.testing.assert_allclose(started.v, 0.0)


def test_streamed_aiding_sensors_end_where_aeroio_run_does(checkpoints):
    """GPS, barometer, magnetometer and standstill streamed with the IMU (a fix comes
    gps_delay after its instant, a barometer or magnetometer mean when its interval closes):
    each is applied at its own instant by rolling back, re-applying the later updates, so the
    stream ends in the state ``aeroio run`` reaches, with the same updates at the same times —
    and a GPS outage streams as it runs."""
    from aeroio.filter.kinds import Kind
    from aeroio.filter.sensors.mag import calibrate
    from aeroio.filter.settings import filter_config
    from aeroio.models.shipped import shipped_checkpoint

    cfg = SimConfig(trajectory=TrajectoryConfig(kind="random"), duration=10, seed=5)
    log = simulate(replace(cfg, rotors=replace(cfg.rotors, drop_prob=0.0, burst_rate=0.0)))[0]
    assert set(log.sensors()) == {"mag", "baro", "gps"}
    ck = shipped_checkpoint()
    fcfg = filter_config(ck)  # the shipped settings (tuned σ calibration)
    for outage in (None, (4.0, 7.0)):
        res, _ = run_odometry(log, OdometryOptions(gps_outage=outage), fcfg,
                              Predictor.from_checkpoint(str(ck)))
        odo = Odometry(TorchBackend.from_checkpoint(ck), fcfg, init=from_ground_truth(log),
                       mag_calibration=calibrate(log), gps_outage=outage)
        replay_log(odo, log)
        aid = res.updates[res.updates[:, 6] != Kind.BODY_VELOCITY]
        got = np.array(sorted(odo.aiding))
        np.testing.assert_allclose(got[:, 0], aid[:, 5], atol=1e-12)
        np.testing.assert_array_equal(got[:, 1], aid[:, 6])
        np.testing.assert_array_equal(got[:, 2], aid[:, 0])
        kinds = set(got[:, 1].astype(int))
        assert {Kind.GPS_POSITION, Kind.GPS_VELOCITY, Kind.HEIGHT, Kind.MAGNETOMETER} <= kinds
        if outage is not None:
            gps = got[np.isin(got[:, 1], [Kind.GPS_POSITION, Kind.GPS_VELOCITY]), 0]
            assert not np.any((gps >= 4.0) & (gps < 7.0)) and np.any(gps >= 7.0)
        s = odo.state()
        assert s.t == res.t[-1]
        np.testing.assert_allclose(s.p, res.p[-1], atol=1e-6)
        np.testing.assert_allclose(s.v, res.v[-1], atol=1e-6)
        np.testing.assert_allclose(s.q, res.q[-1], atol=1e-9)
