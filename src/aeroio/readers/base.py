"""What every reader shares: turning arrays in aeroio's conventions into a checked FlightLog."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from aeroio.errors import LogError
from aeroio.geometry import FRD_TO_FLU, NED_TO_ENU, wxyz_to_xyzw
from aeroio.log.clean import GapPolicy, prepare
from aeroio.log.types import FlightLog, GroundTruth, Imu, Platform, Rotors


def ned_to_enu(x: np.ndarray) -> np.ndarray:
    """(N, 3) vectors in NED → ENU."""
    return np.asarray(x, dtype=np.float64) @ NED_TO_ENU.T


def frd_to_flu(x: np.ndarray) -> np.ndarray:
    """(N, 3) body vectors in FRD → FLU."""
    return np.asarray(x, dtype=np.float64) @ FRD_TO_FLU.T


def ned_frd_to_enu_flu(R_ned_frd: np.ndarray) -> np.ndarray:
    """(N, 3, 3) attitudes FRD body → NED world (PX4, ArduPilot) → (N, 4) x,y,z,w quaternions
    FLU body → ENU world: R_ENU←FLU = NED_TO_ENU · R_NED←FRD · FRD_TO_FLUᵀ."""
    from scipy.spatial.transform import Rotation

    return Rotation.from_matrix(NED_TO_ENU @ R_ned_frd @ FRD_TO_FLU.T).as_quat()


def ned_frd_quat_to_enu_flu(q_wxyz: np.ndarray) -> np.ndarray:
    """:func:`ned_frd_to_enu_flu` of (N, 4) w,x,y,z quaternions (PX4's order)."""
    from scipy.spatial.transform import Rotation

    return ned_frd_to_enu_flu(Rotation.from_quat(wxyz_to_xyzw(q_wxyz)).as_matrix())


def build_log(
    *,
    file: str,
    name: str,
    source: str,
    imu: tuple[np.ndarray, np.ndarray, np.ndarray],
    rotors: tuple[np.ndarray, np.ndarray] | None = None,
    collective: bool = False,
    gt: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray] | None = None,
    platform: Platform | None = None,
    conversions: Sequence[str] = (),
    policy: GapPolicy | None = None,
    **extra: Any,
) -> FlightLog:
    """Apply the standard repairs and gap checks to each stream, then construct and validate the
    log. Arrays must already be in aeroio's units and frames:

    imu: (t (N,) s, acc (N,3) m/s² body FLU, gyr (N,3) rad/s body FLU);
    rotors: (t (M,) s, speed (M,n) rad/s); gt: (t (K,) s, p (K,3) m world, q (K,4) xyzw, v (K,3)
    m/s world)."""
    policy = policy or GapPolicy()
    repairs: list[str] = []

    def stream(label: str, t: np.ndarray, **fields: np.ndarray) -> dict[str, np.ndarray]:
        t2, f2, notes = prepare(label, np.asarray(t, dtype=np.float64),
                                {k: np.asarray(v, dtype=np.float64) for k, v in fields.items()},
                                file, policy)
        repairs.extend(notes)
        return {"t": t2, **f2}

    imu_s = Imu(**stream("imu", imu[0], acc=imu[1], gyr=imu[2]))
    rot_s = None
    if rotors is not None:
        rot_s = Rotors(**stream("rotors", rotors[0], speed=rotors[1]), collective=collective)
    gt_s = None
    if gt is not None:
        gt_s = GroundTruth(**stream("gt", gt[0], p=gt[1], q=gt[2], v=gt[3]))
    return FlightLog(name=name, imu=imu_s, rotors=rot_s, gt=gt_s, source=source, origin=file,
                     platform=platform or Platform(), conversions=tuple(conversions),
                     repairs=tuple(repairs), **extra)


SLOW_PERIODS = 2.5
"""Flight-controller logs record some streams slowly (ESC telemetry at a few Hz, GPS): gaps up to
this many nominal periods of such a stream are bridged."""


def slow_stream_policy(policy: GapPolicy, stream: str, t: np.ndarray) -> GapPolicy:
    """``policy`` with ``stream``'s gap limit raised to :data:`SLOW_PERIODS` of its median
    period ``t`` (s) when that is longer (the log records it slowly, not with holes)."""
    import dataclasses

    limit = SLOW_PERIODS * float(np.median(np.diff(t)))
    if limit > policy.limit(stream):
        return dataclasses.replace(policy, **{stream: limit})
    return policy


def require(cond: bool, problem: str, *, file: str, stream: str | None = None) -> None:
    """Raise a :class:`LogError` with ``problem`` unless ``cond``."""
    if not cond:
        raise LogError(problem, file=file, stream=stream)


def unit_quaternions(q: np.ndarray, *, file: str, stream: str) -> np.ndarray:
    """``q`` (N, 4) checked before any rotation is built from it: every row finite and of
    non-zero norm (a zero or NaN row is a LogError naming its index, not scipy's exception)."""
    q = np.asarray(q, dtype=np.float64)
    bad = np.flatnonzero(~np.all(np.isfinite(q), axis=1))
    if bad.size:
        raise LogError("non-finite quaternion", file=file, stream=stream, index=int(bad[0]))
    norm = np.linalg.norm(q, axis=1)
    bad = np.flatnonzero(norm < 0.5)
    if bad.size:
        raise LogError(f"quaternion of norm {norm[bad[0]]:.3g} is not a rotation", file=file,
                       stream=stream, index=int(bad[0]))
    return q


def column_block(x: np.ndarray, width: int, *, file: str, stream: str, n: int | None = None,
                 last: bool = False) -> np.ndarray:
    """Check that ``x`` is (n, ≥width) and return its first (or ``last``) ``width`` columns."""
    x = np.asarray(x)
    ok = x.ndim == 2 and x.shape[1] >= width and (n is None or x.shape[0] == n)
    require(ok, f"wrong shape {x.shape}, expected ({n if n is not None else 'N'}, {width})",
            file=file, stream=stream)
    return x[:, -width:] if last else x[:, :width]


def read_csv_frame(path: Path, skiprows: int = 0):
    """A CSV file as a DataFrame with stripped column names (the header after ``skiprows``
    lines); one :class:`LogError` line for a missing or malformed file."""
    import pandas as pd

    file = str(path)
    if not Path(path).exists():
        raise LogError("file not found", file=file)
    try:
        df = pd.read_csv(path, skipinitialspace=True, skiprows=skiprows)
    except (pd.errors.ParserError, pd.errors.EmptyDataError, UnicodeDecodeError) as e:
        raise LogError(f"malformed CSV: {e}", file=file) from None
    df.columns = [str(c).strip() for c in df.columns]
    return df
