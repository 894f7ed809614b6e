"""Baselines trained by the same pipeline.

* AirIO-style (Qiu et al. 2025): the IMU in the body frame plus an *attitude encoding* (here the
  rotation matrix, 9 channels, continuous and unambiguous) as a third modality; body-frame
  velocity and uncertainty; no rotor speed; CNN encoder + GRU.
* IMO-style (Cioffi et al. 2023): gyroscope and collective thrust (normalised mean ω² along body
  z) both rotated into the world frame with the attitude; a TCN; the target is the world-frame
  displacement over the window (0.5 s at 100 Hz: 51 samples) with its uncertainty.
"""

from __future__ import annotations

import torch
from torch import nn

from aeroio.models.aiio import RotorNorm
from aeroio.models.config import ModelConfig
from aeroio.models.layers import ModalityEmbedding, make_backbone


def quat_to_matrix(q: torch.Tensor) -> torch.Tensor:
    """(…, 4) x,y,z,w unit quaternions → (…, 3, 3) rotation matrices."""
    x, y, z, w = q.unbind(-1)
    return torch.stack([
        1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w),
        2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w),
        2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y),
    ], dim=-1).reshape(*q.shape[:-1], 3, 3)


class _Heads(nn.Module):
    def __init__(self, cfg: ModelConfig, ins: list[int], c: int) -> None:
        super().__init__()
        self.cfg = cfg
        outs = [c] * len(ins)
        d = sum(outs)
        self.embed = ModalityEmbedding(ins, outs, cfg.embedding, cfg.kernel)
        self.backbone = make_backbone(cfg.backbone, d, cfg.n_layers, cfg.n_heads, cfg.ff,
                                      cfg.dropout, cfg.attn_dropout)
        self.head_v = nn.Linear(d, 3)
        self.head_sigma = nn.Linear(d, 3)

    @property
    def offset(self) -> int:
        return self.embed.offset

    def run(self, inputs: list[torch.Tensor]) -> tuple[torch.Tensor, torch.Tensor]:
        h = self.backbone(self.embed(inputs), last_only=not self.cfg.dense)
        if not self.cfg.dense:
            h = h[:, -1]
        return self.head_v(h), self.head_sigma(h).clamp_min(self.cfg.logsig_min)


class AirIONet(_Heads):
    """AirIO-style body-velocity network (see module docstring)."""

    def __init__(self, cfg: ModelConfig, rotor_mean=None, rotor_std=None) -> None:
        super().__init__(cfg, [3, 3, 9], cfg.branch_channels)

    def forward(self, acc: torch.Tensor, gyr: torch.Tensor, rotor: torch.Tensor,
                q: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        R = quat_to_matrix(q).flatten(-2)
        return self.run([acc, gyr, R])


class IMONet(_Heads):
    """IMO-style displacement network (see module docstring)."""

    def __init__(self, cfg: ModelConfig, rotor_mean=None, rotor_std=None) -> None:
        super().__init__(cfg, [3, 3], cfg.branch_channels * 3 // 2)
        self.rotor_norm = RotorNorm(cfg.n_motors, True, rotor_mean, rotor_std)

    def forward(self, acc: torch.Tensor, gyr: torch.Tensor, rotor: torch.Tensor,
                q: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        R = quat_to_matrix(q)
        gyr_w = (R @ gyr.unsqueeze(-1)).squeeze(-1)
        # collective thrust ∝ mean ω², scaled by the frozen training std (positive, unshifted)
        w2 = (rotor * rotor).mean(dim=-1, keepdim=True) / self.rotor_norm.std
        thrust_w = R[..., :, 2] * w2
        return self.run([gyr_w, thrust_w])
