"""Training configuration: frozen dataclasses, saved as JSON beside every checkpoint and result.

A configuration file (TOML or JSON) mirrors the dataclasses::

    epochs = 60
    nll_from_epoch = 50
    model = "aiio"                       # a preset name or a [model] table of ModelConfig fields
    [data]
    fractions = [0.7, 0.15, 0.15]
    [[data.sources]]
    path = "../shared/data/dido/v_*"
    [data.reference]                     # optional: training without motion capture
    source = "gps-receiver"
    latency = "auto"
    noise = "auto"
"""

from __future__ import annotations

import dataclasses
import json
import math
import tomllib
from dataclasses import dataclass, field
from enum import StrEnum
from pathlib import Path

from aeroio.choices import parse_choice, plain
from aeroio.data.reference import ReferenceConfig
from aeroio.data.windows import WindowMode
from aeroio.errors import AeroioError
from aeroio.models.checkpoint import Checkpoint
from aeroio.models.config import PRESET_MODELS, ModelConfig
from aeroio.train.sources import Source


class LrSchedule(StrEnum):
    none = "none"
    cosine = "cosine"
    """To 5 % of lr over the run."""
    step = "step"
    """×0.5 every step_every epochs."""


class NllMode(StrEnum):
    joint = "joint"
    detached = "detached"


class Device(StrEnum):
    auto = "auto"
    cpu = "cpu"
    cuda = "cuda"


_CHOICES = {"lr_schedule": LrSchedule, "nll_mode": NllMode, "device": Device}


@dataclass(frozen=True)
class DataConfig:
    """Which logs, how they are split and windowed."""

    sources: tuple[Source, ...] = ()
    fractions: tuple[float, float, float] = (0.7, 0.15, 0.15)
    """Time fractions within each sequence for train/val/test (sources without a split)."""
    rate: float = 100.0
    """Uniform grid rate, Hz."""
    root: str = "."
    """Folder that relative source paths start from (the config file's folder)."""
    reference: ReferenceConfig = field(default_factory=ReferenceConfig)
    """The velocity reference trained against (default: the logs' motion capture as it is)."""

    def __post_init__(self) -> None:
        f = self.fractions
        if (len(f) != 3 or not all(isinstance(x, int | float) for x in f)
                or min(f) < 0 or abs(sum(f) - 1) > 1e-9):
            raise AeroioError(f"data fractions must be three numbers ≥ 0 summing to 1, got {f}")
        if not (isinstance(self.rate, int | float) and self.rate > 0):
            raise AeroioError(f"data rate must be a positive number (Hz), got {self.rate!r}")
        shares = sum(src.share or 0.0 for src in self.sources)
        if shares > 1 + 1e-9:
            raise AeroioError(f"the data sources' shares sum to {shares:g}: at most 1 (the "
                              "fractions of each epoch's training windows)")

    def with_val_trained(self) -> DataConfig:
        """The same data with the val split trained on: sources split ``val`` become ``train``,
        the time fractions (train, val, test) become (train + val, 0, test), so that the
        training part runs on into what was val, and ``parts`` name train for val. The test
        split is untouched."""
        def fold(src: Source) -> Source:
            if src.split == "val":
                return dataclasses.replace(src, split="train")
            if src.parts is not None and "val" in src.parts:
                parts = tuple(dict.fromkeys("train" if p == "val" else p for p in src.parts))
                return dataclasses.replace(src, parts=parts)
            return src

        a, b, c = self.fractions
        return dataclasses.replace(self, sources=tuple(fold(s) for s in self.sources),
                                   fractions=(a + b, 0.0, c))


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
    nll_mode: NllMode = NllMode.joint
    """joint (the reference: the NLL trains mean and σ) or detached (the Huber loss keeps
    training the network; the NLL sees the mean and the features detached and trains the σ head
    alone, so that the mean does not trade accuracy for confidence on the training set)."""
    lr: float = 3e-4
    batch_size: int = 128
    weight_decay: float = 0.0
    lr_schedule: LrSchedule = LrSchedule.none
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
    augment_mirror: tuple[int, ...] | None = None
    """The rotor columns of the vehicle mirrored left to right (body y → −y): column i of the
    mirror image is column ``augment_mirror[i]``. Given, each training window is mirrored with
    probability ½ (accelerometer and velocity y and gyroscope x, z negated, rotor columns
    permuted): an exact symmetry of a left-right symmetric vehicle, whose mirrored rotors spin
    the other way as their counterparts do. A quad X in Betaflight's motor order (rear right,
    front right, rear left, front left) is [2, 3, 0, 1]. AI-IO body-velocity models only."""
    final_fit: bool = False
    """Train on the val split too and keep the final epoch's weights: the last fit of a recipe
    whose choices (epochs, options, filter settings) were made before, on val or by
    cross-validation (``python -m bench cv``). The saved configuration has no val split left
    (:meth:`DataConfig.with_val_trained`); tune such a model with ``aeroio tune
    --choose-with`` a model of its recipe trained without it."""
    device: Device = Device.auto
    """auto (CUDA when present), cpu or cuda."""
    threads: int = 0
    """torch intra-op threads (0: leave torch's default)."""

    def __post_init__(self) -> None:
        def need(ok: bool, name: str, what: str) -> None:
            if not ok:
                raise AeroioError(f"training option {name} must be {what}, got "
                                  f"{getattr(self, name)!r}")

        def is_int(x) -> bool:
            return isinstance(x, int) and not isinstance(x, bool)

        def is_num(x) -> bool:
            return isinstance(x, int | float) and not isinstance(x, bool) and math.isfinite(x)

        need(is_int(self.epochs) and self.epochs >= 1, "epochs", "an integer ≥ 1")
        need(is_int(self.nll_from_epoch) and self.nll_from_epoch >= 1, "nll_from_epoch",
             "an integer ≥ 1")
        need(is_int(self.batch_size) and self.batch_size >= 1, "batch_size", "an integer ≥ 1")
        need(is_int(self.val_stride) and self.val_stride >= 1, "val_stride", "an integer ≥ 1")
        need(is_int(self.step_every) and self.step_every >= 1, "step_every", "an integer ≥ 1")
        need(is_int(self.seed), "seed", "an integer")
        need(is_int(self.threads) and self.threads >= 0, "threads", "an integer ≥ 0")
        need(isinstance(self.final_fit, bool), "final_fit", "true or false")
        if self.final_fit:
            object.__setattr__(self, "data", self.data.with_val_trained())
        need(self.max_windows_per_epoch is None or (is_int(self.max_windows_per_epoch)
             and self.max_windows_per_epoch >= 1), "max_windows_per_epoch",
             "an integer ≥ 1 (or absent: all windows)")
        need(is_num(self.lr) and self.lr >= 0, "lr", "a number ≥ 0")
        need(is_num(self.huber_delta) and self.huber_delta > 0, "huber_delta", "a number > 0")
        need(is_num(self.weight_decay) and self.weight_decay >= 0, "weight_decay",
             "a number ≥ 0")
        need(is_num(self.grad_clip) and self.grad_clip >= 0, "grad_clip", "a number ≥ 0")
        need(is_num(self.ema_decay) and 0 <= self.ema_decay < 1, "ema_decay", "in [0, 1)")
        for name in ("augment_acc_bias", "augment_gyr_bias", "augment_acc_noise",
                     "augment_gyr_noise"):
            need(is_num(getattr(self, name)) and getattr(self, name) >= 0, name, "a number ≥ 0")
        for name, kind in _CHOICES.items():
            object.__setattr__(self, name, parse_choice(kind, getattr(self, name),
                                                        f"training option {name}"))
        if self.augment_mirror is not None:
            perm = self.augment_mirror
            ok = (isinstance(perm, list | tuple) and all(is_int(i) for i in perm)
                  and sorted(perm) == list(range(self.model.n_motors))
                  and all(perm[i] == j and perm[j] == i for i, j in enumerate(perm)))
            need(ok, "augment_mirror", f"a permutation of 0..{self.model.n_motors - 1} that "
                 "is its own inverse (the left-right mirror)")
            need(self.model.kind == "aiio" and not self.model.uses_attitude, "augment_mirror",
                 "given only for AI-IO models (no attitude input)")
            object.__setattr__(self, "augment_mirror", tuple(perm))
        if abs(self.data.rate - self.model.rate) > 1e-9:
            raise AeroioError(f"data rate {self.data.rate} Hz differs from the model rate "
                              f"{self.model.rate} Hz")

    @property
    def window_mode(self) -> WindowMode:
        """How training windows are cut: dense (offline) models see whole-length windows."""
        return WindowMode.offline if self.model.dense else WindowMode.online

    def to_dict(self) -> dict:
        """Plain values (enums as their strings), as checkpoints and results store it."""
        return plain(dataclasses.asdict(self))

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
        elif isinstance(m, dict):
            d["model"] = ModelConfig(**m)
        else:
            raise AeroioError(f"model must be a preset name or a [model] table, got {m!r}")
        data = dict(d.get("data", {}))
        mode = data.pop("mode", None)  # older configs: the window mode, now model.dense's
        if mode is not None and mode != ("offline" if d["model"].dense else "online"):
            raise AeroioError(f"data mode {mode!r} contradicts model dense = "
                              f"{d['model'].dense} (the window mode follows the model)")
        data["sources"] = tuple(Source(**s) for s in data.get("sources", ()))
        if "fractions" in data:
            data["fractions"] = tuple(data["fractions"])
        if isinstance(data.get("reference"), dict):
            data["reference"] = ReferenceConfig(**data["reference"])
        if root is not None and "root" not in data:
            data["root"] = str(root)
        d["data"] = DataConfig(**data)
        known = {f.name for f in dataclasses.fields(TrainConfig)}
        unknown = set(d) - known
        if unknown:
            raise AeroioError(f"unknown training option(s): {', '.join(sorted(unknown))}")
        return TrainConfig(**d)

    @staticmethod
    def of(checkpoint: Checkpoint) -> TrainConfig:
        """The full configuration a checkpoint was trained with."""
        return TrainConfig.from_dict(checkpoint.data["config"])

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
