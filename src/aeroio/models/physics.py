"""A rotor-drag prior for the velocity networks, so that they degrade gracefully beyond the
training speeds: the induced-drag part of paper equation (2) extrapolates linearly in v where a
network saturates.

Horizontal body axes j ∈ {x, y}: ã_j = −c_j ω_m² v_j + b_j (eq. 2 reduced to its induced-drag
term plus the accelerometer offset; ω_m² = mean of ωᵢ²), inverted on the window's last ``k``
samples (a causal mean, which removes most vibration):

    v_drag,j = −(mean ã_j − b_j) / (c_j · mean ω_m²)

With ``physics = "drag-residual"`` the network predicts the residual: v̂_xy = v_drag + head_xy,
v̂_z = head_z. c and b are fitted by least squares on the training windows' own moving means and
frozen in buffers, like the rotor normalisation."""

from __future__ import annotations

import numpy as np
import torch
from torch import nn

from aeroio.errors import AeroioError


def _moving_mean(x: np.ndarray, k: int) -> np.ndarray:
    """Causal mean over the last k samples (the first k − 1 use what there is)."""
    c = np.cumsum(np.concatenate([np.zeros((1,) + x.shape[1:]), x]), axis=0)
    n = np.minimum(np.arange(1, x.shape[0] + 1), k)
    idx = np.arange(1, x.shape[0] + 1)
    return (c[idx] - c[idx - n]) / n.reshape((-1,) + (1,) * (x.ndim - 1))


def fit_drag(seqs, k: int) -> tuple[np.ndarray, np.ndarray]:
    """(c (2,), b (2,)) of the module docstring's model over sequences with rotor speeds and
    ground truth (``aeroio.data.sequence.Sequence``): least squares on causal k-sample means."""
    rows_a: list[list[np.ndarray]] = [[], []]
    rows_y: list[list[np.ndarray]] = [[], []]
    for s in seqs:
        if not s.has_rotors:
            raise AeroioError(f"{s.name}: the drag prior needs rotor speeds")
        acc = _moving_mean(s.acc[:, :2], k)
        w2 = _moving_mean(np.mean(s.rotor**2, axis=1), k)
        for j in range(2):
            rows_a[j].append(np.column_stack([-w2 * s.v_b[:, j], np.ones_like(w2)]))
            rows_y[j].append(acc[:, j])
    c, b = np.zeros(2), np.zeros(2)
    for j in range(2):
        c[j], b[j] = np.linalg.lstsq(np.concatenate(rows_a[j]), np.concatenate(rows_y[j]),
                                     rcond=None)[0]
    if not np.all(c > 0):
        raise AeroioError(f"the fitted drag coefficients {c.tolist()} are not positive: the "
                          "training flights do not show rotor drag (too slow, or no rotor data)")
    return c, b


class DragPrior(nn.Module):
    """v_drag (B, 2) m/s body x, y from the last ``k`` samples of acc (B, L, 3) m/s² and rotor
    speeds (B, L, n) rad/s, with frozen c, b (module docstring)."""

    def __init__(self, k: int, c=None, b=None) -> None:
        super().__init__()
        self.k = k
        self.register_buffer("c", torch.ones(2) if c is None else
                             torch.as_tensor(c, dtype=torch.float32).reshape(2).clone())
        self.register_buffer("b", torch.zeros(2) if b is None else
                             torch.as_tensor(b, dtype=torch.float32).reshape(2).clone())

    c: torch.Tensor  # buffers (registered in __init__)
    b: torch.Tensor

    def forward(self, acc: torch.Tensor, rotor: torch.Tensor) -> torch.Tensor:
        a = acc[:, -self.k:, :2].mean(dim=1)
        w2 = (rotor[:, -self.k:] ** 2).mean(dim=(1, 2)).unsqueeze(-1)
        return -(a - self.b) / (self.c * w2.clamp_min(1.0))
