"""Every shipped AI-IO network recomputed for one window by a plain-numpy implementation of the
architecture written from the paper's description (per-modality 1-D convolution → sinusoidal
positional encoding → post-LN transformer encoder → linear heads on the last token; the
rotor-drag residual of ``physics = "drag-residual"``; deep ensembles as the mixture of their
members), from the checkpoint's raw weights — not against stored outputs."""

import dataclasses
import json

import numpy as np
import pytest
import torch

from aeroio.models.checkpoint import load_checkpoint
from aeroio.models.shipped import available, shipped_checkpoint, weights_dir


def _conv1d(x, w, b):
    """x (L, c_in), w (c_out, c_in, k) → (L − k + 1, c_out), no padding (cross-correlation)."""
    k = w.shape[2]
    cols = np.stack([x[i:i + k] for i in range(x.shape[0] - k + 1)])  # (T, k, c_in)
    return np.einsum("tkc,ock->to", cols, w) + b


def _layer_norm(x, g, b, eps=1e-5):
    mu = x.mean(-1, keepdims=True)
    var = ((x - mu) ** 2).mean(-1, keepdims=True)
    return (x - mu) / np.sqrt(var + eps) * g + b


def _encoder_layer(x, s, p, heads):
    """Post-LN: x ← LN₁(x + MHA(x)); x ← LN₂(x + W₂ ReLU(W₁ x))."""
    T, d = x.shape
    h = d // heads
    qkv = x @ s[p + "in_proj.weight"].T + s[p + "in_proj.bias"]
    q, k, v = qkv[:, :d], qkv[:, d:2 * d], qkv[:, 2 * d:]
    out = np.empty((T, d))
    for i in range(heads):
        sl = slice(i * h, (i + 1) * h)
        a = q[:, sl] @ k[:, sl].T / np.sqrt(h)
        a = np.exp(a - a.max(axis=1, keepdims=True))
        out[:, sl] = (a / a.sum(axis=1, keepdims=True)) @ v[:, sl]
    x = _layer_norm(x + out @ s[p + "out_proj.weight"].T + s[p + "out_proj.bias"],
                    s[p + "norm1.weight"], s[p + "norm1.bias"])
    y = np.maximum(x @ s[p + "linear1.weight"].T + s[p + "linear1.bias"], 0.0)
    y = y @ s[p + "linear2.weight"].T + s[p + "linear2.bias"]
    return _layer_norm(x + y, s[p + "norm2.weight"], s[p + "norm2.bias"])


def _aiio(s, cfg, acc, gyr, rotor, p=""):
    """(mean (3,), log σ (3,)) of one AI-IO network for one window (L, ·)."""
    w2 = rotor**2
    if cfg["rotor_input"] == "collective":
        w2 = w2.mean(axis=1, keepdims=True)
    r = (w2 - s[p + "rotor_norm.mean"]) / s[p + "rotor_norm.std"]
    tokens = np.concatenate([_conv1d(x, s[f"{p}embed.branches.{i}.weight"],
                                     s[f"{p}embed.branches.{i}.bias"])
                             for i, x in enumerate((acc, gyr, r))], axis=1)
    T, d = tokens.shape
    pos = np.arange(T)[:, None]
    div = np.exp(np.arange(0, d, 2) * (-np.log(10000.0) / d))
    pe = np.zeros((T, d))
    pe[:, 0::2], pe[:, 1::2] = np.sin(pos * div), np.cos(pos * div)
    x = tokens + pe
    for i in range(cfg["n_layers"]):
        x = _encoder_layer(x, s, f"{p}backbone.layers.{i}.", cfg["n_heads"])
    last = x[-1]
    mean = s[p + "head_v.weight"] @ last + s[p + "head_v.bias"]
    logsig = np.maximum(s[p + "head_sigma.weight"] @ last + s[p + "head_sigma.bias"],
                        cfg["logsig_min"])
    if cfg["physics"] == "drag-residual":  # v_drag = −(mean ã − b) / (c · mean ω²), body x, y
        k = cfg["drag_samples"]
        a = acc[-k:, :2].mean(axis=0)
        w2m = max((rotor[-k:] ** 2).mean(), 1.0)
        mean[:2] += -(a - s[p + "drag.b"]) / (s[p + "drag.c"] * w2m)
    return mean, logsig


def _models():
    out = []
    for n in available():
        m = json.loads((weights_dir() / f"{n}.json").read_text())["model"]
        if m["kind"] == "aiio" and m["backbone"] == "transformer":
            out.append(n)
    return out


@pytest.mark.parametrize("name", _models())
def test_shipped_network_equals_a_numpy_reimplementation(name):
    ck = load_checkpoint(shipped_checkpoint(name))
    cfg = dataclasses.asdict(ck.model_config)  # defaults filled in for older checkpoints
    state = {k: v.double().numpy() for k, v in ck.data["model_state"].items()}
    rng = np.random.default_rng(7)
    L, n = cfg["window"], cfg["n_motors"]
    acc = rng.normal(0, 2, (L, 3)) + [0, 0, 9.8]
    gyr = rng.normal(0, 0.5, (L, 3))
    command = bool(ck.data.get("rotor_command", False))
    rotor = rng.uniform(0.3, 0.8, (L, n)) if command else rng.uniform(900, 2000, (L, n))
    members = cfg["members"]
    outs = [_aiio(state, cfg, acc, gyr, rotor, f"members.{i}." if members > 1 else "")
            for i in range(members)]
    mu = np.array([o[0] for o in outs])
    var = np.exp(2 * np.array([o[1] for o in outs]))
    mean = mu.mean(axis=0)  # the mixture: mean of the means, variance of the mixture
    logsig = 0.5 * np.log((var + mu**2).mean(axis=0) - mean**2)
    net = ck.model().double().eval()
    with torch.no_grad():
        t = [torch.from_numpy(x)[None] for x in (acc, gyr, rotor)]
        m, s = net(*t, torch.zeros(1, L, 4, dtype=torch.float64))
    # float64 throughout but the positional encoding, a float32 buffer: agreement to ~1e-7
    np.testing.assert_allclose(m[0].numpy(), mean, rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(s[0].numpy(), logsig, rtol=1e-5, atol=1e-6)
