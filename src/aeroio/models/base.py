"""The structure every velocity network here shares: per-modality embedding → (positional
encoding) → backbone → two linear heads (mean, log σ) on the last token, or on every token in
offline (dense) mode."""

from __future__ import annotations

import torch
from torch import nn

from aeroio.models.config import ModelConfig
from aeroio.models.layers import ModalityEmbedding, SinusoidalPE, make_backbone


class WindowNet(nn.Module):
    """Embedding of modalities with ``ins`` input and ``outs`` output channels; d = Σ outs."""

    def __init__(self, cfg: ModelConfig, ins: list[int], outs: list[int],
                 positional: bool) -> None:
        super().__init__()
        self.cfg = cfg
        d = sum(outs)
        self.embed = ModalityEmbedding(ins, outs, cfg.embedding, cfg.kernel)
        self.pe = SinusoidalPE(d) if positional else None
        self.backbone = make_backbone(cfg.backbone, d, cfg.n_layers, cfg.n_heads, cfg.ff,
                                      cfg.dropout, cfg.attn_dropout)
        self.head_v = nn.Linear(d, 3)
        self.head_sigma = nn.Linear(d, 3)
        self.sigma_stop_grad = False
        """Training switch (like ``train()``/``eval()``, set by the trainer, never inside
        ``forward``): the σ head reads the features without passing gradients back, so that a
        σ loss trains the σ head alone. No effect on the outputs."""

    @property
    def offset(self) -> int:
        """Samples lost at the window start by the embedding (token i ↔ sample i + offset)."""
        return self.embed.offset

    def run(self, inputs: list[torch.Tensor]) -> tuple[torch.Tensor, torch.Tensor]:
        """(mean, log σ) from the per-modality inputs, each (B, L, c). Under reduced-precision
        autocast (bf16 inference) the per-modality convolutions and the heads stay float32: in
        bf16 the convolutions shift the velocity by a near-constant few mm/s, which the filter
        integrates into position, and bf16 heads would round the measurements to 3 digits."""
        device = inputs[0].device.type
        reduced = torch.is_autocast_enabled(device)
        if reduced:
            with torch.autocast(device, enabled=False):
                h = self.embed([x.float() for x in inputs])
        else:
            h = self.embed(inputs)
        if self.pe is not None:
            h = self.pe(h)
        h = self.backbone(h, last_only=not self.cfg.dense)
        if not self.cfg.dense:
            h = h[:, -1]
        if reduced:
            with torch.autocast(device, enabled=False):
                return self._heads(h.float())
        return self._heads(h)

    def _heads(self, h: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        hs = h.detach() if self.sigma_stop_grad else h
        return self.head_v(h), self.head_sigma(hs).clamp_min(self.cfg.logsig_min)
