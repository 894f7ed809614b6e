"""Crazyflie 2.1 Brushless logs of the nanodrone system-identification benchmark (parquet, one row
per 10 ms; idsia-robotics/nanodrone-sysid-benchmark), recognised by their columns.

Publisher conventions → aeroio: ``t`` s; body frame x forward, y left, z up (FLU) and world z
up, as aeroio's.

* IMU: ``wx wy wz`` rad/s, the body rate through the onboard estimator. ``ax ay az`` are **not**
  an accelerometer: they are the estimator's acceleration in the world frame with gravity added
  (+9.8 on z at hover whatever the tilt), so the body specific force is Rᵀ·(ax, ay, az) with the
  onboard attitude ``qx qy qz qw`` (normalised: the logged quaternion is up to 1.4 % off unit).
* Rotor speeds: ``m1..m4_erpm`` electrical RPM with 6 pole pairs → rad/s = eRPM · 2π / (6 · 60).
  Telemetry spikes (the benchmark's logs hold values of 1.9 M and 6.0 M eRPM) are samples above
  :data:`SPIKE_FACTOR` times the log's 99th percentile; they are replaced by interpolation and
  the repair is recorded.
* Format ``crazyflie-cmd``: the motor commands ``m1..m4_thrust`` (fractions of full, 0..1) as
  the rotor input instead (``Rotors.command``), to train and compare a command network on a
  real vehicle that logs both.
* Reference: motion-capture position ``x/y/z_mocap`` m with glitches (isolated jumps of up to
  1 m) dropped; velocity from a smoothing spline through it; attitude from the onboard estimate
  (the mocap quaternion columns are empty), which is fused with the mocap.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from aeroio.errors import LogError
from aeroio.geometry import erpm_to_rad_s, median_rate
from aeroio.log.clean import GapPolicy
from aeroio.log.types import FlightLog, Platform
from aeroio.readers.base import (
    build_log,
    held_mocap,
    mocap_policy,
    parquet_columns,
    unit_quaternions,
    velocity_cutoff,
    velocity_from_positions,
)

COLUMNS = ("t", "ax", "ay", "az", "wx", "wy", "wz", "qx", "qy", "qz", "qw", "x_mocap", "y_mocap",
           "z_mocap", "m1_erpm", "m2_erpm", "m3_erpm", "m4_erpm")
"""The columns read (and those that identify the format)."""
COMMANDS = ("m1_thrust", "m2_thrust", "m3_thrust", "m4_thrust")
"""The motor-command columns (format ``crazyflie-cmd``)."""
POLE_PAIRS = 6
"""The Crazyflie 2.1 Brushless motors' pole pairs."""
SPIKE_FACTOR = 3.0
"""A rotor sample above this many times the log's 99th percentile is a telemetry spike."""


def is_crazyflie(names: list[str]) -> bool:
    """Whether a parquet file's column ``names`` are the benchmark's."""
    return all(c in names for c in COLUMNS)


def _despike(speed: np.ndarray, t: np.ndarray) -> tuple[np.ndarray, list[str]]:
    limit = SPIKE_FACTOR * np.percentile(speed, 99, axis=0)
    bad = speed > limit
    if not bad.any():
        return speed, []
    out = speed.copy()
    for i in range(speed.shape[1]):
        b = bad[:, i]
        if b.any():
            out[b, i] = np.interp(t[b], t[~b], speed[~b, i])
    return out, [f"rotors: {int(bad.sum())} telemetry spikes (up to {speed[bad].max():.3g} "
                 f"eRPM, above {SPIKE_FACTOR:g}× the 99th percentile) replaced by interpolation"]


def read_crazyflie(path: str | Path, policy: GapPolicy | None = None, *,
                   command: bool = False) -> FlightLog:
    """Read one benchmark run (see the module docstring); ``command``: the motor commands are
    the rotor input instead of the eRPM."""
    from scipy.spatial.transform import Rotation

    path = Path(path)
    file = str(path)
    if not path.exists():
        raise LogError("file not found", file=file)
    names = parquet_columns(path)
    cols = COLUMNS + (COMMANDS if command else ())
    missing = [c for c in cols if c not in names]
    if missing:
        raise LogError(f"not a Crazyflie benchmark log: no column {missing[0]!r}", file=file)
    import pandas as pd

    df = pd.read_parquet(path, columns=list(cols))
    x = {c: df[c].to_numpy(dtype=np.float64) for c in cols}
    t = x["t"]
    q = unit_quaternions(np.stack([x[c] for c in ("qx", "qy", "qz", "qw")], 1), file=file,
                         stream="qx..qw")
    norm = np.linalg.norm(q, axis=1)
    q = q / norm[:, None]
    a_world = np.stack([x["ax"], x["ay"], x["az"]], 1)
    bad = np.flatnonzero(~np.all(np.isfinite(a_world), axis=1))
    if bad.size:
        raise LogError("non-finite value", file=file, stream="ax..az", index=int(bad[0]))
    acc = Rotation.from_quat(q).inv().apply(a_world)
    gyr = np.stack([x["wx"], x["wy"], x["wz"]], 1)
    erpm = np.abs(np.stack([x[f"m{i}_erpm"] for i in range(1, 5)], 1))
    bad = np.flatnonzero(~np.all(np.isfinite(erpm), axis=1))
    if bad.size:
        raise LogError("non-finite value", file=file, stream="m1..m4_erpm", index=int(bad[0]))
    erpm, notes = _despike(erpm, t)
    p = np.stack([x["x_mocap"], x["y_mocap"], x["z_mocap"]], 1)
    ok = np.flatnonzero(np.all(np.isfinite(p), axis=1))
    idx, glitch_notes = held_mocap(t[ok], p[ok], p[ok])  # the mocap is held between updates
    t_gt, p_gt, q_gt = t[ok][idx], p[ok][idx], q[ok][idx]
    v_gt = velocity_from_positions(t_gt, p_gt)
    conversions = [
        "t s; body FLU and world z up as logged",
        "IMU: wx..wz (estimator body rate, rad/s); specific force = Rᵀ·(ax, ay, az) with the "
        f"onboard attitude (ax..az are world-frame acceleration with gravity; quaternion "
        f"normalised, up to {np.abs(norm - 1).max() * 100:.1f} % off unit)",
        f"rotor speeds: m1..m4_erpm × 2π / ({POLE_PAIRS} · 60) → rad/s",
        f"reference: motion-capture position at its {t_gt.size} updates (median "
        f"{median_rate(t_gt):.0f} Hz), velocity from a {velocity_cutoff(t_gt):.1f} Hz "
        "smoothing spline through it, attitude from the onboard estimate (mocap-fused; the log "
        "has no mocap attitude)",
    ]
    rotors = (t, erpm_to_rad_s(erpm, 2 * POLE_PAIRS))
    if command:
        u = np.stack([x[c] for c in COMMANDS], 1)
        bad = np.flatnonzero(~np.all(np.isfinite(u), axis=1))
        if bad.size:
            raise LogError("non-finite value", file=file, stream="m1..m4_thrust",
                           index=int(bad[0]))
        rotors, notes = (t, u), []
        conversions[2] = "motor commands: m1..m4_thrust (fractions of full, as logged)"
    policy, said_gap = mocap_policy(policy)
    log = build_log(file=file, name=path.stem, source="crazyflie", imu=(t, acc, gyr),
                    rotors=rotors, command=command, gt=(t_gt, p_gt, q_gt, v_gt),
                    platform=Platform(name="Crazyflie 2.1 Brushless", n_motors=4),
                    conversions=conversions + said_gap, policy=policy)
    return log.replace(repairs=(*log.repairs, *notes, *glitch_notes))


def read_crazyflie_commands(path: str | Path, policy: GapPolicy | None = None) -> FlightLog:
    """:func:`read_crazyflie` with the motor commands as the rotor input (format
    ``crazyflie-cmd``)."""
    return read_crazyflie(path, policy, command=True)
