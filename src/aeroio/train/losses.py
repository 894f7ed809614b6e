"""Losses of the paper's Sec. III-B."""

from __future__ import annotations

import torch


def huber(pred: torch.Tensor, target: torch.Tensor, delta: float) -> torch.Tensor:
    """L_V: Huber loss per component (½e² inside δ, δ(|e| − ½δ) outside), mean."""
    return torch.nn.functional.huber_loss(pred, target, delta=delta)


def gaussian_nll(pred: torch.Tensor, logsig: torch.Tensor, target: torch.Tensor,
                 target_var: torch.Tensor | None = None) -> torch.Tensor:
    """L_C = eᵀ Σ⁻¹ e + ln det Σ with Σ = diag(σ²), σ = exp(log σ); mean over the batch.

    ``target_var`` (same shape, m²/s²): the target's own noise variance. The error against a
    noisy target has variance σ² + σ_ref², so Σ = diag(σ² + σ_ref²) keeps σ the error against
    the truth."""
    e2 = (pred - target) ** 2
    if target_var is None:
        return (e2 * torch.exp(-2 * logsig) + 2 * logsig).sum(dim=-1).mean()
    var = torch.exp(2 * logsig) + target_var
    return (e2 / var + torch.log(var)).sum(dim=-1).mean()
