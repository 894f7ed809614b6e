"""Standard repairs and gap checks that readers apply before building a :class:`FlightLog`.

Repairs are never silent: each returns a sentence that the reader stores in ``FlightLog.repairs``
and that ``aeroio inspect`` prints. Anything that is not a standard repair is a :class:`LogError`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from aeroio.errors import LogError


@dataclass(frozen=True)
class GapPolicy:
    """Longest allowed gap between consecutive samples of each stream, s.

    Rotor-telemetry gaps up to ``rotors`` are bridged by linear interpolation (bidirectional DShot
    drops packets; the repair is recorded); longer ones, and IMU or ground-truth gaps above their
    limit, are errors."""

    imu: float = 0.05
    """Longest IMU gap, s."""
    rotors: float = 0.25
    """Longest rotor-telemetry gap that is bridged by interpolation, s."""
    gt: float = 0.2
    """Longest ground-truth gap, s."""

    def limit(self, stream: str) -> float:
        return float(getattr(self, stream))


def drop_duplicate_times(
    stream: str, t: np.ndarray, fields: dict[str, np.ndarray]
) -> tuple[np.ndarray, dict[str, np.ndarray], list[str]]:
    """Drop samples whose timestamp equals the previous one (the first is kept).

    Returns the kept ``t`` (N',), fields (N', k) and the repair sentences (empty when none)."""
    t = np.asarray(t, dtype=np.float64)
    if t.size < 2:
        return t, fields, []
    dup = np.concatenate([[False], np.diff(t) == 0])
    if not dup.any():
        return t, fields, []
    keep = ~dup
    differ = sum(
        int(np.any(np.asarray(x)[dup] != np.asarray(x)[np.flatnonzero(dup) - 1])) for x in
        fields.values()
    )
    note = f"{stream}: dropped {int(dup.sum())} samples with duplicated timestamps (kept the first)"
    if differ:
        note += "; their values differed from the kept samples"
    return t[keep], {k: np.asarray(v)[keep] for k, v in fields.items()}, [note]


def check_gaps(stream: str, t: np.ndarray, file: str, policy: GapPolicy) -> list[str]:
    """Raise :class:`LogError` on a gap above the policy's limit for ``stream``; return repair
    sentences for rotor gaps that interpolation will bridge (more than 3 nominal periods)."""
    if t.size < 3:
        return []
    dt = np.diff(t)
    limit = policy.limit(stream)
    big = np.flatnonzero(dt > limit)
    if big.size:
        i = int(big[0])
        raise LogError(f"gap of {dt[i] * 1e3:.1f} ms at t = {t[i]:.3f} s exceeds the "
                       f"{limit * 1e3:.0f} ms limit", file=file, stream=f"{stream}.t", index=i + 1)
    nominal = float(np.median(dt))
    if stream == "rotors":
        bridged = np.flatnonzero(dt > 3 * nominal)
        what = "telemetry gaps"
    elif stream == "imu":
        bridged = np.flatnonzero(dt > max(3 * nominal, GapPolicy.imu))
        what = "logger dropouts"
    else:
        return []
    if not bridged.size:
        return []
    return [f"{stream}: {bridged.size} {what} (longest {dt[bridged].max() * 1e3:.0f} ms) "
            "bridged by linear interpolation"]


def prepare(
    stream: str, t: np.ndarray, fields: dict[str, np.ndarray], file: str, policy: GapPolicy
) -> tuple[np.ndarray, dict[str, np.ndarray], list[str]]:
    """Duplicate-dropping plus gap check for one stream, as every reader does it."""
    t, fields, notes = drop_duplicate_times(stream, t, fields)
    if t.size >= 2 and np.all(np.isfinite(t)) and np.all(np.diff(t) > 0):
        notes += check_gaps(stream, t, file, policy)
    return t, fields, notes
