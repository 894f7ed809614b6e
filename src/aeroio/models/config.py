"""Model configuration (frozen, saved in every checkpoint)."""

from __future__ import annotations

from dataclasses import dataclass
from enum import StrEnum

from aeroio.choices import parse_choice
from aeroio.errors import AeroioError
from aeroio.log.resample import ImuResampling


class ModelKind(StrEnum):
    """The method: AI-IO, the AirIO-style or the IMO-style baseline."""

    aiio = "aiio"
    airio = "airio"
    imo = "imo"


class Backbone(StrEnum):
    transformer = "transformer"
    tcn = "tcn"
    gru = "gru"


class Embedding(StrEnum):
    cnn = "cnn"
    linear = "linear"


class RotorInput(StrEnum):
    per_motor = "per-motor"
    collective = "collective"
    none = "none"


class Physics(StrEnum):
    none = "none"
    drag_residual = "drag-residual"


class Target(StrEnum):
    """What a network predicts."""

    v_b = "v_b"
    """Body-frame velocity at the window's end, m/s."""
    dp_w = "dp_w"
    """World-frame displacement over the window, m."""


_CHOICES = {"kind": ModelKind, "backbone": Backbone, "embedding": Embedding,
            "rotor_input": RotorInput, "physics": Physics, "imu_resampling": ImuResampling}


MAX_ROTOR_DELAY = 0.5
"""s: the largest accepted ``ModelConfig.rotor_delay`` (half a window of the default)."""

LIMITS = {"n_motors": 16, "window": 2000, "branch_channels": 256, "kernel": 255,
          "n_layers": 12, "n_heads": 64, "ff": 4096, "drag_samples": 2000, "members": 8}
"""Largest accepted value of each integer size (a typo such as window = 100000 would otherwise
allocate gigabytes before any error)."""


@dataclass(frozen=True)
class ModelConfig:
    """Network architecture. Defaults are the AI-IO reference configuration (70 102 parameters).

    The AirIO-style baseline is ``kind="airio"`` (IMU + attitude encoding, body velocity, no
    rotor speed, CNN + GRU); the IMO-style one ``kind="imo"`` (gyroscope and collective thrust
    rotated into the world frame, TCN, displacement over a 0.5 s window)."""

    kind: ModelKind = ModelKind.aiio
    """aiio, airio or imo."""
    backbone: Backbone = Backbone.transformer
    """transformer, tcn or gru (AI-IO ablation: tcn)."""
    embedding: Embedding = Embedding.cnn
    """cnn (one Conv1d per modality) or linear (per-sample linear token embedding)."""
    rotor_input: RotorInput = RotorInput.per_motor
    """per-motor (ωᵢ² each), collective (mean ω² only, for Blackbird-style logs) or none."""
    n_motors: int = 4
    window: int = 100
    """Input window, samples."""
    rate: float = 100.0
    """Sample rate of the window, Hz."""
    imu_resampling: ImuResampling = ImuResampling.sample
    """How a faster IMU reaches the window's grid: sample (interpolated at each point: vibration
    aliases into the band) or mean (over each grid interval: a box filter against aliasing;
    aeroio.log.resample.ImuResampling). Checkpoints without it are sample."""
    rotor_delay: float = 0.0
    """s: how much later the log stamps rotor telemetry than the IMU it goes with (the ESC's or
    flight controller's filtering and telemetry latency: Indiflight's logged ``omega`` lags its
    accelerometer by 48 ms). Each rotor sample is taken this much earlier, offline and in
    streaming (where a grid point then waits this much longer for its rotor value). 0: as
    stamped; at most MAX_ROTOR_DELAY."""
    branch_channels: int = 16
    """Channels of each modality branch; d_model = sum over branches."""
    kernel: int = 5
    """Conv1d kernel (no padding: 100 samples → 96 tokens)."""
    n_layers: int = 2
    n_heads: int = 8
    ff: int = 256
    """Transformer feed-forward width."""
    dropout: float = 0.2
    """Dropout on the residual and feed-forward paths (the reference's 0.2)."""
    attn_dropout: float = 0.0
    """Dropout on attention weights (reference: 0.2; off by default, see layers.EncoderLayer)."""
    dense: bool = False
    """Offline mode: predict at every token instead of the last one."""
    logsig_min: float = -4.6
    """Floor of the predicted log σ (σ ≥ 0.01 m/s)."""
    physics: Physics = Physics.none
    """none, or drag-residual: the network predicts the residual on a fitted linear rotor-drag
    velocity for body x, y (models.physics), which extrapolates beyond the training speeds."""
    drag_samples: int = 10
    """Samples at the window's end averaged by the drag prior."""
    members: int = 1
    """Networks in a deep ensemble of this configuration (models.ensemble; 1: one network)."""

    def __post_init__(self) -> None:
        for name, kind in _CHOICES.items():  # parsed once: plain strings become the enums
            object.__setattr__(self, name, parse_choice(kind, getattr(self, name),
                                                        f"model {name}"))
        for name, top in LIMITS.items():
            x = getattr(self, name)
            if not isinstance(x, int) or isinstance(x, bool) or not 1 <= x <= top:
                raise AeroioError(f"model {name} must be an integer in 1..{top}, got {x!r}")
        for name in ("rate", "dropout", "attn_dropout", "logsig_min"):
            x = getattr(self, name)
            if not isinstance(x, int | float) or isinstance(x, bool) or x != x or abs(x) == float(
                    "inf"):
                raise AeroioError(f"model {name} must be a finite number, got {x!r}")
        d = self.rotor_delay
        if not isinstance(d, int | float) or isinstance(d, bool) or not 0 <= d <= MAX_ROTOR_DELAY:
            raise AeroioError("model rotor_delay must be a number of seconds in "
                              f"0..{MAX_ROTOR_DELAY}, got {d!r}")
        if d and not self.uses_rotors:
            raise AeroioError("model rotor_delay needs a model with rotor input")
        if self.rate <= 0 or not (0 <= self.dropout < 1) or not (0 <= self.attn_dropout < 1):
            raise AeroioError("model rate must be > 0 and dropouts in [0, 1)")
        if self.window <= self.kernel:
            raise AeroioError(f"model window ({self.window}) must be longer than the kernel "
                              f"({self.kernel})")
        if self.branch_channels * 3 % self.n_heads:
            raise AeroioError(f"model width 3·branch_channels = {3 * self.branch_channels} must "
                              f"be divisible by n_heads = {self.n_heads}")
        if self.physics != "none" and (self.kind != "aiio" or self.rotor_input == "none"
                                       or self.dense):
            raise AeroioError("model physics 'drag-residual' needs an online AI-IO model with "
                              "rotor input")
        if not 1 <= self.drag_samples <= self.window:
            raise AeroioError(f"model drag_samples must be in 1..{self.window}, got "
                              f"{self.drag_samples}")

    @property
    def target(self) -> Target:
        """What the network predicts: body velocity ``v_b`` or world displacement ``dp_w``."""
        return Target.dp_w if self.kind == ModelKind.imo else Target.v_b

    @property
    def uses_attitude(self) -> bool:
        return self.kind in ("airio", "imo")

    @property
    def uses_rotors(self) -> bool:
        return self.kind == "imo" or (self.kind == "aiio" and self.rotor_input != "none")

    @property
    def per_motor(self) -> bool:
        """Whether the network has one rotor input per motor (so only fits ``n_motors``); a
        collective input (the mean of the squares) fits any motor count."""
        return self.kind == "aiio" and self.rotor_input == "per-motor"


PRESET_MODELS = {
    "aiio": ModelConfig(),
    "aiio-collective": ModelConfig(rotor_input=RotorInput.collective),
    "aiio-norotor": ModelConfig(rotor_input=RotorInput.none),
    "aiio-tcn": ModelConfig(backbone=Backbone.tcn),
    "aiio-nocnn": ModelConfig(embedding=Embedding.linear),
    "aiio-offline": ModelConfig(dense=True),
    "aiio-drag": ModelConfig(physics=Physics.drag_residual),
    "airio": ModelConfig(kind=ModelKind.airio, backbone=Backbone.gru, rotor_input=RotorInput.none),
    "imo": ModelConfig(kind=ModelKind.imo, backbone=Backbone.tcn,
                       rotor_input=RotorInput.collective, window=51),
}
"""Named configurations: the AI-IO default, its paper ablations and the two baselines."""


def rotor_kind_mismatch(trained_command: bool, command: bool, source: str) -> str:
    """In words: a network trained on motor commands (``trained_command``) or on rotor speeds is
    given the other kind by ``source`` ("the log", "the stream")."""
    what = ("motor commands", "rotor speeds")
    return (f"this model takes {what[not trained_command]} and {source} has "
            f"{what[not command]} (`aeroio inspect` recommends one that fits)")
