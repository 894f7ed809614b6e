"""The network's arithmetic offline and what runs it (light: the CLI reads it without importing
torch)."""

from __future__ import annotations

from enum import StrEnum


class Precision(StrEnum):
    """The arithmetic of the network's matrix products offline."""

    fp32 = "fp32"
    """float32 throughout (the default, and what streaming runs)."""
    bf16 = "bf16"
    """bfloat16 products under autocast (accumulated in float32) where the CPU has bf16
    units (AVX512-BF16, AMX) or on CUDA, about 1.3× faster; the per-modality convolutions and
    the output heads stay float32; float32 on devices without bf16 units."""


class Runtime(StrEnum):
    """What runs the network offline."""

    auto = "auto"
    """onnxruntime where it can (:data:`onnx`), else torch."""
    onnx = "onnx"
    """onnxruntime on the network's compact ONNX graph (``models.onnx_graph``): AI-IO
    transformers in float32 on a CPU, 2–3× faster than torch there, the same outputs to float32
    rounding."""
    torch = "torch"
    """PyTorch (every network, precision and device)."""
