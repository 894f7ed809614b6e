"""``aeroio tune``: the model's filter settings chosen on its validation split, stored beside the
checkpoint and used by ``aeroio run``."""

import json
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation, Slerp

from aeroio.cli import main
from aeroio.data.sequence import from_log
from aeroio.data.splits import split_by_fraction
from aeroio.errors import AeroioError
from aeroio.eval.tune import TuneConfig, tune
from aeroio.filter.ekf import FilterConfig
from aeroio.filter.settings import load_settings
from aeroio.filter.sources import network
from aeroio.models.inference import Predictor
from aeroio.readers import read_log
from aeroio.train.sources import Source, split_logs


@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory, sim_files):
    """A tiny AI-IO model trained from a config whose sources are files (as users do)."""
    root = tmp_path_factory.mktemp("tune")
    cfg = root / "train.toml"
    cfg.write_text('epochs = 2\nnll_from_epoch = 2\nbatch_size = 32\nmax_windows_per_epoch = 64'
                   f'\nthreads = 1\n[data]\nfractions = [0.5, 0.5, 0.0]\n[[data.sources]]\n'
                   f'path = "{sim_files}/*.h5"\n')
    assert main(["train", str(cfg), "-o", str(root / "run")]) == 0
    return root / "run" / "best.pt"


def test_split_logs_cut_where_training_cuts(sim_files):
    src = (Source(path=str(sim_files / "*.h5")),)
    logs = split_logs(src, (0.6, 0.25, 0.15), 100.0)["val"]
    seqs = [from_log(read_log(p), 100.0) for p in sorted(sim_files.glob("*.h5"))]
    want = split_by_fraction(seqs, (0.6, 0.25, 0.15))["val"]
    assert len(logs) == len(want) == 2
    for log, s in zip(logs, want, strict=True):
        assert log.imu.t[0] == pytest.approx(s.t[0], abs=0.01)
        assert log.imu.t[-1] == pytest.approx(s.t[-1], abs=0.01)
    with pytest.raises(AeroioError, match="unknown split"):
        split_logs(src, (0.6, 0.25, 0.15), 100.0, splits=("holdout",))


def _sigma_scale(models) -> np.ndarray:
    """The σ calibration recomputed independently: per body axis, the RMS of the normalised
    errors of each model's network on its own val logs, all together."""
    from aeroio.models.checkpoint import load_checkpoint
    from aeroio.train.config import TrainConfig

    r2 = []
    for model in models:
        ck = load_checkpoint(model)
        pred = Predictor(ck.model(), ck.model_config)
        d = TrainConfig.of(ck).data
        for log in split_logs(d.sources, d.fractions, d.rate, Path(d.root), ("val",))["val"]:
            m = network(log, pred, 20.0)
            g = log.gt
            v_w = np.stack([np.interp(m.t, g.t, g.v[:, j]) for j in range(3)], axis=1)
            v_b = Slerp(g.t, Rotation.from_quat(g.q))(m.t).inv().apply(v_w)
            sig2 = np.stack([np.diag(S) for S in m.Sigma])
            r2.append((m.z - v_b) ** 2 / sig2)
    return np.sqrt(np.mean(np.concatenate(r2), 0))


def test_tune_calibrates_sigma_and_never_does_worse_than_its_start(tiny_run):
    cfg, rep = tune(tiny_run, TuneConfig(sweeps=1))
    np.testing.assert_allclose(cfg.sigma_scale, _sigma_scale([tiny_run]), rtol=1e-9)
    starts = rep["path"]
    assert len(starts) == 3
    for run in starts:
        steps = run["steps"]
        assert steps[0]["option"] == "start" and steps[1]["option"] == "imu_prior"
        accepted = [min(steps[0]["objective"], steps[1]["objective"])] + [
            p["objective"] for p in steps[2:]]
        assert all(np.diff(accepted) < 0)  # every accepted step improves
        assert run["objective"] == pytest.approx(accepted[-1])
    # the chosen settings are those of the best start, and no start did worse than its origin
    assert rep["objective"] == pytest.approx(min(r["objective"] for r in starts))
    assert len(rep["logs"]) == 2 and rep["split"] == "val"
    # the simulated logs carry a magnetometer and barometer: their settings are searched with
    # them fused (GPS out), each accepted step better than the last, and the last ones chosen
    sensors = rep["sensors"]
    assert sensors[0]["option"] == "start"
    assert all(np.diff([s["objective"] for s in sensors]) < 0)
    for step in sensors[1:]:
        later = [s for s in sensors if s["option"] == step["option"]]
        assert getattr(cfg, step["option"]) == later[-1]["value"]


def test_tune_never_chooses_on_the_test_split():
    with pytest.raises(AeroioError, match="never on 'test'"):
        TuneConfig(split="test")
    with pytest.raises(AeroioError, match="sweeps"):
        TuneConfig(sweeps=0)


def test_tune_cli_stores_settings_that_run_uses(tiny_run, sim_files, tmp_path, capsys):
    assert main(["tune", "-m", str(tiny_run), "--sweeps", "1"]) == 0
    out = capsys.readouterr().out
    assert "σ calibration" in out and "stored in" in out
    rec = json.loads(tiny_run.with_suffix(".json").read_text())
    assert set(rec) >= {"filter", "tune"}
    tuned = load_settings(tiny_run)
    assert tuned != FilterConfig()
    assert main(["run", str(sim_files / "f0.h5"), "-m", str(tiny_run), "-o",
                 str(tmp_path / "r")]) == 0
    used = json.loads(next((tmp_path / "r").glob("*.filter.json")).read_text())["filter"]
    assert FilterConfig.from_dict(used) == tuned
    # a command-line option overrides one field and leaves the rest tuned
    assert main(["run", str(sim_files / "f0.h5"), "-m", str(tiny_run), "--acc-noise", "0.5",
                 "-o", str(tmp_path / "s")]) == 0
    used = json.loads(next((tmp_path / "s").glob("*.filter.json")).read_text())["filter"]
    assert used["acc_noise"] == 0.5 and used["meas_scale"] == tuned.meas_scale
    toml = tmp_path / "f.toml"
    toml.write_text("gate_prob = 0.99\n")
    assert main(["run", str(sim_files / "f0.h5"), "-m", str(tiny_run), "--filter-config",
                 str(toml), "-o", str(tmp_path / "t")]) == 0
    used = json.loads(next((tmp_path / "t").glob("*.filter.json")).read_text())["filter"]
    assert used["gate_prob"] == 0.99 and used["acc_noise"] == tuned.acc_noise
    toml.write_text("gate_prob = 2\n")
    assert main(["run", str(sim_files / "f0.h5"), "-m", str(tiny_run), "--filter-config",
                 str(toml)]) == 2
    assert "gate_prob" in capsys.readouterr().err


def test_a_final_fit_is_tuned_on_the_val_split_of_a_model_trained_without_it(
        tiny_run, tmp_path, capsys):
    """``train --final-fit`` leaves no val split: ``tune`` says so, and ``--choose-with`` a
    model of the recipe trained without it stores that model's choice beside the final fit."""
    from aeroio.models.checkpoint import load_checkpoint

    cfg = json.loads((tiny_run.parent / "config.json").read_text())
    path = tmp_path / "train.json"
    path.write_text(json.dumps(cfg))
    assert main(["train", str(path), "-o", str(tmp_path / "final"), "--final-fit"]) == 0
    assert "final fit: the epoch-2 weights kept" in capsys.readouterr().out
    final = tmp_path / "final" / "best.pt"
    assert list(load_checkpoint(final).data["config"]["data"]["fractions"]) == [1.0, 0.0, 0.0]
    assert main(["tune", "-m", str(final), "--sweeps", "1"]) == 2
    assert "--choose-with" in capsys.readouterr().err
    assert main(["tune", "-m", str(tiny_run), "--choose-with", str(final)]) == 2
    assert "trained on its val split" in capsys.readouterr().err
    other = tmp_path / "other.json"
    other.write_text(json.dumps({**cfg, "model": {**cfg["model"], "window": 50}}))
    assert main(["train", str(other), "-o", str(tmp_path / "other"), "--epochs", "1"]) == 0
    assert main(["tune", "-m", str(final), "--choose-with", str(tmp_path / "other" / "best.pt")
                 ]) == 2
    assert "its network differs" in capsys.readouterr().err
    assert main(["tune", "-m", str(final), "--choose-with", str(tiny_run), "--sweeps", "1"]) == 0
    rec = json.loads(final.with_suffix(".json").read_text())
    want, report = tune(tiny_run, TuneConfig(sweeps=1))
    assert load_settings(final) == want
    assert rec["tune"]["chosen_with"] == str(tiny_run)
    assert [r["log"] for r in rec["tune"]["logs"]] == [r["log"] for r in report["logs"]]
    # the folds of a cross-validation choose together: --choose-with repeated, each val log
    # predicted by its own model (here a second seed: the same logs twice)
    assert main(["train", str(path), "-o", str(tmp_path / "s2"), "--seed", "2"]) == 0
    second = tmp_path / "s2" / "best.pt"
    assert main(["tune", "-m", str(final), "--choose-with", str(tiny_run), "--choose-with",
                 str(second), "--sweeps", "1"]) == 0
    both = json.loads(final.with_suffix(".json").read_text())["tune"]
    assert both["chosen_with"] == [str(tiny_run), str(second)]
    assert [r["log"] for r in both["logs"]] == [r["log"] for r in report["logs"]] * 2
    np.testing.assert_allclose(load_settings(final).sigma_scale,
                               _sigma_scale([tiny_run, second]), rtol=1e-9)
    assert not np.allclose(_sigma_scale([second]), _sigma_scale([tiny_run]))


def test_the_sensor_stage_judges_each_sensor_at_its_best_noise_and_turns_it_off_only_by_a_margin(
        monkeypatch):
    """A synthetic objective: the barometer at σ 3 m beats it at the default σ, and off beats
    both by 4 % (inside the margin: kept on, at σ 3); the magnetometer off wins by 15 % (off).
    The noise is searched before the switch, so the barometer is judged at σ 3."""
    from aeroio.eval import tune as T

    def objective(cases, cfg, aided=False):
        j = 1.0 if cfg.mag else 0.85
        j *= 0.96 * 0.9 if not cfg.baro else (0.9 if cfg.baro_sigma == 3.0 else 1.0)
        return j, []

    monkeypatch.setattr(T, "objective", objective)
    trail: list[dict] = []
    start = FilterConfig()
    cfg, j, _ = T._descend([], start, objective([], start)[0], [], T.SENSOR_GRIDS, trail,
                           lambda name: None, aided=True, off_margin=T.SWITCH_OFF_MARGIN)
    assert (cfg.mag, cfg.baro, cfg.baro_sigma) == (False, True, 3.0)
    assert [s["option"] for s in trail] == ["baro_sigma", "mag"]
    assert j == pytest.approx(0.85 * 0.9)
