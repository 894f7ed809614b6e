"""The network's arithmetic offline (light: the CLI reads it without importing torch)."""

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
