"""Network input windows over a set of sequences.

Windows are never materialised: the set stores the concatenated per-sequence arrays once and an
index of window end positions; :meth:`WindowSet.batch` gathers a batch with one fancy-indexing
operation. Memory is linear in the data, not in the number of windows.

Online mode (the paper's default for every comparison): stride 1, target = body velocity at the
window's last sample. Offline mode: windows move by their whole length, targets are dense (every
sample of the window).
"""

from __future__ import annotations

from collections.abc import Sequence as Seq
from dataclasses import dataclass
from enum import StrEnum

import numpy as np

from aeroio.choices import parse_choice
from aeroio.data.sequence import Sequence
from aeroio.errors import AeroioError

FIELDS = ("acc", "gyr", "rotor", "q", "v_b", "v_w", "p")


class WindowMode(StrEnum):
    online = "online"
    """Stride 1, the target at the last sample."""
    offline = "offline"
    """Windows move by their whole length, dense targets."""


@dataclass(frozen=True)
class WindowConfig:
    """How windows are cut."""

    rate: float = 100.0
    """Uniform grid rate, Hz."""
    length: int = 100
    """Window length, samples (1 s at 100 Hz)."""
    mode: WindowMode = WindowMode.online
    """online (stride 1, target at the last sample) or offline (stride = length, dense)."""
    stride: int | None = None
    """Override the stride (samples); default 1 online, length offline."""

    def __post_init__(self) -> None:
        object.__setattr__(self, "mode", parse_choice(WindowMode, self.mode, "window mode"))

    @property
    def step(self) -> int:
        if self.stride is not None:
            return self.stride
        return 1 if self.mode == "online" else self.length


class WindowSet:
    """Windows over ``sequences`` (see module docstring)."""

    def __init__(self, sequences: Seq[Sequence], cfg: WindowConfig) -> None:
        self.cfg = cfg
        self.sequences = list(sequences)
        usable = [s for s in self.sequences if len(s) >= cfg.length]
        if not usable:
            raise AeroioError(f"no sequence is at least {cfg.length} samples long")
        n_motors = {s.rotor.shape[1] for s in usable}
        if len(n_motors) != 1:
            raise AeroioError(f"sequences disagree on the number of motors: {sorted(n_motors)}")
        self.arrays = {f: np.ascontiguousarray(np.concatenate([getattr(s, f) for s in usable]),
                                               dtype=np.float32) for f in FIELDS}
        if any(s.target_var is not None for s in usable):
            # the reference's own variance (body frame), for the NLL
            self.arrays["ref_var"] = np.ascontiguousarray(np.concatenate([
                np.zeros((len(s), 3)) if s.target_var is None else s.target_var
                for s in usable]), dtype=np.float32)
        ends, seq_id, offset = [], [], 0
        for i, s in enumerate(usable):
            e = np.arange(cfg.length - 1, len(s), cfg.step)
            if s.target_ok is not None:  # targets far from every reference sample are dropped
                ok = s.target_ok
                e = e[ok[e] if cfg.mode == "online" else
                      np.array([ok[j - cfg.length + 1:j + 1].all() for j in e], dtype=bool)]
            e = e + offset
            ends.append(e)
            seq_id.append(np.full(e.size, i))
            offset += len(s)
        self.ends = np.concatenate(ends)
        if not self.ends.size:
            raise AeroioError("no window has a usable velocity reference")
        self.seq_id = np.concatenate(seq_id)
        self.usable = usable
        self.collective = any(s.collective for s in usable)
        self.has_rotors = all(s.has_rotors for s in usable)
        kinds = {s.command for s in usable if s.has_rotors}
        if len(kinds) > 1:
            raise AeroioError("some sequences have rotor speeds and others motor commands: a "
                              "network takes one rotor input (train them apart)")
        self.command = kinds == {True}
        """The rotor input is motor commands (fractions of full), not speeds."""

    def __len__(self) -> int:
        return int(self.ends.size)

    @property
    def n_motors(self) -> int:
        return int(self.arrays["rotor"].shape[1])

    def batch(self, idx: np.ndarray) -> dict[str, np.ndarray]:
        """Windows ``idx`` as arrays (B, L, k) per field, float32."""
        L = self.cfg.length
        rows = self.ends[np.asarray(idx)][:, None] - (L - 1) + np.arange(L)
        return {f: a[rows] for f, a in self.arrays.items()}

    def rotor_stats(self) -> tuple[np.ndarray, np.ndarray]:
        """Mean and std (n,) of the squared rotor speed over the samples these windows cover —
        the frozen normalisation of the network's rotor input."""
        w2 = self.arrays["rotor"].astype(np.float64) ** 2
        std = w2.std(axis=0)
        return w2.mean(axis=0), np.where(std > 0, std, 1.0)
