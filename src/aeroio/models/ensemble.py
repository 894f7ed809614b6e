"""Deep ensembles (Lakshminarayanan et al. 2017): K networks of one configuration, trained with
different seeds, combined as one Gaussian whose variance holds both the members' predicted
variance and their disagreement:

    μ = (1/K) Σ μ_k,    σ² = (1/K) Σ (σ_k² + μ_k²) − μ²

The ensemble is an ``nn.Module`` with the members' interface, so inference, the filter,
streaming and ONNX export take it unchanged. ``aeroio ensemble`` builds one from trained runs."""

from __future__ import annotations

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
        # the docstring's σ² as mean σ_k² + mean (μ_k − μ)²: the same number, without losing
        # the digits of σ² (~0.01) under μ² (~25) in float32
        v = var.mean(dim=0) + ((mu - mean) ** 2).mean(dim=0)
        return mean, 0.5 * torch.log(v.clamp_min(1e-12))
