"""Safe opening of third-party HDF5 files: clear errors for missing, truncated or foreign files."""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path

import h5py
import numpy as np

from aeroio.errors import LogError


@contextmanager
def open_hdf5(path: str | Path, keys: Sequence[str]) -> Iterator[dict[str, np.ndarray]]:
    """Yield ``{key: array}`` for the required ``keys`` of an HDF5 file; raise :class:`LogError`
    naming the file and the field when the file is missing, unreadable, or lacks a key."""
    file = str(path)
    if not Path(path).exists():
        raise LogError("file not found", file=file)
    try:
        f = h5py.File(path, "r")
    except OSError as e:
        raise LogError(f"not a readable HDF5 file (truncated or wrong format): {e}",
                       file=file) from None
    try:
        out = {}
        for k in keys:
            if k not in f:
                raise LogError("missing field", file=file, stream=k)
            try:
                out[k] = np.asarray(f[k][()])
            except (OSError, TypeError) as e:
                raise LogError(f"unreadable field (truncated file?): {e}", file=file,
                               stream=k) from None
        yield out
    finally:
        f.close()
