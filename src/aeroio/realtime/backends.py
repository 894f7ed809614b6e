"""Inference backends behind one interface: a window (1, L, ·) in, body velocity and σ out."""

from __future__ import annotations

from enum import StrEnum
from pathlib import Path
from typing import Protocol

import numpy as np

from aeroio.errors import AeroioError
from aeroio.models.config import ModelConfig

INPUTS = ("acc", "gyr", "rotor", "q")


class BackendKind(StrEnum):
    """What runs a checkpoint's network when streaming."""

    onnx = "onnx"
    """onnxruntime, on the checkpoint's ONNX export (made once and cached; the fastest)."""
    torch = "torch"
    """PyTorch (the arithmetic of `aeroio run`, to float32 rounding the same as onnx)."""


class Backend(Protocol):
    """``predict`` takes float32 arrays acc, gyr (B, L, 3), rotor (B, L, n), q (B, L, 4) and returns
    mean (B, 3) and σ (B, 3) as float64; ``command``: the rotor input it was trained on is motor
    commands (fractions 0..1 of full), not speeds."""

    cfg: ModelConfig
    command: bool

    def predict(self, acc: np.ndarray, gyr: np.ndarray, rotor: np.ndarray,
                q: np.ndarray) -> tuple[np.ndarray, np.ndarray]: ...


class TorchBackend:
    """The PyTorch network (CPU by default; ``threads`` intra-op threads)."""

    def __init__(self, net, cfg: ModelConfig, device: str = "cpu", threads: int | None = 1,
                 command: bool = False) -> None:
        import torch

        if threads:
            torch.set_num_threads(threads)
        self.torch = torch
        self.net = net.to(device).eval()
        self.cfg = cfg
        self.device = device
        self.command = command

    @staticmethod
    def from_checkpoint(path: str | Path, device: str = "cpu", threads: int | None = 1
                        ) -> TorchBackend:
        from aeroio.models.checkpoint import load_checkpoint

        ck = load_checkpoint(path)
        return TorchBackend(ck.model(device), ck.model_config, device, threads,
                            bool(ck.data.get("rotor_command", False)))

    def predict(self, acc: np.ndarray, gyr: np.ndarray, rotor: np.ndarray, q: np.ndarray
                ) -> tuple[np.ndarray, np.ndarray]:
        t = self.torch
        with t.inference_mode():
            m, s = self.net(*(t.from_numpy(np.ascontiguousarray(x)).to(self.device)
                              for x in (acc, gyr, rotor, q)))
        if m.ndim == 3:
            m, s = m[:, -1], s[:, -1]
        return m.cpu().numpy().astype(np.float64), np.exp(s.cpu().numpy().astype(np.float64))


class OnnxBackend:
    """onnxruntime on CPU, single-threaded by default (as on an embedded board: multi-threaded
    inference stalls badly when another process holds a core)."""

    def __init__(self, path: str | Path, threads: int = 1) -> None:
        import json

        import onnx

        from aeroio.models.onnx_graph import session

        path = Path(path)
        if not path.exists():
            raise AeroioError(f"{path}: ONNX model not found")
        try:
            meta = {p.key: p.value for p in onnx.load(str(path), load_external_data=False)
                    .metadata_props}
        except Exception as e:
            raise AeroioError(f"{path}: not a readable ONNX model: {e}") from None
        if "aeroio_model_config" not in meta:
            raise AeroioError(f"{path}: not an aeroio export (no model configuration inside)")
        self.cfg = ModelConfig(**json.loads(meta["aeroio_model_config"]))
        self.command = meta.get("aeroio_rotor_command") == "true"
        self.session = session(str(path), threads)
        self.inputs = [i.name for i in self.session.get_inputs()]

    def predict(self, acc: np.ndarray, gyr: np.ndarray, rotor: np.ndarray, q: np.ndarray
                ) -> tuple[np.ndarray, np.ndarray]:
        feed = dict(zip(INPUTS, (acc, gyr, rotor, q), strict=True))
        m, s = self.session.run(None, {k: np.ascontiguousarray(feed[k], dtype=np.float32)
                                       for k in self.inputs})
        if m.ndim == 3:
            m, s = m[:, -1], s[:, -1]
        return m.astype(np.float64), np.exp(s.astype(np.float64))


def load_backend(path: str | Path, threads: int = 1) -> Backend:
    """An export (.onnx) → onnxruntime backend; a checkpoint (.pt) → torch backend (for
    onnxruntime on a checkpoint, load its :func:`~aeroio.realtime.export.cached_export`)."""
    if str(path).endswith(".onnx"):
        return OnnxBackend(path, threads)
    return TorchBackend.from_checkpoint(path, threads=threads)
