"""DIDO (Zhang et al., RA-L 2022) ``<seq>/data.hdf5``.

Publisher conventions → aeroio: ``gt_q`` is **w,x,y,z** (reordered to x,y,z,w); ``meas_rpm`` is
RPM / 1e4 (×1e4 × 2π/60 → rad/s), sampled at ~100 Hz and held at the IMU rate, sometimes with a
leading timestamp column (the last four columns are the motors). Rotor packets are recovered as the
IMU samples at which a motor value changes, and every row where motors idle before take-off,
after landing or stand still (a constant signal, not a telemetry gap). ``acc``/``gyr`` are
already body FLU specific force and rate; ``gt_p``/``gt_v`` are world z-up.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from aeroio.geometry import RPM_TO_RAD_S, wxyz_to_xyzw
from aeroio.log.clean import GapPolicy
from aeroio.log.types import FlightLog, Platform
from aeroio.readers.base import build_log, column_block
from aeroio.readers.hdf5 import open_hdf5

PLATFORM = Platform(name="DIDO quadrotor", mass=None, n_motors=4)
KEYS = ("ts", "acc", "gyr", "gt_p", "gt_q", "gt_v", "meas_rpm")


HELD_MIN = 0.1
"""s: an unchanged stretch shorter than this is one packet's hold interval (telemetry ≥ 10 Hz)."""


def rotor_packets(rpm: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Indices of the rows of a held (N, 4) signal where a new packet arrived (row 0 included).

    Stretches of one unchanged value longer than :data:`HELD_MIN` that are a constant signal
    rather than missing telemetry — motors idling before take-off (the stretch starts the log),
    after landing (it ends the log), or stopped (all zero) — keep every row (``t`` (N,) s): the
    value is known at each. An unchanged value in flight is a telemetry dropout (bridged or
    refused by the gap policy)."""
    changed = np.any(np.diff(rpm, axis=0) != 0, axis=1)
    idx = np.concatenate([[0], np.flatnonzero(changed) + 1])
    last = rpm.shape[0] - 1
    ends = np.append(idx[1:], last)
    extra = [np.arange(a, b + 1) for a, b in zip(idx, ends, strict=True)
             if t[b] - t[a] > HELD_MIN and (a == 0 or b == last or not np.any(rpm[a]))]
    if extra:
        idx = np.unique(np.concatenate([idx, *extra, [rpm.shape[0] - 1]]))
    return idx


def read_dido(path: str | Path, policy: GapPolicy | None = None) -> FlightLog:
    """Read a DIDO ``data.hdf5`` (or the folder holding it)."""
    path = Path(path)
    if path.is_dir():
        path = path / "data.hdf5"
    file = str(path)
    with open_hdf5(path, KEYS) as data:
        t = data["ts"]
        n = t.shape[0]
        acc = column_block(data["acc"], 3, file=file, stream="acc", n=n)
        gyr = column_block(data["gyr"], 3, file=file, stream="gyr", n=n)
        rpm = column_block(data["meas_rpm"], 4, file=file, stream="meas_rpm", n=n, last=True)
        p = column_block(data["gt_p"], 3, file=file, stream="gt_p", n=n)
        q_wxyz = column_block(data["gt_q"], 4, file=file, stream="gt_q", n=n)
        v = column_block(data["gt_v"], 3, file=file, stream="gt_v", n=n)
    finite = np.all(np.isfinite(rpm)) and np.all(np.isfinite(t))
    idx = rotor_packets(rpm, np.asarray(t, float)) if finite else np.arange(n)
    conversions = [
        "gt_q reordered from w,x,y,z to x,y,z,w",
        "meas_rpm (RPM/1e4) ×1e4 ×2π/60 → rad/s; last four columns taken",
        f"rotor packets recovered from the held signal: {idx.size} of {n} IMU rows",
    ]
    return build_log(
        file=file, name=path.parent.name, source="dido",
        imu=(t, acc, gyr), rotors=(t[idx], rpm[idx] * 1e4 * RPM_TO_RAD_S),
        gt=(t, p, wxyz_to_xyzw(q_wxyz), v), platform=PLATFORM, conversions=conversions,
        policy=policy,
    )
