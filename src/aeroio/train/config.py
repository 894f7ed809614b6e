"""Training configuration: frozen dataclasses, saved as JSON beside every checkpoint and result.

A configuration file (TOML or JSON) mirrors the dataclasses::

    epochs = 60
    nll_from_epoch = 50
    model = "aiio"                       # a preset name or a [model] table of ModelConfig fields
    [data]
    fractions = [0.7, 0.15, 0.15]
    [[data.sources]]
    path = "../shared/data/dido/v_*"
"""

from __future__ import annotations

import dataclasses
import json
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

from aeroio.data.sources import Source
from aeroio.errors import AeroioError
from aeroio.models.config import PRESET_MODELS, ModelConfig


@dataclass(frozen=True)
class DataConfig:
    """Which logs, how they are split and windowed."""

    sources: tuple[Source, ...] = ()
    fractions: tuple[float, float, float] = (0.7, 0.15, 0.15)
    """Time fractions within each sequence for train/val/test (sources without a split)."""
    rate: float = 100.0
    """Uniform grid rate, Hz."""
    mode: str = "online"
    """online (stride 1, target at the last sample) or offline (dense targets)."""
    root: str = "."
    """Folder that relative source paths start from (the config file's folder)."""


@dataclass(frozen=True)
class TrainConfig:
    """Everything that determines a training run."""

    model: ModelConfig = field(default_factory=ModelConfig)
    data: DataConfig = field(default_factory=DataConfig)
    epochs: int = 60
    nll_from_epoch: int = 50
    """First epoch (1-based) trained with the Gaussian NLL; earlier ones use the Huber loss."""
    huber_delta: float = 0.1
    """m/s."""
    lr: float = 3e-4
    batch_size: int = 128
    weight_decay: float = 0.0
    lr_schedule: str = "none"
    """none, cosine (to 5 % of lr over the run) or step (×0.5 every step_every epochs)."""
    step_every: int = 20
    grad_clip: float = 10.0
    ema_decay: float = 0.0
    """Exponential moving average of the weights, updated every step (0: off; e.g. 0.998).
    Validation, checkpoint selection and the saved model use the averaged weights."""
    seed: int = 0
    max_windows_per_epoch: int | None = None
    """Random subset of training windows per epoch (None: all)."""
    val_stride: int = 5
    """Evaluate every k-th validation window."""
    augment_acc_bias: float = 0.0
    """Std of a random accelerometer offset per window, m/s² (0: off)."""
    augment_gyr_bias: float = 0.0
    """Std of a random gyroscope offset per window, rad/s (0: off)."""
    augment_acc_noise: float = 0.0
    """Std of extra white accelerometer noise, m/s²."""
    augment_gyr_noise: float = 0.0
    """Std of extra white gyroscope noise, rad/s."""
    device: str = "auto"
    """auto (CUDA when present), cpu or cuda."""
    threads: int = 0
    """torch intra-op threads (0: leave torch's default)."""

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)

    def to_json(self) -> str:
        return json.dumps(self.to_dict(), indent=1, sort_keys=True)

    @staticmethod
    def from_dict(d: dict, root: Path | None = None) -> TrainConfig:
        d = dict(d)
        m = d.get("model", "aiio")
        if isinstance(m, str):
            if m not in PRESET_MODELS:
                raise AeroioError(f"unknown model preset {m!r} ({', '.join(PRESET_MODELS)})")
            d["model"] = PRESET_MODELS[m]
        else:
            d["model"] = ModelConfig(**m)
        data = dict(d.get("data", {}))
        data["sources"] = tuple(Source(**s) for s in data.get("sources", ()))
        if "fractions" in data:
            data["fractions"] = tuple(data["fractions"])
        if root is not None and "root" not in data:
            data["root"] = str(root)
        d["data"] = DataConfig(**data)
        known = {f.name for f in dataclasses.fields(TrainConfig)}
        unknown = set(d) - known
        if unknown:
            raise AeroioError(f"unknown training option(s): {', '.join(sorted(unknown))}")
        return TrainConfig(**d)

    @staticmethod
    def load(path: str | Path) -> TrainConfig:
        path = Path(path)
        try:
            text = path.read_text()
        except FileNotFoundError:
            raise AeroioError(f"{path}: config file not found") from None
        try:
            d = json.loads(text) if path.suffix == ".json" else tomllib.loads(text)
        except (json.JSONDecodeError, tomllib.TOMLDecodeError) as e:
            raise AeroioError(f"{path}: malformed config: {e}") from None
        try:
            return TrainConfig.from_dict(d, root=path.parent.resolve())
        except TypeError as e:
            raise AeroioError(f"{path}: {e}") from None
