"""Train/val/test splits by sequence lists or by time fractions within each sequence."""

from __future__ import annotations

from collections.abc import Sequence as Seq

import numpy as np

from aeroio.data.sequence import Sequence, from_log
from aeroio.errors import AeroioError

SPLITS = ("train", "val", "test")


def split_by_fraction(seqs: Seq[Sequence], fractions: tuple[float, float, float] = (0.7, 0.15,
                                                                                       0.15)
                      ) -> dict[str, list[Sequence]]:
    """Cut every sequence in time into consecutive train/val/test parts (the AI-IO code's 70/15/15
    split within each flight). Windows never cross a cut."""
    if abs(sum(fractions) - 1.0) > 1e-9 or min(fractions) < 0:
        raise AeroioError(f"split fractions must be non-negative and sum to 1, got {fractions}")
    out: dict[str, list[Sequence]] = {k: [] for k in SPLITS}
    for s in seqs:
        n = len(s)
        a = round(fractions[0] * n)
        b = round((fractions[0] + fractions[1]) * n)
        for name, (i, j) in zip(SPLITS, ((0, a), (a, b), (b, n)), strict=True):
            if j - i > 0:
                out[name].append(s.slice(i, j, f"[{name}]"))
    return out


def split_by_names(seqs: Seq[Sequence], assignment: dict[str, str]) -> dict[str, list[Sequence]]:
    """Whole sequences to splits: ``assignment`` maps sequence name → train/val/test."""
    out: dict[str, list[Sequence]] = {k: [] for k in SPLITS}
    for s in seqs:
        split = assignment.get(s.name)
        if split is None:
            raise AeroioError(f"sequence {s.name!r} has no split assigned")
        if split not in out:
            raise AeroioError(f"unknown split {split!r} for {s.name!r} (train, val, test)")
        out[split].append(s)
    return out


def split_in_time(log, fractions: tuple[float, float, float], rate: float,
                  splits: tuple[str, ...] = ("train", "val", "test"),
                  grid: np.ndarray | None = None) -> dict:
    """The time parts of ``log`` (a ``FlightLog``) that
    :func:`~aeroio.data.splits.split_by_fraction` gives each of ``splits`` on its ``rate`` Hz
    grid, named ``name[split]``; parts in which a stream has fewer than two samples (a slow
    reference over a fraction of a second) are left out. ``grid`` (s): cut on these times
    instead (the grid of the same flight before a change of its reference)."""
    t = grid if grid is not None else from_log(log, rate, require_gt=False).t
    edges = [0, round(fractions[0] * t.size), round((fractions[0] + fractions[1]) * t.size),
             t.size]
    out = {}
    for split in splits:
        k = SPLITS.index(split)
        i, j = edges[k], edges[k + 1]
        if j - i > 1 and all(np.count_nonzero((s.t >= t[i]) & (s.t <= t[j - 1])) >= 2
                             for s in log.streams().values()):
            out[split] = log.crop(t[i], t[j - 1]).replace(name=f"{log.name}[{split}]")
    return out
