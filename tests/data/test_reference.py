"""Training against a velocity reference other than motion capture: the GPS-grade reference
model, the estimate of its latency and noise, and how targets are conditioned."""

import json
from dataclasses import replace

import numpy as np
import pytest
import torch
from scipy.spatial.transform import Rotation

from aeroio.data.reference import (
    ReferenceConfig,
    ReferenceFit,
    compensate,
    degrade,
    estimate,
    mark,
    pooled,
)
from aeroio.data.sequence import from_log
from aeroio.data.windows import WindowConfig, WindowSet
from aeroio.errors import AeroioError
from aeroio.log.types import GroundTruth
from aeroio.sim.gps import GpsReference, gps_reference
from aeroio.train.config import TrainConfig
from aeroio.train.losses import gaussian_nll
from tests.conftest import analytic_log


@pytest.fixture(scope="module")
def circle():
    return analytic_log(duration=90.0, rate=200.0, radius=3.0, period=6.0, heave=0.8)


def test_gps_reference_delays_samples_and_adds_its_noise_and_bias(circle):
    gt = circle.gt
    exact = gps_reference(gt, GpsReference(noise=0.0, bias=0.0, latency=0.3, rate=5.0),
                          np.random.default_rng(0))
    np.testing.assert_allclose(np.diff(exact.t), 0.2, atol=1e-9)
    # the value stamped t reports the closed-form velocity 0.3 s earlier (circle: v(t) analytic)
    w = 2 * np.pi / 6.0
    tau = exact.t - 0.3
    np.testing.assert_allclose(exact.v[:, 0], -3.0 * w * np.sin(w * tau), atol=2e-3)
    spec = GpsReference(noise=0.2, bias=0.1, bias_tau=2.0, latency=0.0, rate=50.0)
    noisy = gps_reference(gt, spec, np.random.default_rng(1))
    err = noisy.v - np.stack([np.interp(noisy.t, gt.t, gt.v[:, j]) for j in range(3)], axis=1)
    assert np.std(err) == pytest.approx(np.hypot(0.2, 0.1), rel=0.08)
    # the bias part is correlated over its time constant, the white part is not
    lag = 25  # 0.5 s at 50 Hz
    c = np.mean([np.corrcoef(err[:-lag, j], err[lag:, j])[0, 1] for j in range(3)])
    assert c == pytest.approx(0.1**2 / (0.2**2 + 0.1**2) * np.exp(-0.5 / 2.0), abs=0.06)


@pytest.mark.parametrize("latency,noise,rate", [(0.2, 0.2, 5.0), (0.1, 0.1, 10.0),
                                                (0.0, 0.05, 20.0)])
def test_estimate_recovers_latency_and_noise(circle, latency, noise, rate):
    spec = GpsReference(noise=noise, rate=rate, latency=latency, bias=0.05)
    log = circle.replace(gt=gps_reference(circle.gt, spec, np.random.default_rng(2)))
    fit = estimate(log)
    assert fit.latency == pytest.approx(latency, abs=0.02)
    np.testing.assert_allclose(fit.noise, noise, rtol=0.15)


def test_estimate_of_exact_truth_finds_no_latency(circle):
    fit = estimate(circle)
    assert abs(fit.latency) < 0.005 and np.all(fit.noise < 0.01)


@pytest.mark.parametrize("latency", [0.0275, 0.1275])
def test_a_latency_between_the_grids_steps_is_found_and_jittered_stamps_do_not_bias_it(
        circle, latency):
    """The truth's velocity and position, delayed by a latency halfway between two 5 ms grid
    points (the attitude on time, as a receiver's velocity beside the flight controller's
    attitude is) and sampled at jittered instants (20 Hz ± 15 ms): the parabola through the
    grid's best point finds it to a fifth of a step, and the increments' uneven lengths
    (gravity's share of the IMU's velocity change differs between them) leave the estimate and
    the noise where they are."""
    g = circle.gt
    rng = np.random.default_rng(5)
    t = np.cumsum(0.05 + rng.uniform(-0.015, 0.015, 1700)) + 1.0
    t = t[t < g.t[-1] - 1.0]
    (p, _, v), q = g.at(t), g.at(t + latency)[1]
    log = circle.replace(gt=GroundTruth(t + latency, p, q, v))
    fit = estimate(log)
    assert fit.latency == pytest.approx(latency, abs=0.001)
    assert np.all(fit.noise < 0.01)


def test_compensate_moves_the_velocity_earlier_and_leaves_the_attitude(circle):
    # a delayed reference on a yawing flight (the circle turns 60°/s): compensated, its
    # body-frame velocity is the truth's; moving the attitude too would rotate it by ~15°
    spec = GpsReference(noise=0.0, bias=0.0, latency=0.25, rate=50.0)
    ref = circle.replace(gt=gps_reference(circle.gt, spec, np.random.default_rng(0)))
    cfg = ReferenceConfig(source="gps-receiver", latency=0.25, noise=0.1)
    out, applied = compensate(ref, cfg, None)
    assert applied == {"latency": 0.25, "noise": [0.1, 0.1, 0.1]}
    seq, truth = from_log(out, 100.0), from_log(circle, 100.0)
    i = np.searchsorted(truth.t, seq.t)
    err = np.abs(seq.v_b - truth.v_b[i]).max()
    raw = np.abs(from_log(ref, 100.0).v_b - truth.v_b[np.searchsorted(truth.t,
                                                                       from_log(ref, 100.0).t)])
    assert err < 0.05 and raw.max() > 0.5  # (grid offsets: the truth is taken 5 ms apart)
    auto = ReferenceConfig(source="gps-receiver", latency="auto", noise="auto")
    _, applied = compensate(circle, auto, ReferenceFit(0.1, np.array([0.1, 0.2, 0.3])))
    assert applied == {"latency": 0.1, "noise": [0.1, 0.2, 0.3]}
    assert pooled([None, ReferenceFit(0.1, np.ones(3)), ReferenceFit(0.3, 3 * np.ones(3))],
                  "x").latency == pytest.approx(0.2)
    with pytest.raises(AeroioError, match="x: no log is long enough"):
        pooled([None], "x")
    with pytest.raises(AeroioError, match="too short"):
        estimate(circle.crop(0.0, 3.0))


def test_degrade_is_reproducible_and_keeps_no_reference_error(circle):
    cfg = ReferenceConfig(source="gps-grade", degrade=GpsReference(seed=4))
    a, b = degrade(circle, cfg), degrade(circle, cfg)
    np.testing.assert_array_equal(a.gt.v, b.gt.v)
    assert a.gt.t.size < circle.gt.t.size / 30  # 5 Hz from 200 Hz
    with pytest.raises(AeroioError, match="training needs ground truth \\(or a velocity reference"):
        degrade(circle.replace(gt=None), cfg)


def test_mark_rotates_the_reference_variance_into_the_body_and_masks_gaps(circle):
    # a reference with a 2 s hole; noise σ = (0.1, 0.2, 0.3) m/s on the world axes
    gt = circle.gt
    keep = (gt.t < 30.0) | (gt.t > 32.0)
    ref = circle.replace(gt=GroundTruth(gt.t[keep], gt.p[keep], gt.q[keep], gt.v[keep]))
    seq = from_log(ref, 100.0)
    cfg = ReferenceConfig(source="gps-receiver", max_gap=0.5)
    out = mark(seq, ref, cfg, np.array([0.1, 0.2, 0.3]))
    # the samples around the hole are 29.995 and 32.005 s: masked more than 0.5 s from both
    inside = (seq.t > 30.495 + 1e-6) & (seq.t < 31.505 - 1e-6)
    np.testing.assert_array_equal(~out.target_ok, inside)
    R = Rotation.from_quat(seq.q).as_matrix()
    for n in (0, 777, 4000):
        cov_b = R[n].T @ np.diag([0.01, 0.04, 0.09]) @ R[n]
        np.testing.assert_allclose(out.target_var[n], np.diag(cov_b), rtol=1e-10)
    w = WindowSet([out], WindowConfig(length=100))
    ends_t = out.t[w.ends]
    assert not np.any((ends_t > 30.495 + 1e-6) & (ends_t < 31.505 - 1e-6))
    assert len(w) == int(out.target_ok[99:].sum())
    np.testing.assert_allclose(w.batch(np.array([5]))["ref_var"][0, -1],
                               out.target_var[w.ends[5]], rtol=1e-6)


def test_nll_with_target_variance_is_the_gaussian_of_the_summed_variance():
    pred, tgt = torch.tensor([[0.3, -0.2, 1.0]]), torch.tensor([[0.0, 0.1, 0.5]])
    logsig = torch.log(torch.tensor([[0.2, 0.3, 0.4]]))
    var_ref = torch.tensor([[0.04, 0.01, 0.0]])
    var = torch.tensor([[0.04 + 0.04, 0.09 + 0.01, 0.16]])
    want = float((((pred - tgt) ** 2) / var + torch.log(var)).sum())
    assert float(gaussian_nll(pred, logsig, tgt, var_ref)) == pytest.approx(want, rel=1e-6)
    assert float(gaussian_nll(pred, logsig, tgt, torch.zeros(1, 3))) == pytest.approx(
        float(gaussian_nll(pred, logsig, tgt)), rel=1e-6)


@pytest.mark.parametrize("bad,match", [
    ({"source": "radar"}, "reference source"),
    ({"latency": "soon"}, "reference latency"),
    ({"noise": -0.1}, "reference noise"),
    ({"max_gap": 0}, "max_gap"),
    ({"degrade": {"rate": 0}}, "degrade option rate"),
    ({"degrade": {"noise": float("nan")}}, "degrade option noise"),
])
def test_reference_options_are_validated(bad, match):
    with pytest.raises(AeroioError, match=match):
        ReferenceConfig(**bad)


def test_training_against_a_degraded_reference_records_what_it_applied(tmp_path, sim_files):
    from aeroio.cli import main
    from aeroio.models.checkpoint import load_checkpoint

    cfg = tmp_path / "cfg.toml"
    cfg.write_text('epochs = 1\nbatch_size = 16\nthreads = 1\nmax_windows_per_epoch = 32\n'
                   'nll_from_epoch = 1\n[data]\nfractions = [0.6, 0.4, 0.0]\n[[data.sources]]\n'
                   f'path = "{sim_files}/*.h5"\n[data.reference]\nsource = "gps-grade"\n'
                   'latency = "auto"\nnoise = "auto"\n[data.reference.degrade]\nlatency = 0.2\n')
    assert main(["train", str(cfg), "-o", str(tmp_path / "run")]) == 0
    res = json.loads((tmp_path / "run" / "result.json").read_text())
    fits = res["reference_fits"]
    assert len(fits) == 2 and all(f["estimated"] for f in fits)
    assert all(0.1 < f["latency"] < 0.3 for f in fits)
    ck = load_checkpoint(tmp_path / "run" / "best.pt")
    assert TrainConfig.of(ck).data.reference.source == "gps-grade"
    assert TrainConfig.of(ck).data.reference.degrade == GpsReference(latency=0.2)
    assert ck.data["reference_fits"] == fits
    # the record round-trips through the config's dictionary form
    assert TrainConfig.from_dict(TrainConfig.of(ck).to_dict()) == TrainConfig.of(ck)
    assert replace(TrainConfig.of(ck).data.reference, source="gps-receiver",
                   degrade=None).source == "gps-receiver"


def test_the_record_says_what_a_model_was_trained_against(capsys):
    from aeroio.cli import main
    from aeroio.data.reference import describe

    assert describe(ReferenceConfig()).startswith("ground truth")
    gps = ReferenceConfig(source="gps-grade", latency="auto", noise=0.2,
                          degrade=GpsReference())
    assert describe(gps) == ("a GPS-grade reference made from ground truth (5 Hz, noise 0.2 "
                             "m/s, bias 0.1 m/s over 30 s, latency 200 ms); latency estimated "
                             "per log, noise 0.2 m/s")
    assert describe(ReferenceConfig(source="fc-estimate")) == (
        "the flight controller's velocity estimate, used as it is")
    assert main(["models"]) == 0
    assert capsys.readouterr().out.count("trained against ground truth") >= 4
