"""Train/val/test splits by sequence lists or by time fractions within each sequence."""

from __future__ import annotations

from collections.abc import Sequence as Seq

from aeroio.data.sequence import Sequence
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
