"""Combining trained runs into one ensemble checkpoint (the network is
:class:`aeroio.models.ensemble.Ensemble`)."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path

from aeroio.errors import AeroioError
from aeroio.models.checkpoint import load_checkpoint, save_checkpoint
from aeroio.train.config import TrainConfig


def combine(checkpoints: Sequence[str | Path], out: str | Path, note: str = "") -> Path:
    """Write an ensemble checkpoint of ``checkpoints`` (same model configuration and data;
    their seeds may differ). Its config is the first member's with ``model.members`` = K; each
    member's weights sit under ``members.<k>.``; the members' records are kept."""
    if len(checkpoints) < 2:
        raise AeroioError("an ensemble needs at least two checkpoints")
    cks = [load_checkpoint(c) for c in checkpoints]
    first = TrainConfig.of(cks[0])
    for c in cks[1:]:
        # the data must be the same (hash below); where the config files sat does not matter
        cc = TrainConfig.of(c)
        if cc.model != first.model or replace(cc.data, root=".") != replace(
                first.data, root="."):
            raise AeroioError(f"{c.path}: model or data configuration differs from "
                              f"{cks[0].path}; ensemble members must match")
        if c.data["data_hash"] != cks[0].data["data_hash"]:
            raise AeroioError(f"{c.path}: trained on other data than {cks[0].path}")
    if any(c.model_config.members != 1 for c in cks):
        raise AeroioError("ensemble members must be single networks")
    state = {f"members.{k}.{name}": w for k, c in enumerate(cks)
             for name, w in c.data["model_state"].items()}
    cfg = replace(first, model=replace(first.model, members=len(cks)))
    payload = {"config": cfg.to_dict(), "model_state": state, "epoch": cks[0].data["epoch"],
               "data_hash": cks[0].data["data_hash"], "history": cks[0].data.get("history", []),
               "best_val_rmse": None, "best_epoch": None,
               "rotor_collective": cks[0].data.get("rotor_collective"),
               "rotor_command": cks[0].data.get("rotor_command", False),
               "ensemble": [{"checkpoint": str(c.path), "seed": c.data["config"]["seed"],
                             "epoch": c.data["epoch"],
                             "best_val_rmse": c.data.get("best_val_rmse")} for c in cks],
               "note": note}
    return save_checkpoint(out, payload)
