import json
from dataclasses import replace

import numpy as np
import pytest

from aeroio.cli import main


def test_evaluate_writes_table_plots_and_report(tmp_path, sim_files, checkpoints, capsys):
    args = ["evaluate", f"patterns={sim_files / 'f0.h5'}", f"patterns={sim_files / 'f1.h5'}",
            str(sim_files / "f1.h5"), "-o", str(tmp_path / "ev")]
    for name, ck in checkpoints.items():
        args += ["-m", f"{name}={ck}"]
    assert main(args) == 0
    data = json.loads((tmp_path / "ev" / "results.json").read_text())
    rows = data["results"]
    assert set(rows) == {"patterns", "sim-fpv5-circle-s201", "Average"}
    methods = set(rows["patterns"])
    assert methods == {"IMU preintegration", "aiio Net", "aiio EKF", "airio Net", "airio EKF",
                       "imo Net"}
    for m in rows["patterns"].values():
        assert np.isfinite(m["ate"]) and np.isfinite(m["ave"])
    html = (tmp_path / "ev" / "report.html").read_text()
    assert "<table>" in html and "<b>" in html and ".trajectory.png" in html
    assert len(list((tmp_path / "ev").glob("*.png"))) >= 2 * 2 + 5 * 2
    # every learned method has its figures, the IMO-style displacement network included
    for tag in ("aiio_Net", "aiio_EKF", "airio_Net", "imo_Net"):
        assert list((tmp_path / "ev").glob(f"*.{tag}.velocity.png")), tag
        assert list((tmp_path / "ev").glob(f"*.{tag}.calibration.png")), tag
    assert data["meta"]["torch"] and data["meta"]["methods"][0]["kind"] == "preintegration"


def test_ablate_reports_mean_std_and_improvement(tmp_path, sim_files, checkpoints):
    cfg = tmp_path / "ablate.toml"
    cfg.write_text(
        'epochs = 1\nbatch_size = 16\nmax_windows_per_epoch = 32\nthreads = 1\n'
        'variants = ["aiio", "aiio-tcn"]\nseeds = [0, 1]\n'
        f'finetune_from = "{checkpoints["aiio"]}"\nfractions = [0.5, 1.0]\n'
        f'[data]\nfractions = [0.6, 0.2, 0.2]\n[[data.sources]]\npath = "{sim_files}/*.h5"\n')
    assert main(["ablate", str(cfg), "-o", str(tmp_path / "ab")]) == 0
    s = json.loads((tmp_path / "ab" / "ablation.json").read_text())
    for v in s["variants"].values():
        assert len(v["rmse"]) == 2
        assert v["mean"] == pytest.approx(np.mean(v["rmse"]))
        assert v["std"] == pytest.approx(np.std(v["rmse"]))
    tcn, ref = s["variants"]["aiio-tcn"]["mean"], s["variants"]["aiio"]["mean"]
    assert s["variants"]["aiio-tcn"]["reference_improvement_pct"] == pytest.approx(
        100 * (tcn - ref) / tcn)
    assert len(s["finetune"]["scratch"]) == 2 and (tmp_path / "ab" / "finetune.png").exists()
    assert "± " in (tmp_path / "ab" / "ablation.md").read_text()


def test_evaluate_needs_ground_truth(tmp_path, sim_files, capsys):
    from aeroio.log.native import read_native, write_native

    log = read_native(sim_files / "f0.h5")
    path = write_native(replace(log, gt=None), tmp_path / "nogt.h5")
    assert main(["evaluate", str(path), "-o", str(tmp_path / "ev")]) == 2
    assert "needs ground truth" in capsys.readouterr().err


def test_report_explains_its_metrics_methods_and_figures(tmp_path, sim_files, checkpoints):
    assert main(["evaluate", str(sim_files / "f0.h5"), "-m", f"aiio={checkpoints['aiio']}",
                 "-o", str(tmp_path / "ev"), "--no-plots"]) == 0
    html = (tmp_path / "ev" / "report.html").read_text()
    md = (tmp_path / "ev" / "report.md").read_text()
    for text in (html, md):
        assert "RMSE of the 3-D position error" in text and "ground-truth attitude" in text
        assert "NEES" in text and "mean is 3" in text
