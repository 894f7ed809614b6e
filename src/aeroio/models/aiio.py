"""The AI-IO network: per-modality 1-D CNN → sinusoidal positional encoding → transformer encoder
→ two linear heads (velocity, log σ) on the last token (paper Fig. 2 and Sec. III-B).

Inputs (B, L, ·) at the checkpoint's rate: body accelerometer (3, gravity included), gyroscope
(3) and rotor speeds (n, rad/s). Rotor speeds enter squared and normalised with the training
set's mean and std per motor, frozen in buffers (the reference code keeps updating them at
inference; here nothing changes inside ``forward``). Output: body-frame velocity (B, 3) m/s and
log σ (B, 3) (per token, (B, T, 3), in offline mode).
"""

from __future__ import annotations

import torch
from torch import nn

from aeroio.models.base import WindowNet
from aeroio.models.config import ModelConfig
from aeroio.models.physics import DragPrior


class RotorNorm(nn.Module):
    """ω² normalised per channel with frozen statistics: (B, L, n) rad/s → (B, L, n or 1)."""

    def __init__(self, n: int, collective: bool, mean=None, std=None) -> None:
        super().__init__()
        k = 1 if collective else n
        self.collective = collective
        mean = torch.zeros(k) if mean is None else torch.as_tensor(mean, dtype=torch.float32)
        std = torch.ones(k) if std is None else torch.as_tensor(std, dtype=torch.float32)
        if collective and mean.numel() != 1:
            mean, std = mean.mean().reshape(1), std.mean().reshape(1)
        self.register_buffer("mean", mean.reshape(k).clone())
        self.register_buffer("std", std.reshape(k).clone())

    mean: torch.Tensor  # buffers: the frozen training statistics
    std: torch.Tensor

    def forward(self, rotor: torch.Tensor) -> torch.Tensor:
        w2 = rotor * rotor
        if self.collective:
            w2 = w2.mean(dim=-1, keepdim=True)
        return (w2 - self.mean) / self.std


class AIIONet(WindowNet):
    """See module docstring; ``cfg`` selects the paper's ablation variants."""

    def __init__(self, cfg: ModelConfig, rotor_mean=None, rotor_std=None, drag=None) -> None:
        c = cfg.branch_channels
        if cfg.rotor_input == "none":
            ins, outs = [3, 3], [c * 3 // 2, c * 3 - c * 3 // 2]  # keep d_model
        else:
            coll = cfg.rotor_input == "collective"
            ins, outs = [3, 3, 1 if coll else cfg.n_motors], [c, c, c]
        super().__init__(cfg, ins, outs, positional=True)
        self.rotor_norm: RotorNorm | None = None
        if cfg.rotor_input != "none":
            self.rotor_norm = RotorNorm(cfg.n_motors, cfg.rotor_input == "collective",
                                        rotor_mean, rotor_std)
        self.drag: DragPrior | None = None
        if cfg.physics == "drag-residual":
            c_drag, b_drag = (None, None) if drag is None else drag
            self.drag = DragPrior(cfg.drag_samples, c_drag, b_drag)

    def forward(self, acc: torch.Tensor, gyr: torch.Tensor, rotor: torch.Tensor,
                q: torch.Tensor | None = None) -> tuple[torch.Tensor, torch.Tensor]:
        inputs = [acc, gyr]
        if self.rotor_norm is not None:
            inputs.append(self.rotor_norm(rotor))
        mean, logsig = self.run(inputs)
        if self.drag is not None:
            prior = self.drag(acc, rotor)
            mean = torch.cat([mean[:, :2] + prior, mean[:, 2:]], dim=1)
        return mean, logsig
