import dataclasses

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from aeroio.cli import main


def test_run_writes_trajectory_and_reports_metrics(tmp_path, sim_files, checkpoints, capsys):
    log = sim_files / "f0.h5"
    assert main(["run", str(log), "--velocity-source", "gt-noisy", "-o", str(tmp_path / "a")]) == 0
    out = capsys.readouterr().out
    assert "ATE" in out and "AVE" in out
    tum = next((tmp_path / "a").glob("*.tum"))
    rows = np.loadtxt(tum)
    assert rows.shape[1] == 8
    np.testing.assert_allclose(np.linalg.norm(rows[:, 4:8], axis=1), 1.0, atol=1e-9)
    for ext in ("velocity.csv", "biases.csv", "cov_diag.csv", "updates.csv", "filter.json"):
        assert list((tmp_path / "a").glob(f"*.{ext}")), ext
    assert main(["run", str(log), "-m", str(checkpoints["aiio"]), "-o", str(tmp_path / "b")]) == 0
    assert "(network on onnx)" in capsys.readouterr().out


def test_run_in_bf16_says_what_ran(tmp_path, sim_files, checkpoints, capsys):
    from aeroio.models.inference import bf16_supported

    log = sim_files / "f0.h5"
    assert main(["run", str(log), "-m", str(checkpoints["aiio"]), "--precision", "bf16",
                 "-o", str(tmp_path / "b")]) == 0
    out = capsys.readouterr().out
    if bf16_supported():
        assert "(network bf16 on torch)" in out
    else:
        assert "no bf16 units: the network runs in fp32" in out and "(network on onnx)" in out
    assert main(["run", str(log), "--precision", "fp16"]) == 2


def test_run_with_the_shipped_default_model_and_static_start(tmp_path, capsys):
    from aeroio.log.native import write_native
    from aeroio.sim.simulate import SimConfig, simulate
    from aeroio.sim.trajectories import TrajectoryConfig

    log, _ = simulate(SimConfig(trajectory=TrajectoryConfig(kind="manual", level="low"),
                                duration=8, seed=3))
    path = write_native(log, tmp_path / "f.h5")
    assert main(["run", str(path), "--init", "static", "-o", str(tmp_path / "o")]) == 0
    out = capsys.readouterr().out
    assert "yaw + translation alignment" in out and "(network on onnx)" in out
    assert out.startswith("model: aiio-sim (recommended for this log: trained on this vehicle")
    # without -m, a log the default cannot take runs with the model recommended for it
    nor = write_native(log.replace(rotors=None), tmp_path / "nor.h5")
    assert main(["run", str(nor), "-o", str(tmp_path / "n")]) == 0
    out = capsys.readouterr().out
    assert out.startswith("model: airio-sim (recommended for this log: no rotor speeds")
    assert "AVE" in out


def test_run_bad_inputs(tmp_path, sim_files, capsys):
    assert main(["run", str(sim_files / "f0.h5"), "--init", "sideways"]) == 2
    err = capsys.readouterr().err
    assert "--init" in err and "sideways" in err
    assert main(["run", str(tmp_path / "missing.h5")]) == 2
    assert "file not found" in capsys.readouterr().err


def test_run_warns_when_a_per_motor_model_gets_collective_rotor_data(tmp_path, capsys):
    from aeroio.log.native import write_native
    from aeroio.log.types import Rotors
    from aeroio.sim.simulate import SimConfig, simulate
    from aeroio.sim.trajectories import TrajectoryConfig

    log, _ = simulate(SimConfig(trajectory=TrajectoryConfig(kind="circle"), duration=6, seed=4))
    w = np.sqrt(np.mean(log.rotors.speed**2, axis=1, keepdims=True)) * np.ones((1, 4))
    coll = log.replace(rotors=Rotors(log.rotors.t, w, collective=True))
    path = write_native(coll, tmp_path / "coll.h5")
    assert main(["run", str(path), "-m", "aiio-sim", "-o", str(tmp_path / "o")]) == 0
    assert "only a collective" in capsys.readouterr().err
    assert main(["run", str(path), "-m", "aiio-sim", "--velocity-source", "gt-noisy", "-o",
                 str(tmp_path / "p")]) == 0
    assert "collective" not in capsys.readouterr().err


def test_run_names_an_unknown_model(tmp_path, sim_files, capsys):
    assert main(["run", str(sim_files / "f0.h5"), "-m", "aiio-nowhere"]) == 2
    err = capsys.readouterr().err
    assert "aiio-nowhere" in err and "aiio-sim" in err and err.count("\n") == 1


@pytest.mark.parametrize("args, hint", [
    (["run", "{log}", "--update-rate", "0"], "update_rate"),
    (["run", "{log}", "--gate-prob", "1.5"], "gate_prob"),
    (["replay", "{log}", "--speed", "0"], "--speed"),
    (["replay", "{log}", "--init", "foo"], "--init"),
    (["live", "--listen", "localhost"], "--listen"),
    (["live", "--listen", "127.0.0.1:99999"], "--listen"),
    (["evaluate", "{log}", "--part", "0.5", "1.5"], "--part"),
    (["simulate", "-o", "{tmp}/x.h5", "--imu-rate", "0"], "--imu-rate"),
    (["simulate", "-o", "{tmp}/x.h5", "--duration", "-1"], "--duration"),
    (["simulate-dataset", "-o", "{tmp}/d", "--n-flights", "0"], "--n-flights"),
    (["simulate-dataset", "-o", "{tmp}/d", "--trajectory", "loop"], "--trajectory"),
    (["simulate-dataset", "-o", "{tmp}/d", "--vertical", "-1"], "--vertical"),
    (["simulate-dataset", "-o", "{tmp}/d", "--max-accel", "0"], "--max-accel"),
    (["run", "{log}", "--gps-outage", "soon"], "--gps-outage"),
    (["run", "{log}", "--gps-outage", "5:2"], "--gps-outage"),
    (["run", "{log}", "--gps-outage", "nan"], "--gps-outage"),
    (["run", "{log}", "--gps-outage", "100"], "--gps-outage"),  # after the log's end
    (["run", "{log}", "--baro-sigma", "-1"], "baro_sigma"),
    (["run", "{log}", "--gps-delay", "5"], "gps_delay"),
    # usage errors: one line too, not Typer's framed box
    (["run", "{log}", "--bogus"], "No such option: --bogus"),
    (["run", "{log}", "--gps-outage", "5", "8"], "unexpected extra argument"),
    (["run"], "Missing argument 'log'"),
    (["run", "{log}", "--precision", "int4"], "'--precision'"),
    (["run", "{log}", "--update-rate", "fast"], "'--update-rate'"),
    (["nosuch"], "No such command 'nosuch'"),
])
def test_nonsense_options_are_refused_naming_the_option(args, hint, sim_files, tmp_path, capsys):
    args = [a.format(log=sim_files / "f0.h5", tmp=tmp_path) for a in args]
    assert main(args) == 2
    err = capsys.readouterr().err
    assert hint in err and "Traceback" not in err
    assert err.count("\n") == 1 and err.startswith("aeroio"), err


def test_models_lists_every_shipped_model_with_its_figures(capsys):
    from aeroio.models.shipped import available

    assert main(["models"]) == 0
    out = capsys.readouterr().out
    for name in available():
        assert name in out
    assert "(default)" in out and "val network RMSE" in out and "filter tuned" in out
    blocks: dict[str, str] = {}
    for line in out.splitlines():
        if not line.startswith(" "):
            name = line.split(":")[0].split(" ")[0]
        blocks[name] = blocks.get(name, "") + line + "\n"
    # a final fit has no val split of its own: its filter was chosen with the model trained
    # without it, and the listing says so instead of quoting that model's figures as its own
    final = blocks["aiio-indiflight"]
    assert "a final fit on train and val" in final and "val network RMSE" not in final
    assert "filter chosen with aiio-indiflight/ensemble.pt (its val EKF AVE" in final
    assert "final fit" not in blocks["aiio-dido"] and "val EKF AVE" in blocks["aiio-dido"]


def test_run_writes_an_mcap_that_ros_tools_and_aeroio_read_back(tmp_path, sim_files, capsys):
    from rosbags.highlevel import AnyReader

    from aeroio.readers import read_log
    from aeroio.readers.rosbag import typestore

    log = sim_files / "f0.h5"
    assert main(["run", str(log), "--velocity-source", "gt-noisy", "-o", str(tmp_path),
                 "--mcap"]) == 0
    assert "MCAP for Foxglove/RViz" in capsys.readouterr().out
    bag = next(tmp_path.glob("*-mcap"))  # OUTPUT/NAME-mcap
    assert list(bag.glob("*.mcap"))
    tum = np.loadtxt(next(tmp_path.glob("*.tum")))
    biases = np.loadtxt(next(tmp_path.glob("*.biases.csv")), delimiter=",", skiprows=1)
    cov = np.loadtxt(next(tmp_path.glob("*.cov_diag.csv")), delimiter=",", skiprows=1)
    with AnyReader([bag], default_typestore=typestore(ros1=False)) as r:
        got = {}
        for conn, t_ns, raw in r.messages():
            got.setdefault(conn.topic, []).append((t_ns, r.deserialize(raw, conn.msgtype)))
    odom = got["/aeroio/odometry"]
    assert len(odom) == tum.shape[0]
    k = len(odom) // 2
    t_ns, m = odom[k]
    assert t_ns == round(tum[k, 0] * 1e9)
    p = m.pose.pose.position
    np.testing.assert_allclose([p.x, p.y, p.z], tum[k, 1:4], atol=1e-9)
    o = m.pose.pose.orientation
    np.testing.assert_allclose([o.x, o.y, o.z, o.w], tum[k, 4:8], atol=1e-9)
    # pose covariance (x y z, rot x y z) from the filter's position and attitude variances
    np.testing.assert_allclose(np.diag(m.pose.covariance.reshape(6, 6)),
                               np.r_[cov[k, 7:10], cov[k, 1:4]], rtol=1e-9)
    b = got["/aeroio/gyr_bias"][k][1].vector
    np.testing.assert_allclose([b.x, b.y, b.z], biases[k, 4:7], atol=1e-12)
    assert len(got["/aeroio/nis"]) > 10
    # the input streams are a flight log aeroio reads again
    back, src = read_log(bag), read_log(log)
    np.testing.assert_allclose(back.imu.acc, src.imu.acc, atol=1e-12)
    np.testing.assert_allclose(back.imu.t, src.imu.t, atol=1e-9)
    np.testing.assert_allclose(back.rotors.speed, src.rotors.speed, atol=0.06)
    assert main(["run", str(log), "--velocity-source", "gt-noisy", "-o", str(tmp_path),
                 "--mcap"]) == 2
    assert "exists" in capsys.readouterr().err


def test_given_start_values_from_the_command_line(tmp_path, sim_files, capsys):
    import json

    from aeroio.readers import read_log

    log = sim_files / "f0.h5"
    src = read_log(log)
    v0, p0 = src.gt.v[0], src.gt.p[0]
    yaw = np.degrees(np.arctan2(*(Rotation.from_quat(src.gt.q[0]).apply([1, 0, 0])[[1, 0]])))
    args = ["run", str(log), "--velocity-source", "gt-noisy", "--init", "given", "-o",
            str(tmp_path), "--start-position", *map(str, p0), "--start-velocity", *map(str, v0),
            "--start-yaw", str(yaw)]
    assert main(args) == 0
    init = json.loads(next(tmp_path.glob("*.filter.json")).read_text())["init"]
    np.testing.assert_allclose(init["p"], p0)
    np.testing.assert_allclose(init["v"], v0)
    # heading as given, roll and pitch from gravity: close to the true start attitude
    err = Rotation.from_quat(init["q"]).inv() * Rotation.from_quat(src.gt.q[0])
    assert np.degrees(err.magnitude()) < 3.0
    capsys.readouterr()
    assert main(["run", str(log), "--start-yaw", "10"]) == 2
    assert "--init gt starts from ground truth" in capsys.readouterr().err
    assert main(["run", str(log), "--init", "static", "--start-velocity", "1", "0", "0"]) == 2
    assert "--start-velocity needs --init given" in capsys.readouterr().err


@pytest.mark.parametrize("command", ["run", "evaluate", "replay", "live"])
def test_every_filter_field_is_an_option_with_its_docstring(command, capsys, monkeypatch):
    import dataclasses

    from aeroio.cli.options import field_docs
    from aeroio.filter.config import FilterConfig

    monkeypatch.setenv("COLUMNS", "200")
    assert main([command, "--help"]) == 0
    text = " ".join(capsys.readouterr().out.replace("│", " ").split())
    docs = field_docs(FilterConfig)
    for f in dataclasses.fields(FilterConfig):
        assert f"--{f.name.replace('_', '-')}" in text, f.name
        assert " ".join(docs[f.name].split()[:3]) in text, f.name
    assert "--filter-config" in text


def test_filter_options_reach_the_filter(tmp_path, sim_files):
    import json

    assert main(["run", str(sim_files / "f0.h5"), "--velocity-source", "gt-noisy", "-o",
                 str(tmp_path), "--update-rate", "10", "--no-update-heading",
                 "--sigma-scale", "1", "2", "3", "--recover-after", "4"]) == 0
    cfg = json.loads(next(tmp_path.glob("*.filter.json")).read_text())["filter"]
    assert cfg["update_rate"] == 10 and cfg["update_heading"] is False
    assert cfg["sigma_scale"] == [1, 2, 3] and cfg["recover_after"] == 4


def test_a_command_option_may_not_shadow_a_filter_field():
    from aeroio.cli.options import filter_options

    def cmd(acc_noise: float = 1.0, filter_settings=None):
        return None

    with pytest.raises(TypeError, match="clash"):
        filter_options(cmd)


def test_the_tum_trajectory_is_what_evo_ape_reads(tmp_path, sim_files, capsys):
    """evo's own command line (GPL-3.0, a test oracle from the dev extra) scores the TUM file
    `aeroio run` writes as aeroio does: same ATE without alignment."""
    import re
    import subprocess
    import sys
    from pathlib import Path

    from aeroio.eval.metrics import compute
    from aeroio.readers import read_log

    log = read_log(sim_files / "f0.h5")
    assert main(["run", str(sim_files / "f0.h5"), "--velocity-source", "gt-noisy", "-o",
                 str(tmp_path)]) == 0
    capsys.readouterr()
    est = next(tmp_path.glob("*.tum"))
    g = log.gt
    gt = tmp_path / "gt.tum"
    np.savetxt(gt, np.column_stack([g.t, g.p, g.q]), fmt="%.9f")
    evo = Path(sys.executable).parent / "evo_ape"
    out = subprocess.run([str(evo), "tum", str(gt), str(est), "--t_max_diff", "0.003"],
                         capture_output=True, text=True, check=True).stdout
    rmse = float(re.search(r"rmse\s+([0-9.]+)", out).group(1))
    rows = np.loadtxt(est)
    ours = compute(rows[:, 0], rows[:, 1:4], np.zeros((rows.shape[0], 3)), g, rows[:, 4:8]).ate
    assert rmse == pytest.approx(ours, rel=2e-3)


def test_run_without_a_reference_starts_static_or_at_rest_and_says_so(tmp_path, capsys):
    """A blackbox log has no reference: run starts static when the first second is still,
    else at rest with the attitude from gravity — and exits 0 either way."""
    from aeroio.log.native import write_native
    from aeroio.sim.simulate import SimConfig, simulate
    from aeroio.sim.trajectories import TrajectoryConfig

    log, _ = simulate(SimConfig(trajectory=TrajectoryConfig(kind="manual", level="medium"),
                                duration=10, seed=4))
    still = write_native(log.replace(gt=None), tmp_path / "still.h5")
    assert main(["run", str(still), "-m", "airio-sim", "-o", str(tmp_path / "a")]) == 0
    out = capsys.readouterr().out
    assert "no reference in the log: starting static" in out and "ATE" not in out
    flying = write_native(log.crop(log.t0 + 4.0, log.t1).replace(gt=None), tmp_path / "fly.h5")
    assert main(["run", str(flying), "-m", "airio-sim", "-o", str(tmp_path / "b")]) == 0
    assert "starting at rest, attitude from gravity" in capsys.readouterr().out


def test_run_takes_the_gap_and_session_options(tmp_path, sim_files, capsys):
    log = sim_files / "f0.h5"
    assert main(["run", str(log), "--velocity-source", "gt-noisy", "--max-imu-gap", "0.1",
                 "-o", str(tmp_path / "a")]) == 0
    capsys.readouterr()
    assert main(["run", str(log), "--velocity-source", "gt-noisy", "--session", "2",
                 "-o", str(tmp_path / "b")]) == 2
    assert "--session 2: native logs hold one session" in capsys.readouterr().err
    assert main(["run", str(log), "--max-imu-gap", "-1", "-o", str(tmp_path / "c")]) == 2
    assert "--max-imu-gap must be > 0" in capsys.readouterr().err


def test_run_fuses_every_sensor_of_the_log_and_says_what_became_of_each(tmp_path, sim_files,
                                                                          capsys):
    """A simulated log has a magnetometer, barometer and GPS: ``run`` fuses them by default,
    ``--no-gps`` and the like leave one out, ``--gps-outage`` reports the error against time
    since it began, and the update records name each update's kind."""
    import json

    log = sim_files / "f0.h5"
    assert main(["run", str(log), "-o", str(tmp_path / "a")]) == 0
    out = capsys.readouterr().out
    for what in ("GPS: gps-position", "barometer: baro", "magnetometer: mag-field"):
        assert what in out, out
    upd = np.loadtxt(next((tmp_path / "a").glob("*.updates.csv")), delimiter=",", skiprows=1)
    assert set(upd[:, 6].astype(int)) >= {0, 1, 2, 3, 5}
    rec = json.loads(next((tmp_path / "a").glob("*.filter.json")).read_text())
    assert rec["kinds"]["3"] == "baro" and rec["sensors"]["baro"][0] > 0
    assert main(["run", str(log), "-o", str(tmp_path / "b"), "--no-gps", "--no-mag"]) == 0
    out = capsys.readouterr().out
    assert "GPS: in the log, not fused (--no-gps)" in out
    assert "magnetometer: in the log, not fused (--no-mag)" in out
    upd = np.loadtxt(next((tmp_path / "b").glob("*.updates.csv")), delimiter=",", skiprows=1)
    assert not set(upd[:, 6].astype(int)) & {1, 2, 4, 5}
    assert main(["run", str(log), "-o", str(tmp_path / "c"), "--gps-outage", "3"]) == 0
    out = capsys.readouterr().out
    assert "outage from 3.00 s to the end" in out
    assert "GPS outage of 5.0 s, against ground truth" in out and "after  " in out
    upd = np.loadtxt(next((tmp_path / "c").glob("*.updates.csv")), delimiter=",", skiprows=1)
    gps = upd[np.isin(upd[:, 6], [1, 2])]
    assert gps[:, 0].max() < 3.0


def test_the_magnetometer_calibration_a_run_fits_is_what_a_stream_takes(tmp_path, sim_files,
                                                                         capsys):
    """``run`` writes the calibration it fused as NAME.mag.json; ``replay --mag-calibration``
    with it streams exactly what ``replay`` fitting on the log does (a live session has no log
    to fit on: ``live --mag-calibration``); a missing file is one line naming it."""
    log = sim_files / "f0.h5"
    assert main(["run", str(log), "-o", str(tmp_path / "r"), "--no-gps"]) == 0
    assert ".mag.json" not in capsys.readouterr().err
    cal = next((tmp_path / "r").glob("*.mag.json"))
    assert main(["run", str(log), "-o", str(tmp_path / "n"), "--no-mag"]) == 0
    assert not list((tmp_path / "n").glob("*.mag.json"))  # not fused: none written
    a, b = tmp_path / "a.tum", tmp_path / "b.tum"
    assert main(["replay", str(log), "--no-gps", "-o", str(a)]) == 0
    assert main(["replay", str(log), "--no-gps", "--mag-calibration", str(cal), "-o",
                 str(b)]) == 0
    assert np.array_equal(np.loadtxt(a), np.loadtxt(b))
    from aeroio.filter.sensors.mag import MagCalibration

    c = MagCalibration.load(cal)  # and it is the file that calibrates: 3° of soft iron turn it
    turn = Rotation.from_euler("z", 3, degrees=True).as_matrix()
    dataclasses.replace(c, A=turn @ c.A).save(tmp_path / "turned.mag.json")
    assert main(["replay", str(log), "--no-gps", "--mag-calibration",
                 str(tmp_path / "turned.mag.json"), "-o", str(tmp_path / "t.tum")]) == 0
    assert not np.allclose(np.loadtxt(tmp_path / "t.tum")[:, 4:], np.loadtxt(b)[:, 4:],
                           atol=1e-3)
    capsys.readouterr()
    for cmd in (["replay", str(log)], ["live", "--timeout", "1"]):
        assert main([*cmd, "--mag-calibration", str(tmp_path / "none.mag.json")]) == 2
        err = capsys.readouterr().err
        assert "none.mag.json" in err and err.count("\n") == 1 and "Traceback" not in err


def test_evaluate_compares_inertial_odometry_unless_told_to_aid(tmp_path, sim_files, capsys,
                                                               checkpoints):
    log = sim_files / "f0.h5"
    args = ["evaluate", str(log), "-m", f"A={checkpoints['aiio']}", "--no-plots"]
    assert main([*args, "-o", str(tmp_path / "a")]) == 0
    assert main([*args, "-o", str(tmp_path / "b"), "--aiding"]) == 0
    assert main([*args, "-o", str(tmp_path / "c"), "--gps-outage", "4"]) == 0
    out = capsys.readouterr().out
    import json

    ate = {k: json.loads((tmp_path / k / "results.json").read_text()) for k in "abc"}

    def ekf(r):
        return next(iter(r["results"].values()))["A EKF"]["ate"]

    assert ekf(ate["b"]) < ekf(ate["a"])  # GPS in every EKF
    assert "A EKF:" in (tmp_path / "c" / "outage.txt").read_text()
    assert "GPS outage of 4.0 s" in out


def test_a_log_shorter_than_the_window_is_one_line_naming_it(tmp_path, sim_files, capsys):
    from aeroio.log.native import write_native
    from aeroio.readers import read_log

    log = read_log(sim_files / "f0.h5")
    short = write_native(log.crop(log.t0, log.t0 + 0.6).replace(name="short"), tmp_path / "s.h5")
    assert main(["run", str(short), "-o", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert "short: 0.6" in err and "s of data, shorter than the model's 1.0 s window" in err
    assert "Traceback" not in err


def test_run_with_a_shipped_model_needs_no_torch(tmp_path, sim_files):
    """A shipped AI-IO model runs from its shipped ONNX export: torch's import (1.5–2.7 s) is
    not paid by `aeroio run -m NAME`."""
    import subprocess
    import sys

    code = ("import sys; from aeroio.cli import main; "
            f"rc = main(['run', {str(sim_files / 'f0.h5')!r}, '-m', 'aiio-sim', '-o', "
            f"{str(tmp_path)!r}]); print('rc', rc, 'torch', 'torch' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout
    assert "(network on onnx)" in out and out.strip().endswith("rc 0 torch False")


def test_run_with_another_vehicles_model_says_so(tmp_path, sim_files, capsys):
    assert main(["run", str(sim_files / "f0.h5"), "-m", "aiio-dido", "-o", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert out.startswith("note: aiio-dido was trained on dido, this log is from sim")
    assert "recommended for this log: aiio-sim" in out
