"""Standard repairs and gap checks that readers apply before building a :class:`FlightLog`.

Repairs are never silent: each returns a sentence that the reader stores in ``FlightLog.repairs``
and that ``aeroio inspect`` prints. Anything that is not a standard repair is a :class:`LogError`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from aeroio.errors import LogError
from aeroio.geometry import true_runs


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


DROPOUT_FLYING = 300.0
"""rad/s: the median rotor speed above which the vehicle's motors are turning (a motor that reads
nearly nothing then is a telemetry dropout, not a stop)."""
DROPOUT_FRACTION = 0.1
"""A motor reading below this fraction of the median of its row while the rotors turn has
dropped out."""


def drop_rotor_dropouts(t: np.ndarray, speed: np.ndarray, policy: GapPolicy
                        ) -> tuple[np.ndarray, list[str]]:
    """Keep-mask (M,) of rotor packets ``speed`` (M, n) rad/s at ``t`` (M,) s without telemetry
    dropouts: a run of packets in which one motor reads under :data:`DROPOUT_FRACTION` of the
    row's median while that median is above :data:`DROPOUT_FLYING`, and that motor turns (at
    least half the median) in the packets just before and after (bidirectional DShot reports 0
    for a packet it lost; a motor that spins up late or stops early is no dropout). Runs up to
    ``policy.rotors`` s are left out, so that the gap they leave is bridged by interpolation like
    any telemetry gap; longer ones are kept (a motor that stopped in flight), and both are
    said."""
    keep = np.ones(t.size, bool)
    if speed.ndim != 2 or speed.shape[1] < 2 or t.size < 3:
        return keep, []
    med = np.median(speed, axis=1)
    low = (med > DROPOUT_FLYING)[:, None] & (speed < DROPOUT_FRACTION * med[:, None])
    if not low.any():
        return keep, []
    turning = speed >= 0.5 * med[:, None]
    lost = np.zeros(t.size, bool)
    for j in np.flatnonzero(low.any(axis=0)):
        for a, b in true_runs(low[:, j]):
            if a > 0 and b < t.size and turning[a - 1, j] and turning[b, j]:
                lost[a:b] = True  # else spinning up, stopping, or at the log's edge
    longest = []
    for a, b in true_runs(lost):  # the packets of every motor's dropouts together
        if b < t.size and t[b] - t[a - 1] <= policy.rotors:  # the gap left once they are out
            keep[a:b] = False
        else:
            longest.append(float(t[b - 1] - t[a]))
    notes = []
    if not keep.all():
        notes.append(f"rotors: {int((~keep).sum())} telemetry dropouts (a motor reading 0 "
                     "between packets in which it turns) left out, the gaps bridged by linear "
                     "interpolation")
    if longest:
        notes.append(f"rotors: a motor read 0 while the others turned for up to "
                     f"{max(longest):.2f} s ({len(longest)} time(s)): kept as a stopped motor")
    return keep, notes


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
