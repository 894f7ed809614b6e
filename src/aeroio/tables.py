"""Result tables written as text that reads back to exactly what was computed: every value,
times included (Unix-epoch stamps too), as the shortest decimal that parses to the same float64
(pyarrow's writer, about three times numpy's ``savetxt`` at ``%.17g``)."""

from __future__ import annotations

from pathlib import Path

import numpy as np


def write_csv(path: str | Path, cols: np.ndarray, header: str, delimiter: str = ",") -> Path:
    """Write (N, k) ``cols`` under the one-line ``header`` (written as given), values separated
    by ``delimiter``; NaN and ±inf as ``nan``, ``inf``, ``-inf``."""
    import pyarrow as pa
    import pyarrow.csv as pc

    cols = np.asarray(cols, dtype=np.float64)
    if cols.ndim != 2:
        raise ValueError(f"{path}: a table is (N, k), not {cols.shape}")
    # from the columns' buffers: pa.array would import pandas (0.4 s) to rule it out
    columns = [np.ascontiguousarray(cols[:, j]) for j in range(cols.shape[1])]
    table = pa.Table.from_arrays(
        [pa.Array.from_buffers(pa.float64(), c.size, [None, pa.py_buffer(c)]) for c in columns],
        names=[str(j) for j in range(len(columns))])
    with open(path, "wb") as f:
        f.write(header.encode() + b"\n")
        if cols.shape[0]:
            pc.write_csv(table, f, pc.WriteOptions(include_header=False, delimiter=delimiter,
                                                   quoting_style="none"))
    return Path(path)


def write_tum(path: str | Path, t: np.ndarray, p: np.ndarray, q: np.ndarray) -> Path:
    """A TUM trajectory: times ``t`` (N,) s, positions ``p`` (N, 3) m and quaternions ``q``
    (N, 4) x,y,z,w, one ``t x y z qx qy qz qw`` row each under a ``#`` header (what evo reads)."""
    return write_csv(path, np.column_stack([t, p, q]), "# t x y z qx qy qz qw", " ")
