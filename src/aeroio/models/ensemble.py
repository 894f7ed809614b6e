"""Deep ensembles (Lakshminarayanan et al. 2017): K networks of one configuration, trained with
different seeds, combined as one Gaussian whose variance holds both the members' predicted
variance and their disagreement:

    μ = (1/K) Σ μ_k,    σ² = (1/K) Σ (σ_k² + μ_k²) − μ²

The ensemble is an ``nn.Module`` with the members' interface, so inference, the filter,
streaming and ONNX export take it unchanged. ``aeroio ensemble`` builds one from trained runs."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import torch
from torch import nn

from aeroio.errors import AeroioError


class Ensemble(nn.Module):
    """Members (each returning (mean, log σ)) combined per the module docstring."""

    def __init__(self, members: list[nn.Module]) -> None:
        super().__init__()
        if len(members) < 2:
            raise AeroioError("an ensemble needs at least two members")
        self.members = nn.ModuleList(members)
        self.cfg = members[0].cfg

    @property
    def offset(self) -> int:
        return int(getattr(self.members[0], "offset", 0))

    def forward(self, acc, gyr, rotor, q=None) -> tuple[torch.Tensor, torch.Tensor]:
        outs = [m(acc, gyr, rotor, q) for m in self.members]
        mu = torch.stack([o[0] for o in outs])
        var = torch.stack([torch.exp(2 * o[1]) for o in outs])
        mean = mu.mean(dim=0)
        v = (var + mu * mu).mean(dim=0) - mean * mean
        return mean, 0.5 * torch.log(v.clamp_min(1e-12))


def combine(checkpoints: Sequence[str | Path], out: str | Path, note: str = "") -> Path:
    """Write an ensemble checkpoint of ``checkpoints`` (same model configuration and data;
    their seeds may differ). Its config is the first member's with ``model.members`` = K; each
    member's weights sit under ``members.<k>.``; the members' records are kept."""
    from dataclasses import replace

    from aeroio.train.checkpoint import load_checkpoint, save_checkpoint

    if len(checkpoints) < 2:
        raise AeroioError("an ensemble needs at least two checkpoints")
    cks = [load_checkpoint(c) for c in checkpoints]
    first = cks[0].config
    for c in cks[1:]:
        # the data must be the same (hash below); where the config files sat does not matter
        if c.config.model != first.model or replace(c.config.data, root=".") != replace(
                first.data, root="."):
            raise AeroioError(f"{c.path}: model or data configuration differs from "
                              f"{cks[0].path}; ensemble members must match")
        if c.data["data_hash"] != cks[0].data["data_hash"]:
            raise AeroioError(f"{c.path}: trained on other data than {cks[0].path}")
    if any(c.config.model.members != 1 for c in cks):
        raise AeroioError("ensemble members must be single networks")
    state = {f"members.{k}.{name}": w for k, c in enumerate(cks)
             for name, w in c.data["model_state"].items()}
    cfg = replace(first, model=replace(first.model, members=len(cks)))
    payload = {"config": cfg.to_dict(), "model_state": state, "epoch": cks[0].data["epoch"],
               "data_hash": cks[0].data["data_hash"], "history": cks[0].data.get("history", []),
               "best_val_rmse": None, "best_epoch": None,
               "rotor_collective": cks[0].data.get("rotor_collective"),
               "ensemble": [{"checkpoint": str(c.path), "seed": c.config.seed,
                             "epoch": c.data["epoch"],
                             "best_val_rmse": c.data.get("best_val_rmse")} for c in cks],
               "note": note}
    return save_checkpoint(out, payload)
