"""Velocity networks: AI-IO (and its ablation variants) and the AirIO- and IMO-style baselines."""

from __future__ import annotations

from aeroio.models.config import ModelConfig


def build_model(cfg: ModelConfig, rotor_mean=None, rotor_std=None):
    """The network described by ``cfg`` (a ``torch.nn.Module``); ``rotor_mean``/``rotor_std``
    (n,) are the frozen normalisation statistics of ω² measured on the training set."""
    from aeroio.models.aiio import AIIONet
    from aeroio.models.baselines import AirIONet, IMONet

    cls = {"aiio": AIIONet, "airio": AirIONet, "imo": IMONet}[cfg.kind]
    return cls(cfg, rotor_mean, rotor_std)


__all__ = ["ModelConfig", "build_model"]
