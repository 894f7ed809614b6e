"""Row buffers of the streaming parts (input grid, filter history): preallocated arrays that
keep the recent rows, so that a window or a replay is a slice."""

from __future__ import annotations

import numpy as np


def make_room(bufs: list[np.ndarray], keep_from: int) -> tuple[list[np.ndarray], int]:
    """Room at the end of full, equally long row buffers. When at least a quarter of the rows
    lie before row ``keep_from``, those are dropped: the rest moves to the front and the freed
    tail is reset (NaN for floats, 0 otherwise). Otherwise every buffer doubles (amortised
    growth). Returns the buffers and the number of rows dropped (0 when they grew)."""
    cap = bufs[0].shape[0]
    if keep_from < cap // 4:
        grown = []
        for b in bufs:
            g = np.full((2 * cap, *b.shape[1:]), np.nan if b.dtype.kind == "f" else 0,
                        dtype=b.dtype)
            g[:cap] = b
            grown.append(g)
        return grown, 0
    for b in bufs:
        b[:cap - keep_from] = b[keep_from:].copy()
        b[cap - keep_from:] = np.nan if b.dtype.kind == "f" else 0
    return bufs, keep_from
