"""``aeroio adapt`` end to end on simulated logs of a vehicle, with the settings that ship: the
reference and the start are chosen and said, the model and its filter settings are written and
``aeroio run -m DIR/NAME.pt`` uses them."""

import json
from pathlib import Path

import pytest

from aeroio.cli import main
from aeroio.errors import AeroioError
from aeroio.eval.adapt import AdaptConfig, adapt, choose_start


@pytest.fixture(scope="module")
def vehicle_logs(tmp_path_factory):
    from aeroio.log.native import write_native
    from aeroio.sim.simulate import SimConfig, simulate
    from aeroio.sim.trajectories import TrajectoryConfig

    root = tmp_path_factory.mktemp("vehicle")
    paths = []
    for i, kind in enumerate(("random", "eight")):
        log, _ = simulate(SimConfig(trajectory=TrajectoryConfig(kind=kind), duration=30.0,
                                    seed=300 + i))
        paths.append(write_native(log, root / f"flight{i}.h5"))
    return paths


def test_adapt_writes_a_model_that_run_uses(tmp_path, vehicle_logs, capsys):
    said = []
    ckpt = adapt(vehicle_logs, tmp_path / "m", AdaptConfig(name="quad", epochs=1),
                 say=said.append)
    assert ckpt == tmp_path / "m" / "quad.pt" and ckpt.exists()
    assert any("reference: motion capture" in s for s in said)  # simulator truth
    assert any(s.startswith("start: aiio-sim") for s in said)
    assert any(s.startswith("rotor latency: ") for s in said)
    settings = json.loads(ckpt.with_suffix(".json").read_text())
    assert settings["tune"]["split"] == "val"  # chosen on the held-back part
    record = json.loads((tmp_path / "m" / "quad.adapt.json").read_text())
    assert record["start"] == "aiio-sim" and record["best_epoch"] in (0, 1)
    assert main(["run", str(vehicle_logs[0]), "-m", str(ckpt), "-o", str(tmp_path / "run")]) \
        == 0
    assert "AVE" in capsys.readouterr().out


def test_a_final_fit_trains_on_the_held_back_part_too_for_the_epochs_chosen_on_it(
        tmp_path, vehicle_logs):
    """adapt as it ships (final_fit): a start that fine-tuning must improve on (its velocity
    1 m/s off in body x) is fine-tuned on the first 85 % of each log, the epoch chosen on the
    rest, then trained again from the same start on the whole of every log for that many
    epochs; the filter settings are those tuned on the held-back part by the held-back model."""
    import torch

    from aeroio.eval.tune import TuneConfig, tune
    from aeroio.filter.settings import load_settings
    from aeroio.log.native import read_native
    from aeroio.models.checkpoint import load_checkpoint
    from aeroio.models.shipped import shipped_checkpoint

    ck = torch.load(shipped_checkpoint("aiio-sim"), map_location="cpu", weights_only=False)
    ck["model_state"]["head_v.bias"] += torch.tensor([1.0, 0.0, 0.0])
    torch.save(ck, tmp_path / "off.pt")
    said = []
    ckpt = adapt(vehicle_logs, tmp_path / "m", AdaptConfig(name="q", epochs=2,
                                                             start=str(tmp_path / "off.pt")),
                 say=said.append)
    record = json.loads((tmp_path / "m" / "q.adapt.json").read_text())
    chose = record["best_epoch"]
    assert chose >= 1 and record["final_fit"] is True
    assert any(s.startswith(f"final fit: trained again on the whole of every log (held-back "
                            f"part included) for the {chose} epoch(s)") for s in said)
    held, final = (load_checkpoint(p) for p in (tmp_path / "m" / "q-run" / "best.pt", ckpt))
    assert [r["epoch"] for r in final.data["history"]] == list(range(chose + 1))
    assert tuple(final.data["config"]["data"]["fractions"]) == (1.0, 0.0, 0.0)
    # the windows of an epoch: the whole logs against their first 85 % (window and grid as the
    # start's: 1 s at 100 Hz, one window per grid step)
    per = [r["windows"] for r in (held.data["history"][1], final.data["history"][1])]
    logs = [read_native(p) for p in vehicle_logs]
    whole, part = (sum(f * g.duration - 1.0 for g in logs) for f in (1.0, 0.85))
    assert per[1] / per[0] == pytest.approx(whole / part, rel=0.02)
    assert not torch.equal(held.data["model_state"]["head_v.weight"],
                           final.data["model_state"]["head_v.weight"])
    stored = json.loads(ckpt.with_suffix(".json").read_text())["tune"]
    assert stored["split"] == "val" and stored["chosen_with"] == str(
        tmp_path / "m" / "q-run" / "best.pt")
    assert load_settings(ckpt) == tune(tmp_path / "m" / "q-run" / "best.pt",
                                       TuneConfig(split="val"))[0]


def test_every_adapt_option_is_a_config_field_with_its_docstring_as_help():
    """One definition of each option: the CLI's defaults and help are AdaptConfig's (and
    SimPretrain's for --sim-*)."""
    import dataclasses

    import typer

    from aeroio.cli.app import app
    from aeroio.cli.options import field_docs
    from aeroio.eval.adapt_sim import SimPretrain

    cmd = next(c for c in typer.main.get_command(app).commands.values() if c.name == "adapt")
    opts = {p.name: p for p in cmd.params}
    docs, sim = field_docs(AdaptConfig), field_docs(SimPretrain)
    for f in dataclasses.fields(AdaptConfig):
        if f.name == "sim":
            for k in ("flights", "epochs"):
                o = opts[f"sim_{k}"]
                assert o.default == getattr(SimPretrain(), k) and sim[k][1:] in o.help
            continue
        o = opts[f.name]
        assert o.help == docs[f.name], f.name
        assert o.default == getattr(AdaptConfig(), f.name), f.name


def test_logs_without_rotor_speeds_start_from_the_imu_only_model(vehicle_logs):
    from aeroio.log.native import read_native

    log = read_native(vehicle_logs[0])
    model, why = choose_start([log.replace(rotors=None)])
    assert model == "airio-sim" and "no usable rotor input" in why
    eight = log.replace(rotors=log.rotors.__class__(log.rotors.t,
                                                    log.rotors.speed[:, [0, 1, 2, 3] * 2]),
                        platform=log.platform.__class__(name="octo"))
    model, why = choose_start([eight])
    assert model == "airio-sim" and why.startswith("8 motors")


def test_logs_too_short_to_hold_back_a_part_are_refused(vehicle_logs, tmp_path):
    with pytest.raises(AeroioError, match="too short to choose on"):
        adapt(vehicle_logs, tmp_path, AdaptConfig(held_back=0.1), say=lambda s: None)


def test_a_log_given_twice_or_an_unknown_start_is_refused_before_reading(vehicle_logs, tmp_path,
                                                                       monkeypatch):
    import aeroio.eval.adapt as mod

    def no_reading(*a, **k):
        raise AssertionError("read a log before refusing the options")

    monkeypatch.setattr(mod, "choose_reference", no_reading)
    twice = [vehicle_logs[0], vehicle_logs[0].parent / ".." / vehicle_logs[0].parent.name
             / vehicle_logs[0].name]
    with pytest.raises(AeroioError, match="given twice"):
        adapt(twice, tmp_path, say=lambda s: None)
    with pytest.raises(AeroioError, match="nosuch: no such checkpoint"):
        adapt(vehicle_logs, tmp_path, AdaptConfig(start="nosuch"), say=lambda s: None)


@pytest.mark.parametrize(("kw", "what"), [({"epochs": 0}, "--epochs"),
                                          ({"held_back": 0.9}, "--held-back"),
                                          ({"name": "../x"}, "--name"),
                                          ({"rotor_delay": -0.01}, "--rotor-delay"),
                                          ({"rotor_delay": 2.0}, "--rotor-delay"),
                                          ({"imu_resampling": "box"}, "--imu-resampling")])
def test_nonsense_options_are_one_line(kw, what):
    with pytest.raises(AeroioError, match=what):
        AdaptConfig(**kw)


def test_adapt_says_how_late_the_rotor_input_is_and_the_option_that_takes_it_out():
    from aeroio.eval.adapt import latency_note
    from tests.conftest import manual_flight

    late, short = manual_flight(0.04), manual_flight(0.04, duration=4.0)
    said = latency_note([late, short], 0.0)
    assert said.startswith("rotor latency: the rotor input lags the IMU by ")
    assert 32 <= float(said.split(" by ")[1].split(" ms")[0]) <= 48
    assert "median of 1 of 2 logs); the model takes out 0 s (--rotor-delay 0.0" in said
    assert "--rotor-delay" not in latency_note([late], 0.04)  # already taken out
    flat = late.replace(rotors=type(late.rotors)(late.rotors.t, late.rotors.speed * 0 + 900.0))
    assert latency_note([flat, short], 0.0).startswith(
        "rotor latency: not resolved on any of the 2 log(s) (thrust too steady, rotor data too "
        "coarse or logs under 5 s)")


def test_adapt_takes_the_start_models_grid_unless_told_otherwise(tmp_path, vehicle_logs):
    """The start's IMU resampling and rotor delay carry over (a network fine-tuned on another
    input than it was trained on starts from the wrong place); --rotor-delay and
    --imu-resampling set them, and ``run`` takes the adapted model's own."""
    from aeroio.models.checkpoint import load_checkpoint
    from aeroio.models.shipped import shipped_checkpoint
    from tests.conftest import with_model

    start = with_model(shipped_checkpoint("aiio-sim"), tmp_path / "start.pt",
                       imu_resampling="mean", rotor_delay=0.03)
    kept = adapt(vehicle_logs, tmp_path / "kept", AdaptConfig(name="q", epochs=1,
                                                                start=str(start)),
                 say=lambda s: None)
    cfg = load_checkpoint(kept).model_config
    assert (cfg.imu_resampling, cfg.rotor_delay) == ("mean", 0.03)
    told = adapt(vehicle_logs, tmp_path / "told",
                 AdaptConfig(name="q", epochs=1, start=str(start), rotor_delay=0.05,
                             imu_resampling="sample"), say=lambda s: None)
    cfg = load_checkpoint(told).model_config
    assert (cfg.imu_resampling, cfg.rotor_delay) == ("sample", 0.05)
    assert main(["run", str(vehicle_logs[0]), "-m", str(told), "-o", str(tmp_path / "r")]) == 0


def test_adapt_the_fsyr_octocopter_against_its_gps(shared_data, tmp_path):
    """The issue's vehicle: 8 motors with commands only and a 2 Hz GPS: the GPS receiver is the
    reference and the IMU-only network the start, both said."""
    from aeroio.eval.adapt import choose_reference

    f = shared_data / "fc" / "px4" / "fsyr_cubeorange_octo_gps_log61.ulg"
    fmt, log, why = choose_reference(f)
    assert fmt == "px4-gps" and why == "the GPS receiver's velocity"
    assert choose_start([log])[0] == "airio-sim"


def test_a_start_that_does_not_take_the_logs_rotor_input_is_one_line(vehicle_logs):
    from aeroio.eval.adapt import check_start
    from aeroio.log.native import read_native
    from aeroio.log.types import Rotors

    log = read_native(vehicle_logs[0])
    assert check_start("aiio-sim", [log])[1] == "given (--start)"
    assert check_start("airio-sim", [log.replace(rotors=None)])[1] == "given (--start)"
    commands = log.replace(rotors=Rotors(log.rotors.t, log.rotors.speed / 4000.0, command=True))
    with pytest.raises(AeroioError, match=r"--start aiio-sim: it takes rotor speeds and .*"
                       r"flight0\.h5 has motor commands"):
        check_start("aiio-sim", [commands])
    with pytest.raises(AeroioError, match="has none"):
        check_start("aiio-sim", [log.replace(rotors=None)])
    six = log.replace(rotors=Rotors(log.rotors.t, log.rotors.speed[:, [0, 1, 2, 3, 0, 1]]),
                      platform=log.platform.__class__(name="hexa"))
    with pytest.raises(AeroioError, match=r"it takes 4 motors and .* has 6"):
        check_start("aiio-sim", [six])
    with pytest.raises(AeroioError, match="no such checkpoint file or shipped model"):
        check_start("nope", [log])


def test_motor_commands_start_from_the_imu_only_network_and_say_how_to_try_the_other(
        vehicle_logs):
    from aeroio.log.native import read_native
    from aeroio.log.types import Rotors

    log = read_native(vehicle_logs[0])
    cmd = log.replace(rotors=Rotors(log.rotors.t, log.rotors.speed / 4000.0, command=True))
    model, why = choose_start([cmd])
    assert model == "airio-sim" and "--start aiio-sim-cmd" in why
    model, why = choose_start([cmd, log])  # speeds in one, commands in the other
    assert model == "airio-sim" and "one kind in all" in why


def test_simulate_pretrains_on_the_platform_fitted_to_the_training_parts(vehicle_logs,
                                                                         tmp_path, monkeypatch):
    """--simulate: the platform is fitted on the first 85 % of each log only (the held-back part
    chooses the epoch and tunes the filter, unseen), its simulated flights pretrain the start,
    and the fine-tuning starts from that pretraining."""
    import aeroio.train.loop as loop
    from aeroio.eval.adapt_sim import SimPretrain
    from aeroio.log.native import read_native
    from aeroio.models.checkpoint import load_checkpoint
    from aeroio.sim.platform import load_platform

    starts, real_train = [], loop.train
    monkeypatch.setattr(loop, "train", lambda cfg, out, **kw: (
        starts.append(kw.get("init_from")), real_train(cfg, out, **kw))[1])
    said = []
    cfg = AdaptConfig(name="quad", epochs=1, simulate=True,
                      sim=SimPretrain(flights=7, epochs=1, windows=256))
    monkeypatch.chdir(tmp_path)  # an output folder given relative to where the user is
    ckpt = adapt(vehicle_logs, Path("."), cfg, say=said.append)
    assert any(s.startswith("platform fitted on the training parts") for s in said)
    model = load_platform(str(tmp_path / "quad-platform.toml"))[1]
    logs = [read_native(p) for p in vehicle_logs]
    assert model.fit["seconds"] == pytest.approx(sum(0.85 * g.duration for g in logs), rel=0.02)
    assert len(list((tmp_path / "quad-sim").glob("*/*.h5"))) == 7
    # pretraining starts from aiio-sim, the fine-tuning (and a final fit) from the
    # pretraining's best epoch
    record = json.loads((tmp_path / "quad.adapt.json").read_text())
    assert [Path(s).name for s in starts] == ["aiio-sim.pt"] + ["best.pt"] * (
        2 if record["final_fit"] else 1)
    assert {Path(s).resolve().parent for s in starts[1:]} == {tmp_path / "quad-sim-run"}
    run = load_checkpoint(tmp_path / "quad-run" / "best.pt")
    assert run.data["history"][0]["loss_kind"] == "init"  # the pretrained start competes
    assert record["start"] == "aiio-sim pretrained on the fitted platform"
    assert record["adapt"]["sim"]["flights"] == 7 and ckpt.exists()
    with pytest.raises(AeroioError, match="--sim-flights must be an integer ≥ 7"):
        SimPretrain(flights=3)
