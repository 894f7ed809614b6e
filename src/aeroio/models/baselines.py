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

from aeroio.models.aiio import RotorNorm
from aeroio.models.base import WindowNet
from aeroio.models.config import ModelConfig


def quat_to_matrix(q: torch.Tensor) -> torch.Tensor:
    """(…, 4) x,y,z,w unit quaternions → (…, 3, 3) rotation matrices."""
    x, y, z, w = q.unbind(-1)
    return torch.stack([
        1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w),
        2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w),
        2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y),
    ], dim=-1).reshape(*q.shape[:-1], 3, 3)


class AirIONet(WindowNet):
    """AirIO-style body-velocity network (see module docstring)."""

    def __init__(self, cfg: ModelConfig, rotor_mean=None, rotor_std=None) -> None:
        c = cfg.branch_channels
        super().__init__(cfg, [3, 3, 9], [c, c, c], positional=False)

    def forward(self, acc: torch.Tensor, gyr: torch.Tensor, rotor: torch.Tensor,
                q: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        R = quat_to_matrix(q).flatten(-2)
        return self.run([acc, gyr, R])


class IMONet(WindowNet):
    """IMO-style displacement network (see module docstring)."""

    def __init__(self, cfg: ModelConfig, rotor_mean=None, rotor_std=None) -> None:
        c = cfg.branch_channels * 3 // 2
        super().__init__(cfg, [3, 3], [c, c], positional=False)
        self.rotor_norm = RotorNorm(cfg.n_motors, True, rotor_mean, rotor_std)

    def forward(self, acc: torch.Tensor, gyr: torch.Tensor, rotor: torch.Tensor,
                q: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        R = quat_to_matrix(q)
        gyr_w = (R @ gyr.unsqueeze(-1)).squeeze(-1)
        # collective thrust ∝ mean ω², scaled by the frozen training std (positive, unshifted)
        w2 = (rotor * rotor).mean(dim=-1, keepdim=True) / self.rotor_norm.std
        thrust_w = R[..., :, 2] * w2
        return self.run([gyr_w, thrust_w])
