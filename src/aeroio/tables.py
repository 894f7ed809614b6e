"""Result tables written as CSV that read back to exactly what was computed: time at full
float64 resolution for Unix-epoch stamps (``%.9f``: ns), every other column round-trip exact
(``%.17g``)."""

from __future__ import annotations

from pathlib import Path

import numpy as np


def write_csv(path: str | Path, cols: np.ndarray, header: str) -> Path:
    """Write (N, k) ``cols`` whose first column is time (s) with a one-line ``header``."""
    cols = np.asarray(cols, dtype=np.float64)
    fmt = ["%.9f"] + ["%.17g"] * (cols.shape[1] - 1)
    np.savetxt(path, cols, delimiter=",", fmt=fmt, header=header, comments="")
    return Path(path)
