"""Shipping a trained run inside the package as a named model, with a JSON record of how it was
trained and its validation (and, reported only, test) figures recomputed:
``python -m aeroio.train.ship RUN_DIR[/FILE.pt] NAME [NOTE]``."""

from __future__ import annotations

import json
from pathlib import Path

from aeroio.data.reference import describe
from aeroio.errors import AeroioError
from aeroio.models import shipped
from aeroio.models.checkpoint import load_checkpoint, save_checkpoint
from aeroio.train.config import TrainConfig
from aeroio.train.loop import evaluate, prepare_data


def ship(run_dir: str | Path, name: str, note: str = "", which: str = "best.pt") -> Path:
    """Copy ``run_dir/which`` (default ``best.pt``) into the package as ``name`` — weights,
    configuration, rotor statistics and history only (no optimiser state) — with a JSON record
    of how it was trained."""
    import torch

    run_dir = Path(run_dir)
    ck = load_checkpoint(run_dir / which)
    keep = ("config", "model_state", "epoch", "data_hash", "best_val_rmse", "best_epoch",
            "history", "rotor_stats", "rotor_collective", "rotor_command", "ensemble")
    d = shipped.weights_dir()
    d.mkdir(parents=True, exist_ok=True)
    payload = {k: ck.data[k] for k in keep if k in ck.data}
    # data paths relative to the repository root (where `make models` and `aeroio tune` run),
    # not to the folder of the machine that trained it
    cfg = json.loads(json.dumps(ck.data["config"]))
    root = Path(cfg["data"]["root"])
    repo = Path(__file__).resolve().parents[3]  # src/aeroio/train/ship.py
    if root.is_absolute() and root.is_relative_to(repo):
        cfg["data"]["root"] = str(root.relative_to(repo))
    payload["config"] = cfg
    path = save_checkpoint(d / f"{name}.pt", payload)
    last = run_dir / "last.pt"
    history = load_checkpoint(last).data["history"] if last.exists() else ck.data["history"]
    rec = {"name": name, "note": note, "run": str(run_dir), "checkpoint": which,
           "epochs_run": len(history),
           "best_epoch": ck.data.get("best_epoch"), "best_val_rmse": ck.data.get("best_val_rmse"),
           "seed": cfg["seed"], "model": cfg["model"], "data": cfg["data"],
           "data_hash": ck.data["data_hash"], "aeroio_version": ck.data["aeroio_version"],
           "torch": torch.__version__, "best": ck.data["history"][-1],
           "final_epoch": history[-1]}
    recipe = ("epochs", "nll_from_epoch", "nll_mode", "lr", "lr_schedule", "batch_size",
              "max_windows_per_epoch", "ema_decay", "weight_decay", "augment_acc_bias",
              "augment_gyr_bias", "augment_acc_noise", "augment_gyr_noise", "augment_mirror",
              "final_fit")
    full = TrainConfig.of(ck).to_dict()  # defaults filled in for options newer than the run
    rec["recipe"] = {k: full[k] for k in recipe}
    rec["trained_against"] = describe(TrainConfig.of(ck).data.reference)
    rec["rotor_collective"] = bool(ck.data.get("rotor_collective"))  # what the rotor input was
    rec["rotor_command"] = bool(ck.data.get("rotor_command", False))
    if "ensemble" in ck.data:
        rec["ensemble"] = ck.data["ensemble"]
    rmse = _split_rmse(ck)
    rec["val_velocity_rmse"] = rmse.get("val")
    rec["test_velocity_rmse"] = rmse.get("test")
    (d / f"{name}.json").write_text(json.dumps(rec, indent=1))
    return path


def _split_rmse(ck) -> dict[str, float]:
    """sqrt(mean |v̂ − v|²) (m/s, 3-D; for displacement models the velocity equivalent) of the
    checkpoint on its own validation and test splits, recomputed at shipping time (empty when
    the data is not at hand). The test figure is reported, never used to choose."""
    import torch

    from aeroio.data.windows import WindowConfig, WindowSet

    cfg = TrainConfig.of(ck)
    try:
        data = prepare_data(cfg)
    except AeroioError:
        return {}
    out = {}
    net = ck.model()
    for split in ("val", "test"):
        if not data[split]:
            continue
        ws = WindowSet(data[split], WindowConfig(rate=cfg.data.rate, length=cfg.model.window,
                                                 mode=cfg.window_mode))
        out[split] = evaluate(net, ws, cfg, torch.device("cpu"), stride=1)[0]
    return out


if __name__ == "__main__":  # python -m aeroio.train.ship RUN_DIR[/FILE.pt] NAME [NOTE]
    import sys

    src = Path(sys.argv[1])
    run, which = (src.parent, src.name) if src.suffix == ".pt" else (src, "best.pt")
    print(ship(run, sys.argv[2], " ".join(sys.argv[3:]), which))
