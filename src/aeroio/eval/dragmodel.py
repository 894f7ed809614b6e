"""The model-based reference of the DIDO study: a linear rotor-drag model per horizontal axis
with two coefficients (paper eq. 2 reduced to its induced-drag term plus the accelerometer
offset), ã_x = −c_x ω_m² v_x + b_x (likewise y), fitted by least squares on training sequences
and inverted to estimate horizontal body velocity v_x = −(ã_x − b_x) / (c_x ω_m²) on held-out
ones. The accelerometer is low-passed (2nd-order Butterworth, zero-phase) before both."""

from __future__ import annotations

from collections.abc import Sequence as Seq
from dataclasses import dataclass

import numpy as np
from scipy.signal import butter, sosfiltfilt

from aeroio.data.sequence import Sequence


def _inputs(seq: Sequence, cutoff: float) -> tuple[np.ndarray, np.ndarray]:
    sos = butter(2, cutoff, fs=seq.rate, output="sos")
    acc = sosfiltfilt(sos, seq.acc[:, :2], axis=0)
    return acc, np.mean(seq.rotor**2, axis=1)


@dataclass(frozen=True)
class LinearDragModel:
    """c (2,) in m/s² per ((rad/s)²·m/s); b (2,) m/s²."""

    c: np.ndarray
    b: np.ndarray
    cutoff: float = 2.0

    @staticmethod
    def fit(seqs: Seq[Sequence], cutoff: float = 2.0) -> LinearDragModel:
        c, b = np.zeros(2), np.zeros(2)
        parts = [_inputs(s, cutoff) + (s.v_b[:, :2],) for s in seqs]
        for j in range(2):
            A = np.concatenate([np.column_stack([-w2 * v[:, j], np.ones_like(w2)])
                                for _, w2, v in parts])
            y = np.concatenate([acc[:, j] for acc, _, _ in parts])
            c[j], b[j] = np.linalg.lstsq(A, y, rcond=None)[0]
        return LinearDragModel(c, b, cutoff)

    def predict(self, seq: Sequence) -> np.ndarray:
        """(N, 2) m/s horizontal body velocity."""
        acc, w2 = _inputs(seq, self.cutoff)
        return -(acc - self.b) / (self.c * w2[:, None])

    def rmse(self, seqs: Seq[Sequence], skip: int = 99) -> float:
        """Horizontal body-velocity RMSE (m/s, both axes) over held-out sequences, skipping the
        first ``skip`` samples of each (the network's first full window ends there)."""
        err = np.concatenate([(self.predict(s) - s.v_b[:, :2])[skip:] for s in seqs])
        return float(np.sqrt(np.mean(np.sum(err**2, axis=1))))


def network_horizontal_rmse(predictor, seqs: Seq[Sequence]) -> float:
    """The same figure for a network: horizontal body-velocity RMSE (m/s) at every window end of
    ``seqs`` (sequences shorter than one window are skipped)."""
    from aeroio.models.inference import velocity_rmse

    return velocity_rmse(predictor, seqs, axes=(0, 1))
