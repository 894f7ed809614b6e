"""Velocity networks: AI-IO (and its ablation variants) and the AirIO- and IMO-style baselines."""

from __future__ import annotations

from aeroio.models.config import ModelConfig


def build_model(cfg: ModelConfig, rotor_mean=None, rotor_std=None, drag=None):
    """The network described by ``cfg`` (a ``torch.nn.Module``); ``rotor_mean``/``rotor_std``
    (n,) are the frozen normalisation statistics of ω² measured on the training set, ``drag``
    the (c, b) of the drag prior (``physics = "drag-residual"``, see models.physics)."""
    from aeroio.models.aiio import AIIONet
    from aeroio.models.baselines import AirIONet, IMONet

    if cfg.members > 1:
        from dataclasses import replace

        from aeroio.models.ensemble import Ensemble

        one = replace(cfg, members=1)
        return Ensemble([build_model(one, rotor_mean, rotor_std, drag)
                         for _ in range(cfg.members)])
    if cfg.kind == "aiio":
        return AIIONet(cfg, rotor_mean, rotor_std, drag)
    cls = {"airio": AirIONet, "imo": IMONet}[cfg.kind]
    return cls(cfg, rotor_mean, rotor_std)


__all__ = ["ModelConfig", "build_model"]
