import json
import socket
from dataclasses import replace

import numpy as np
import pytest
import torch

from aeroio.data.splits import split_by_fraction
from aeroio.errors import AeroioError
from aeroio.models.checkpoint import load_checkpoint, save_checkpoint
from aeroio.models.config import PRESET_MODELS, ModelConfig
from aeroio.train.config import TrainConfig
from aeroio.train.loop import train

SMALL = TrainConfig(epochs=4, nll_from_epoch=3, batch_size=32, max_windows_per_epoch=96,
                    val_stride=20, threads=1)


@pytest.fixture(scope="module")
def data(sim_sequences):
    return split_by_fraction(sim_sequences, (0.7, 0.15, 0.15))


def _weights(path):
    return load_checkpoint(path).data["model_state"]


def test_loss_switch_schedule_and_best_checkpoint(tmp_path, data):
    cfg = replace(SMALL, lr_schedule="cosine")
    res = train(cfg, tmp_path, data=data)
    kinds = [r["loss_kind"] for r in res.history]
    assert kinds == ["huber", "huber", "nll", "nll"]  # switch at the configured epoch 3
    lrs = [r["lr"] for r in res.history]
    assert lrs[0] == pytest.approx(3e-4) and all(np.diff(lrs) < 0)
    rmse = [r["val_rmse"] for r in res.history]
    # chosen on validation RMSE among the epochs with a trained σ head (the NLL phase, 3 and 4)
    assert res.best_epoch == int(np.argmin(rmse[2:])) + 3 and res.best_val_rmse == min(rmse[2:])
    assert load_checkpoint(tmp_path / "best.pt").data["epoch"] == res.best_epoch
    assert (tmp_path / "metrics.csv").read_text().count("\n") == 5
    assert list((tmp_path / "tb").iterdir())
    assert json.loads((tmp_path / "config.json").read_text())["nll_from_epoch"] == 3


def test_normalisation_statistics_are_the_training_sets(tmp_path, data):
    train(replace(SMALL, epochs=1), tmp_path, data=data)
    state = _weights(tmp_path / "last.pt")
    w2 = np.concatenate([s.rotor for s in data["train"]]) ** 2
    np.testing.assert_allclose(state["rotor_norm.mean"].numpy(), w2.mean(axis=0), rtol=1e-5)
    np.testing.assert_allclose(state["rotor_norm.std"].numpy(), w2.std(axis=0), rtol=1e-4)


@pytest.mark.parametrize("ema", [0.0, 0.9])
def test_resume_equals_straight_run_and_seed_reproduces(tmp_path, data, ema):
    cfg = replace(SMALL, augment_acc_noise=0.05, augment_gyr_bias=0.01, ema_decay=ema)
    train(cfg, tmp_path / "a", data=data)
    train(cfg, tmp_path / "b", data=data, max_epochs=2)
    assert load_checkpoint(tmp_path / "b" / "last.pt").data["epoch"] == 2
    train(cfg, tmp_path / "b", data=data, resume=True)
    a, b = _weights(tmp_path / "a" / "last.pt"), _weights(tmp_path / "b" / "last.pt")
    assert all(torch.equal(a[k], b[k]) for k in a)
    train(cfg, tmp_path / "c", data=data)
    c = _weights(tmp_path / "c" / "last.pt")
    assert all(torch.equal(a[k], c[k]) for k in a)
    with pytest.raises(AeroioError, match="configuration differs"):
        train(replace(cfg, lr=1e-3), tmp_path / "b", data=data, resume=True)


def test_tiny_set_overfits(tmp_path, sim_sequences):
    seq = sim_sequences[0].slice(300, 450)
    tiny = {"train": [seq], "val": [seq], "test": []}
    cfg = TrainConfig(model=replace(ModelConfig(), dropout=0.0), epochs=80,
                      nll_from_epoch=1000, batch_size=16, lr=3e-3, val_stride=1, threads=1)
    res = train(cfg, tmp_path, data=tiny)
    first, last = res.history[0], res.history[-1]
    speed = np.abs(seq.v_b).max()
    assert last["train_loss"] < 0.02 * first["train_loss"]
    assert res.best_val_rmse < 0.05 * speed, (res.best_val_rmse, speed)


def test_fine_tuning_starts_from_the_given_weights(tmp_path, data):
    train(replace(SMALL, epochs=1), tmp_path / "pre", data=data)
    cfg = replace(SMALL, epochs=1, lr=0.0)
    train(cfg, tmp_path / "ft", data=data, init_from=tmp_path / "pre" / "last.pt")
    a, b = _weights(tmp_path / "pre" / "last.pt"), _weights(tmp_path / "ft" / "last.pt")
    assert all(torch.equal(a[k], b[k]) for k in a)  # lr 0: nothing moved from the init


def test_fine_tuning_never_returns_a_network_worse_on_validation_than_its_start(tmp_path,
                                                                               data):
    pre = train(SMALL, tmp_path / "pre", data=data)  # NLL phase reached: its σ head is trained
    big = replace(SMALL, lr=3e-3, epochs=3, nll_from_epoch=2)
    res = train(big, tmp_path / "ft", data=data, init_from=tmp_path / "pre" / "best.pt")
    first = res.history[0]
    assert first["epoch"] == 0 and first["loss_kind"] == "init"
    assert first["val_rmse"] == pytest.approx(pre.best_val_rmse, rel=1e-5)  # the start itself
    # chosen among the start and the NLL epochs (2, 3), never the Huber epoch 1
    candidates = {r["epoch"]: r["val_rmse"] for r in res.history if r["epoch"] != 1}
    assert res.best_epoch == min(candidates, key=candidates.get)
    assert res.best_val_rmse == min(candidates.values())
    assert (tmp_path / "ft" / "metrics.csv").read_text().splitlines()[1].startswith("0,init")
    # nothing learnt (lr 0): the start stays the best, weights and all
    res = train(replace(big, lr=0.0), tmp_path / "ft0", data=data,
                init_from=tmp_path / "pre" / "best.pt")
    assert res.best_epoch == 0
    a, b = _weights(tmp_path / "pre" / "best.pt"), _weights(tmp_path / "ft0" / "best.pt")
    assert all(torch.equal(a[k], b[k]) for k in a)
    # a start whose σ head was never trained (no NLL epoch) is no candidate
    train(replace(SMALL, epochs=1), tmp_path / "raw", data=data)
    res = train(big, tmp_path / "ft2", data=data, init_from=tmp_path / "raw" / "last.pt")
    assert res.history[0]["epoch"] == 1 and res.best_epoch >= 2
    with pytest.raises(AeroioError, match=r"diverged at epoch 1: the loss is nan \(lower lr"):
        train(replace(big, lr=1e6), tmp_path / "ft3", data=data)


def test_bad_checkpoints_give_clear_errors(tmp_path, data):
    train(replace(SMALL, epochs=1), tmp_path, data=data)
    good = load_checkpoint(tmp_path / "last.pt").data
    p = tmp_path / "bad.pt"
    p.write_bytes((tmp_path / "last.pt").read_bytes()[:1000])
    with pytest.raises(AeroioError, match="not a readable checkpoint"):
        load_checkpoint(p)
    torch.save({**good, "format_version": 99}, p)
    with pytest.raises(AeroioError, match="format version 99"):
        load_checkpoint(p)
    torch.save({k: v for k, v in good.items() if k != "model_state"}, p)
    with pytest.raises(AeroioError, match="missing model_state"):
        load_checkpoint(p)
    torch.save({"weights": 1}, p)
    with pytest.raises(AeroioError, match="not an aeroio checkpoint"):
        load_checkpoint(p)
    with pytest.raises(AeroioError, match="not found"):
        load_checkpoint(tmp_path / "nope.pt")
    payload = {k: v for k, v in good.items() if k not in ("format", "format_version",
                                                         "aeroio_version")}
    payload["config"] = {**good["config"], "model": {**good["config"]["model"], "ff": 64}}
    save_checkpoint(p, payload)
    with pytest.raises(AeroioError, match="do not fit"):
        load_checkpoint(p).model()


def _free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _ddp_worker(rank, world, port, cfg, data, out):
    import os

    os.environ.update(MASTER_ADDR="127.0.0.1", MASTER_PORT=str(port), WORLD_SIZE=str(world),
                      RANK=str(rank), LOCAL_RANK=str(rank))
    torch.set_num_threads(1)
    try:
        train(cfg, out, data=data)
    finally:
        torch.distributed.destroy_process_group()


def test_ddp_two_processes_agree_with_one(tmp_path, data):
    cfg = replace(SMALL, epochs=2, model=replace(ModelConfig(), dropout=0.0))
    train(cfg, tmp_path / "single", data=data)
    torch.multiprocessing.spawn(_ddp_worker, args=(2, _free_port(), cfg, data,
                                                   str(tmp_path / "ddp")), nprocs=2, join=True)
    a, b = _weights(tmp_path / "single" / "last.pt"), _weights(tmp_path / "ddp" / "last.pt")
    for k in a:
        torch.testing.assert_close(a[k], b[k], atol=2e-5, rtol=1e-4)


@pytest.mark.parametrize("name", list(PRESET_MODELS))
def test_every_method_trains_two_steps_through_the_cli(tmp_path, sim_files, name, capsys):
    """nerfstudio-style integration test: each model preset trains for two steps on CPU, then
    predicts through the CLI."""
    from aeroio.cli import main

    cfg = tmp_path / "cfg.toml"
    dense = PRESET_MODELS[name].dense  # offline windows do not overlap: fewer of them
    cfg.write_text(f'model = "{name}"\nepochs = 1\nbatch_size = {2 if dense else 16}\n'
                   f'threads = 1\nmax_windows_per_epoch = {4 if dense else 32}\n[data]\n'
                   f'mode = "{"offline" if PRESET_MODELS[name].dense else "online"}"\n'
                   f'[[data.sources]]\npath = "{sim_files}/*.h5"\n')
    assert main(["train", str(cfg), "-o", str(tmp_path / "run")]) == 0
    ck = load_checkpoint(tmp_path / "run" / "best.pt")
    assert ck.data["history"][0]["windows"] == (4 if dense else 32)
    assert ck.model_config == PRESET_MODELS[name]
    assert main(["predict", str(sim_files / "f0.h5"), "-m", str(tmp_path / "run" / "best.pt"),
                 "-o", str(tmp_path / "pred")]) == 0
    csv = next((tmp_path / "pred").glob("*.csv"))
    rows = np.loadtxt(csv, delimiter=",", skiprows=1)
    assert rows.shape[1] == 7 and np.all(rows[:, 4:] > 0)


def test_ema_weights_are_the_exponential_average_of_the_steps(tmp_path, data):
    """With EMA on, the saved model is the average of the raw weights over the steps: after one
    epoch of n steps with decay d it equals Σ of the per-step weights with EMA coefficients.
    Checked independently: lr 0 keeps the raw weights at their init, whose EMA is themselves,
    and the saved raw weights differ from the averaged ones once lr > 0."""
    cfg = replace(SMALL, epochs=1, nll_from_epoch=2, ema_decay=0.5)
    train(replace(cfg, lr=0.0), tmp_path / "zero", data=data)
    ck = load_checkpoint(tmp_path / "zero" / "last.pt").data
    assert all(torch.equal(ck["model_state"][k], ck["raw_state"][k]) for k in ck["raw_state"])
    train(cfg, tmp_path / "lr", data=data)
    ck = load_checkpoint(tmp_path / "lr" / "last.pt").data
    assert ck["ema_n"] == 96 // 32
    k = "head_v.weight"
    assert not torch.equal(ck["model_state"][k], ck["raw_state"][k])


@pytest.mark.parametrize("bad", [dict(epochs="ten"), dict(batch_size=0), dict(epochs=-3),
                                 dict(lr_schedule="warp"), dict(nll_mode="y"),
                                 dict(ema_decay=1.0), dict(lr=float("nan")),
                                 dict(max_windows_per_epoch=0), dict(augment_acc_bias=-1),
                                 dict(data={"rate": 50.0}),
                                 dict(data={"fractions": [0.5, 0.6, 0.1]})])
def test_config_values_are_validated_with_the_option_named(bad):
    with pytest.raises(AeroioError, match=next(iter(bad)) if "data" not in bad else "data|rate"):
        TrainConfig.from_dict(bad)


def test_a_final_fit_trains_on_val_and_leaves_test_apart(sim_files):
    from aeroio.train.config import DataConfig
    from aeroio.train.sources import Source, split_logs

    srcs = (Source("a.h5", split="train"), Source("b.h5", split="val"),
            Source("c.h5", split="test"), Source("d*.h5"), Source("e*.h5", parts=("val", "test")),
            Source("f*.h5", parts=("train", "val")))
    cfg = TrainConfig(data=DataConfig(sources=srcs, fractions=(0.6, 0.25, 0.15)), final_fit=True)
    assert [s.split for s in cfg.data.sources] == ["train", "train", "test", None, None, None]
    assert [s.parts for s in cfg.data.sources[3:]] == [None, ("train", "test"), ("train",)]
    assert cfg.data.fractions == pytest.approx((0.85, 0.0, 0.15))
    assert TrainConfig.from_dict(cfg.to_dict()) == cfg  # a saved final fit reloads as itself
    assert TrainConfig(data=DataConfig(sources=srcs)).data.sources == srcs
    with pytest.raises(AeroioError, match="final_fit"):
        TrainConfig(final_fit="yes")  # type: ignore[arg-type]
    # split in time, the training part runs on to the end of what was val; test is untouched
    src = (Source(path=str(sim_files / "*.h5")),)
    before = split_logs(src, (0.6, 0.25, 0.15), 100.0)
    after = split_logs(src, TrainConfig(data=DataConfig(sources=src, fractions=(
        0.6, 0.25, 0.15)), final_fit=True).data.fractions, 100.0)
    assert after["val"] == []
    for a, tr, va, te, at in zip(after["train"], before["train"], before["val"], before["test"],
                                 after["test"], strict=True):
        assert a.imu.t[0] == tr.imu.t[0] and a.imu.t[-1] == pytest.approx(va.imu.t[-1], abs=0.011)
        np.testing.assert_array_equal(at.imu.t, te.imu.t)


def test_a_final_fit_keeps_the_last_epoch_whatever_validation_says(tmp_path, data,
                                                                    monkeypatch):
    from aeroio.train import loop

    for final, want in ((True, SMALL.epochs), (False, SMALL.nll_from_epoch)):
        worse = iter(np.arange(1.0, 20.0))  # every epoch validates worse than the one before
        monkeypatch.setattr(loop.Trainer, "validate", lambda self, w=worse: (float(next(w)), 0.0))
        res = train(replace(SMALL, final_fit=final), tmp_path / str(final), data=data)
        assert res.best_epoch == want
        best, last = (_weights(tmp_path / str(final) / f) for f in ("best.pt", "last.pt"))
        assert all(torch.equal(best[k], last[k]) for k in best) == final


def test_detached_nll_trains_sigma_alone_and_leaves_the_features_to_huber(tmp_path, data):
    """Detached NLL phase: every parameter but the σ head gets exactly the Huber gradient (the
    NLL cannot reshape the velocity features for confidence); the σ head gets the NLL's."""
    import torch.nn.functional as F

    from aeroio.models import build_model
    from aeroio.train.loop import training_loss

    cfg = replace(SMALL, nll_mode="detached", huber_delta=0.5)  # not the default 0.1
    torch.manual_seed(0)
    net = build_model(cfg.model, torch.full((4,), 2e6), torch.full((4,), 4e5))
    g = torch.Generator().manual_seed(1)
    x = (torch.randn(8, 100, 3, generator=g), torch.randn(8, 100, 3, generator=g),
         1400 + 200 * torch.rand(8, 100, 4, generator=g))
    tgt = torch.randn(8, 3, generator=g)
    net.eval()  # no dropout: two passes see the same function

    def grads(loss_fn, stop):
        net.zero_grad()
        net.sigma_stop_grad = stop
        pred, logsig = net(*x)
        loss_fn(pred, logsig).backward()
        return {k: (p.grad.clone() if p.grad is not None else torch.zeros_like(p))
                for k, p in net.named_parameters()}

    # the Huber phase against its closed form at δ = 0.5: ½e² inside δ, δ(|e| − ½δ) outside
    e = torch.linspace(-1.5, 1.5, 24).reshape(8, 3)
    d = cfg.huber_delta
    want = torch.where(e.abs() <= d, 0.5 * e**2, d * (e.abs() - 0.5 * d)).mean()
    got = training_loss(e, torch.zeros(8, 3), torch.zeros(8, 3), cfg, False)
    torch.testing.assert_close(got, want)
    full = grads(lambda p, s: training_loss(p, s, tgt, cfg, True), True)
    hub = grads(lambda p, s: F.huber_loss(p, tgt, delta=cfg.huber_delta), False)
    for k in full:
        if k.startswith("head_sigma"):
            assert full[k].abs().sum() > 0 and hub[k].abs().sum() == 0
        else:
            torch.testing.assert_close(full[k], hub[k], rtol=1e-5, atol=1e-7)
    res = train(cfg, tmp_path, data=data)
    assert [r["loss_kind"] for r in res.history] == ["huber", "huber", "nll", "nll"]
    assert all(np.isfinite(r["train_loss"]) for r in res.history)

def test_a_checkpoint_that_would_run_code_is_refused(tmp_path):
    import os

    class Payload:
        def __reduce__(self):
            return (os.system, (f"touch {tmp_path / 'pwned'}",))

    path = tmp_path / "evil.pt"
    torch.save({"format": "aeroio-checkpoint", "x": Payload()}, path, pickle_protocol=2)
    with pytest.raises(AeroioError, match="refused"):
        load_checkpoint(path)
    assert not (tmp_path / "pwned").exists()


def test_a_checkpoint_with_nan_weights_is_refused(tmp_path, checkpoints):
    ck = load_checkpoint(checkpoints["aiio"])
    state = dict(ck.data["model_state"])
    w = state["head_v.weight"].clone()
    w[0, 0] = float("nan")
    state["head_v.weight"] = w
    path = save_checkpoint(tmp_path / "nan.pt", {**ck.data, "model_state": state})
    with pytest.raises(AeroioError, match=r"head_v\.weight.*not finite"):
        load_checkpoint(path)


def test_resume_can_extend_the_number_of_epochs_and_nothing_else(tmp_path, data):
    cfg = replace(SMALL, epochs=2, nll_from_epoch=2)
    train(cfg, tmp_path, data=data)
    res = train(replace(cfg, epochs=3), tmp_path, data=data, resume=True)
    assert [r["epoch"] for r in res.history] == [1, 2, 3]
    with pytest.raises(AeroioError, match="only --epochs may grow"):
        train(replace(cfg, epochs=4, lr=1e-3), tmp_path, data=data, resume=True)
    with pytest.raises(AeroioError, match="already at epoch 3"):
        train(replace(cfg, epochs=2), tmp_path, data=data, resume=True)


def test_training_without_tensorboard_still_writes_its_curves(tmp_path, data, monkeypatch):
    import sys

    monkeypatch.setitem(sys.modules, "torch.utils.tensorboard", None)  # import fails
    train(replace(SMALL, epochs=1), tmp_path, data=data)
    assert (tmp_path / "metrics.csv").read_text().count("\n") == 2
    assert not (tmp_path / "tb").exists()


def test_choices_are_enums_in_memory_and_plain_strings_when_saved():
    from aeroio.models.config import ModelKind
    from aeroio.train.config import LrSchedule

    cfg = TrainConfig.from_dict({"model": "imo", "lr_schedule": "cosine"})
    assert cfg.model.kind is ModelKind.imo and cfg.lr_schedule is LrSchedule.cosine
    d = cfg.to_dict()
    assert type(d["model"]["kind"]) is str and type(d["lr_schedule"]) is str
    assert TrainConfig.from_dict(d) == cfg
    # the window mode follows the model: an older config's data.mode must agree with it
    assert TrainConfig.from_dict({"model": "aiio-offline", "data": {"mode": "offline"}}
                                 ).window_mode == "offline"
    with pytest.raises(AeroioError, match="data mode 'online' contradicts model dense"):
        TrainConfig.from_dict({"model": "aiio-offline", "data": {"mode": "online"}})


def _as_commands(seqs):
    """The sequences with motor commands (speed / 3000 rad/s, 0..1) as their rotor input."""
    return [replace(s, rotor=np.clip(s.rotor / 3000.0, 0.0, 1.0), command=True) for s in seqs]


def test_fine_tuning_a_speed_model_on_motor_commands_takes_their_statistics(tmp_path, data):
    """Speeds ↔ commands: the weights start from the checkpoint, the frozen rotor statistics
    are the new data's (the old ones would map every command to one constant z-score), the
    start is no candidate, and the checkpoint says what its rotor input is."""
    from aeroio.models.inference import Predictor

    train(SMALL, tmp_path / "pre", data=data)
    cmd = {k: _as_commands(v) for k, v in data.items()}
    res = train(replace(SMALL, epochs=2, nll_from_epoch=1, lr=0.0), tmp_path / "ft", data=cmd,
                init_from=tmp_path / "pre" / "best.pt")
    assert res.history[0]["epoch"] == 1  # no epoch-0 candidate
    a, b = _weights(tmp_path / "pre" / "best.pt"), _weights(tmp_path / "ft" / "last.pt")
    u2 = np.concatenate([s.rotor for s in cmd["train"]]) ** 2
    np.testing.assert_allclose(b["rotor_norm.mean"].numpy(), u2.mean(axis=0), rtol=1e-5)
    np.testing.assert_allclose(b["rotor_norm.std"].numpy(), u2.std(axis=0), rtol=1e-4)
    assert all(torch.equal(a[k], b[k]) for k in a if not k.startswith("rotor_norm"))
    ck = load_checkpoint(tmp_path / "ft" / "last.pt")
    assert ck.data["rotor_command"] is True
    assert load_checkpoint(tmp_path / "pre" / "best.pt").data["rotor_command"] is False
    speed_model = Predictor.from_checkpoint(str(tmp_path / "pre" / "best.pt"))
    with pytest.raises(AeroioError, match="this model takes rotor speeds and the log has motor "
                       "commands"):
        speed_model.predict(cmd["val"][0])
    with pytest.raises(AeroioError, match="takes motor commands and the log has rotor speeds"):
        Predictor.from_checkpoint(str(tmp_path / "ft" / "last.pt")).predict(data["val"][0])
    with pytest.raises(AeroioError, match="some sequences have rotor speeds and others motor"):
        train(SMALL, tmp_path / "mixed", data={"train": data["train"] + cmd["train"],
                                               "val": data["val"], "test": []})


def test_an_imu_only_start_stays_a_candidate_on_motor_command_data(tmp_path, data):
    """The rotor input's kind concerns only networks that take it."""
    airio = replace(SMALL, model=PRESET_MODELS["airio"])
    train(airio, tmp_path / "pre", data=data)
    cmd = {k: _as_commands(v) for k, v in data.items()}
    res = train(replace(airio, epochs=1, nll_from_epoch=1), tmp_path / "ft", data=cmd,
                init_from=tmp_path / "pre" / "best.pt")
    assert res.history[0]["epoch"] == 0 and res.history[0]["loss_kind"] == "init"


def test_a_model_trains_only_on_sequences_resampled_as_it_takes_its_imu(tmp_path, data):
    """A mean-IMU network given sampled sequences (or the reverse) would learn one input and
    run on another: refused, naming the sequence."""
    cfg = replace(SMALL, model=replace(SMALL.model, imu_resampling="mean"))
    with pytest.raises(AeroioError, match="resampled otherwise than the model's mean"):
        train(cfg, tmp_path, data=data)


def test_a_model_trains_only_on_sequences_with_its_rotor_delay(tmp_path, data):
    """A network with a rotor delay given sequences whose telemetry was taken as stamped would
    learn one pairing of rotors and IMU and run on another: refused, naming the sequence."""
    cfg = replace(SMALL, model=replace(SMALL.model, rotor_delay=0.048))
    with pytest.raises(AeroioError, match=r"advanced otherwise than the model's rotor_delay "
                                          r"0\.048 s"):
        train(cfg, tmp_path, data=data)


@pytest.mark.parametrize("bad", [[1, 2, 3, 0], [0, 1, 2], [2, 3, 0, 0], "2301"])
def test_a_mirror_that_is_no_left_right_permutation_is_refused(bad):
    with pytest.raises(AeroioError, match="augment_mirror"):
        replace(SMALL, augment_mirror=bad)
    with pytest.raises(AeroioError, match="augment_mirror"):
        replace(SMALL, model=PRESET_MODELS["airio"], augment_mirror=[2, 3, 0, 1])


def test_mirrored_windows_are_the_vehicles_mirror_image(data):
    """Mirroring in y (M = diag(1, −1, 1)): specific force and velocity are polar vectors (M f),
    the rate an axial one (det(M) M ω), and each rotor takes its mirror partner's speed; about
    half the windows are mirrored, the rest untouched, and the targets follow their inputs."""
    from aeroio.data.windows import WindowConfig, WindowSet
    from aeroio.train.loop import _augment

    ws = WindowSet(data["train"], WindowConfig(rate=100.0, length=100))
    raw = ws.batch(np.arange(200))
    b = {k: v.copy() for k, v in raw.items()}
    cfg = replace(SMALL, augment_mirror=(2, 3, 0, 1))
    _augment(b, cfg, np.random.default_rng(5))
    M = np.diag([1.0, -1.0, 1.0]).astype(np.float32)
    flipped = np.array([not np.array_equal(b["acc"][i], raw["acc"][i]) for i in range(200)])
    assert 60 < flipped.sum() < 140
    for i in range(200):
        if flipped[i]:
            np.testing.assert_array_equal(b["acc"][i], raw["acc"][i] @ M)
            np.testing.assert_array_equal(b["gyr"][i], -(raw["gyr"][i] @ M))
            np.testing.assert_array_equal(b["v_b"][i], raw["v_b"][i] @ M)
            np.testing.assert_array_equal(b["rotor"][i], raw["rotor"][i][:, [2, 3, 0, 1]])
        else:
            for k in ("acc", "gyr", "v_b", "rotor"):
                np.testing.assert_array_equal(b[k][i], raw[k][i])


def test_training_with_the_mirror_runs_and_is_recorded(tmp_path, data):
    cfg = replace(SMALL, epochs=1, nll_from_epoch=1, augment_mirror=[2, 3, 0, 1])
    train(cfg, tmp_path, data=data)
    stored = load_checkpoint(tmp_path / "best.pt").data["config"]["augment_mirror"]
    assert list(stored) == [2, 3, 0, 1]
    assert TrainConfig.from_dict(json.loads(json.dumps(
        load_checkpoint(tmp_path / "best.pt").data["config"]))).augment_mirror == (2, 3, 0, 1)


@pytest.mark.parametrize(("field", "stream", "per_window"), [
    ("augment_acc_bias", "acc", True), ("augment_gyr_bias", "gyr", True),
    ("augment_acc_noise", "acc", False), ("augment_gyr_noise", "gyr", False)])
def test_each_imu_augmentation_adds_what_it_says_to_its_own_stream(field, stream, per_window):
    """A bias augmentation adds one offset per window (constant over its samples), a noise one
    white noise per sample, each of the configured std and to its own stream only."""
    from aeroio.train.loop import _augment

    rng = np.random.default_rng(0)
    b = {k: rng.normal(size=(400, 100, 3)).astype(np.float32) for k in ("acc", "gyr", "v_b")}
    b["rotor"] = rng.random((400, 100, 4)).astype(np.float32)
    before = {k: v.copy() for k, v in b.items()}
    _augment(b, replace(SMALL, **{field: 0.2}), np.random.default_rng(1))
    d = (b[stream] - before[stream]).astype(np.float64)
    assert all(np.array_equal(b[k], before[k]) for k in b if k != stream)
    if per_window:
        np.testing.assert_allclose(d, np.broadcast_to(d[:, :1], d.shape), atol=1e-6)
        assert np.std(d[:, 0]) == pytest.approx(0.2, rel=0.1)
    else:
        assert np.std(np.diff(d, axis=1)) == pytest.approx(0.2 * np.sqrt(2), rel=0.05)
