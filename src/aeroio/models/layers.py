"""Building blocks shared by the networks."""

from __future__ import annotations

import math

import torch
from torch import nn


class SinusoidalPE(nn.Module):
    """Fixed sinusoidal positional encoding (Vaswani et al. 2017), added to (B, T, d) tokens."""

    def __init__(self, d_model: int, max_len: int = 2048) -> None:
        super().__init__()
        pos = torch.arange(max_len).unsqueeze(1)
        div = torch.exp(torch.arange(0, d_model, 2) * (-math.log(10000.0) / d_model))
        pe = torch.zeros(max_len, d_model)
        pe[:, 0::2] = torch.sin(pos * div)
        pe[:, 1::2] = torch.cos(pos * div[: d_model // 2])
        self.register_buffer("pe", pe, persistent=False)

    pe: torch.Tensor  # buffer

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return x + self.pe[: x.shape[1]]


class ModalityEmbedding(nn.Module):
    """One Conv1d (kernel k, no padding) or one Linear per modality, concatenated channel-wise:
    inputs (B, L, c_i) each → tokens (B, T, Σ out_i), T = L − k + 1 (conv) or L (linear)."""

    def __init__(self, in_channels: list[int], out_channels: list[int], kind: str, kernel: int
                 ) -> None:
        super().__init__()
        self.kind = kind
        if kind == "cnn":
            self.branches = nn.ModuleList(nn.Conv1d(i, o, kernel) for i, o in
                                          zip(in_channels, out_channels, strict=True))
        else:
            self.branches = nn.ModuleList(nn.Linear(i, o) for i, o in
                                          zip(in_channels, out_channels, strict=True))
        self.offset = kernel - 1 if kind == "cnn" else 0

    def forward(self, inputs: list[torch.Tensor]) -> torch.Tensor:
        if self.kind == "cnn":
            out = [b(x.transpose(1, 2)).transpose(1, 2) for b, x in
                   zip(self.branches, inputs, strict=True)]
        else:
            out = [b(x) for b, x in zip(self.branches, inputs, strict=True)]
        return torch.cat(out, dim=-1)


class TCN(nn.Module):
    """Residual dilated causal convolutions (Bai et al. 2018) on (B, T, d) → (B, T, d)."""

    def __init__(self, d: int, levels: int = 4, kernel: int = 3, dropout: float = 0.2) -> None:
        super().__init__()
        self.blocks = nn.ModuleList()
        self.pads = []
        for i in range(levels):
            dil = 2**i
            self.pads.append((kernel - 1) * dil)
            self.blocks.append(nn.Sequential(
                nn.Conv1d(d, d, kernel, dilation=dil), nn.ReLU(), nn.Dropout(dropout)))

    def forward(self, x: torch.Tensor, last_only: bool = False) -> torch.Tensor:
        h = x.transpose(1, 2)
        for pad, block in zip(self.pads, self.blocks, strict=True):
            h = h + block(nn.functional.pad(h, (pad, 0)))
        return h.transpose(1, 2)


class Dropout(nn.Module):
    """Inverted dropout whose CPU mask comes from 8-bit random integers: drop probability
    round(256 p)/256, about 3× faster than ``bernoulli_`` on a CPU (the training bottleneck of
    this 70 k-parameter model). On CUDA it is ``nn.functional.dropout``."""

    def __init__(self, p: float) -> None:
        super().__init__()
        self.p = p
        self.k = round(256 * p)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        if not self.training or self.k == 0:
            return x
        if x.is_cuda:
            return nn.functional.dropout(x, self.p, True)
        keep = torch.empty(x.shape, dtype=torch.uint8).random_(0, 256) >= self.k
        return x * keep * (256.0 / (256 - self.k))


class EncoderLayer(nn.Module):
    """Post-LN transformer encoder layer with the parameters of
    ``nn.TransformerEncoderLayer(d, heads, ff, dropout, activation="relu", norm_first=False)``:

        x ← LN₁(x + Dropout(MHA(x)));  x ← LN₂(x + Dropout(W₂ Dropout(ReLU(W₁ x))))

    Attention runs through ``scaled_dot_product_attention``; dropout on the attention weights is
    its own rate ``attn_dropout`` (the reference uses ``dropout`` there too — on a CPU that alone
    costs about 6× the training time, so aeroio's default leaves it off)."""

    def __init__(self, d: int, heads: int, ff: int, dropout: float, attn_dropout: float) -> None:
        super().__init__()
        self.heads = heads
        self.attn_dropout = attn_dropout
        self.in_proj = nn.Linear(d, 3 * d)
        self.out_proj = nn.Linear(d, d)
        self.linear1 = nn.Linear(d, ff)
        self.linear2 = nn.Linear(ff, d)
        self.norm1 = nn.LayerNorm(d)
        self.norm2 = nn.LayerNorm(d)
        self.drop = Dropout(dropout)

    def forward(self, x: torch.Tensor, last_only: bool = False) -> torch.Tensor:
        """(B, T, d) → (B, T, d), or (B, 1, d) for the last token only (its output depends on
        every token through the keys and values, but needs only the last query)."""
        B, T, d = x.shape
        h = d // self.heads
        qkv = self.in_proj(x)
        k, v = (qkv[..., d:2 * d].view(B, T, self.heads, h).transpose(1, 2),
                qkv[..., 2 * d:].view(B, T, self.heads, h).transpose(1, 2))
        if last_only:
            x, qkv = x[:, -1:], qkv[:, -1:]
        q = qkv[..., :d].view(B, x.shape[1], self.heads, h).transpose(1, 2)
        a = nn.functional.scaled_dot_product_attention(
            q, k, v, dropout_p=self.attn_dropout if self.training else 0.0)
        x = self.norm1(x + self.drop(self.out_proj(a.transpose(1, 2).reshape(B, -1, d))))
        y = self.linear2(self.drop(torch.relu(self.linear1(x))))
        return self.norm2(x + self.drop(y))


class Transformer(nn.Module):
    """A stack of :class:`EncoderLayer`; with ``last_only`` the final layer computes only the
    last token (identical output for it, about half the work of the whole stack)."""

    def __init__(self, d: int, n_layers: int, heads: int, ff: int, dropout: float,
                 attn_dropout: float) -> None:
        super().__init__()
        self.layers = nn.ModuleList(EncoderLayer(d, heads, ff, dropout, attn_dropout)
                                    for _ in range(n_layers))

    def forward(self, x: torch.Tensor, last_only: bool = False) -> torch.Tensor:
        for i, layer in enumerate(self.layers):
            x = layer(x, last_only and i == len(self.layers) - 1)
        return x


def make_backbone(kind: str, d: int, n_layers: int, n_heads: int, ff: int, dropout: float,
                  attn_dropout: float = 0.0) -> nn.Module:
    """(B, T, d) → (B, T, d): post-LN transformer encoder, TCN or GRU."""
    if kind == "transformer":
        return Transformer(d, n_layers, n_heads, ff, dropout, attn_dropout)
    if kind == "tcn":
        return TCN(d, levels=5, kernel=3, dropout=dropout)
    return _GRU(d, n_layers, dropout)


class _GRU(nn.Module):
    def __init__(self, d: int, n_layers: int, dropout: float) -> None:
        super().__init__()
        self.gru = nn.GRU(d, d, n_layers, batch_first=True, dropout=dropout)

    def forward(self, x: torch.Tensor, last_only: bool = False) -> torch.Tensor:
        return self.gru(x)[0]
