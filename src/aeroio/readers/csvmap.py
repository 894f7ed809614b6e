"""Generic CSV reader for users' own logs, driven by a small TOML column-mapping file.

Example mapping (every key but ``[time]`` and ``[imu]`` optional)::

    [time]
    column = "timestamp"
    scale = 1e-9              # multiply to get seconds (here: nanoseconds in the file)

    [imu]
    acc = ["ax", "ay", "az"]
    gyr = ["gx", "gy", "gz"]
    acc_unit = "m/s^2"        # or "g", or "counts" with acc_1g = counts per g
    gyr_unit = "rad/s"        # or "deg/s"
    frame = "flu"             # or "frd" (x forward, y right, z down)

    [rotors]
    speed = ["m1", "m2", "m3", "m4"]
    unit = "rpm"              # "rad/s", "rpm", "krpm" or "erpm100" (eRPM/100, needs poles)
    collective = false
    time_offset = 0.0         # s, added to put rotor telemetry on the IMU clock
    # without speeds, motor commands instead (kept as fractions of the ESC range, 0..1):
    # command = ["pwm1", "pwm2", "pwm3", "pwm4"]
    # command_range = [1000, 2000]   # the values of "minimum" and "full" (default [0, 1])

    [gt]
    p = ["px", "py", "pz"]
    q = ["qw", "qx", "qy", "qz"]
    q_order = "wxyz"          # or "xyzw"
    v = ["vx", "vy", "vz"]    # optional: finite differences of p when absent
    v_frame = "world"         # or "body"

    [platform]
    name = "my quad"
    mass = 0.8

Streams at different rates may share one file: each stream takes the rows in which all its columns
are filled; a row with only some of a stream's columns is an error.
"""

from __future__ import annotations

import tomllib
from pathlib import Path
from typing import Any

import numpy as np
from scipy.spatial.transform import Rotation

from aeroio.errors import LogError
from aeroio.geometry import RPM_TO_RAD_S, STANDARD_G, erpm_to_rad_s, wxyz_to_xyzw
from aeroio.log.clean import GapPolicy
from aeroio.log.types import FlightLog, Platform
from aeroio.readers.base import (
    build_log,
    command_fraction,
    command_range,
    read_csv_frame,
    unit_quaternions,
)

ACC_UNITS = {"m/s^2": 1.0, "m/s2": 1.0, "g": STANDARD_G, "counts": None}
GYR_UNITS = {"rad/s": 1.0, "deg/s": np.pi / 180.0}
ROTOR_UNITS = {"rad/s": 1.0, "rpm": RPM_TO_RAD_S, "krpm": 1e3 * RPM_TO_RAD_S, "erpm100": None}
"""None: the factor comes from another key (acc_1g counts per g; poles: mechanical RPM =
eRPM / (poles / 2), Betaflight logs eRPM / 100)."""
FRAMES = {"flu": np.eye(3), "frd": np.diag([1.0, -1.0, -1.0])}


def load_mapping(path: str | Path) -> dict:
    """Parse and sanity-check a TOML mapping file."""
    file = str(path)
    try:
        m = tomllib.loads(Path(path).read_text())
    except FileNotFoundError:
        raise LogError("mapping file not found", file=file) from None
    except tomllib.TOMLDecodeError as e:
        raise LogError(f"malformed TOML: {e}", file=file) from None
    check_mapping(m, file)
    return m


_REQUIRED = {"time": ("column",), "imu": ("acc", "gyr"), "rotors": (), "gt": ("p", "q"),
             "platform": ()}
_COLUMNS = {"imu": ("acc", "gyr"), "rotors": ("speed", "command"), "gt": ("p", "q", "v")}
_NUMBERS = {"time": ("scale",), "imu": ("acc_1g",), "rotors": ("time_offset", "poles"),
            "platform": ("mass",)}


def check_mapping(m: dict, file: str) -> None:
    """Every section a table with its required keys; column lists are lists of names; numeric
    options are numbers. Each problem is one LogError naming the section and key."""
    if not isinstance(m, dict):
        raise LogError("mapping must be a TOML table", file=file)
    unknown = set(m) - set(_REQUIRED)
    if unknown:
        raise LogError(f"unknown section(s) {', '.join(sorted(unknown))} (allowed: "
                       f"{', '.join(_REQUIRED)})", file=file)
    for section in ("time", "imu"):
        if section not in m:
            raise LogError("missing section", file=file, stream=f"[{section}]")
    for section, keys in _REQUIRED.items():
        if section not in m:
            continue
        table = m[section]
        if not isinstance(table, dict):
            raise LogError("must be a table", file=file, stream=f"[{section}]")
        for k in keys:
            if k not in table:
                raise LogError(f"missing key {k!r}", file=file, stream=f"[{section}]")
        if section == "rotors" and ("speed" in table) == ("command" in table):
            raise LogError("needs one of 'speed' (rotor speeds) or 'command' (motor commands)",
                           file=file, stream="[rotors]")
        for k in _COLUMNS.get(section, ()):
            if k in table and not (isinstance(table[k], list) and table[k]
                                   and all(isinstance(c, str) for c in table[k])):
                raise LogError(f"{k} must be a list of column names", file=file,
                               stream=f"[{section}]")
        for k in _NUMBERS.get(section, ()):
            x = table.get(k)
            if x is not None and (isinstance(x, bool) or not isinstance(x, int | float)
                                  or not np.isfinite(x)):
                raise LogError(f"{k} must be a number, got {x!r}", file=file,
                               stream=f"[{section}]")
    if not isinstance(m["time"]["column"], str):
        raise LogError("column must be a column name", file=file, stream="[time]")


def _choose(table: dict, key: str, options: dict, default: str, file: str, section: str):
    value = str(table.get(key, default)).lower()
    if value not in options:
        raise LogError(f"unknown {key} {value!r} (choose from {', '.join(options)})", file=file,
                       stream=f"[{section}]")
    return options[value]


def _scale(table: dict, key: str, options: dict, default: str, file: str, section: str,
           per: str, what: str) -> float:
    """The factor of unit ``table[key]``; units given as None in ``options`` are "per"
    units whose number is ``table[per]`` (counts per g, motor poles)."""
    factor = _choose(table, key, options, default, file, section)
    if factor is not None:
        return factor
    n = table.get(per)
    if not (isinstance(n, int | float) and not isinstance(n, bool) and n > 0):
        raise LogError(f"{key} {table[key]!r} needs {per} ({what}) > 0", file=file,
                       stream=f"[{section}]")
    return {"acc_1g": lambda: STANDARD_G / n,
            "poles": lambda: float(erpm_to_rad_s(np.array(100.0), n))}[per]()


def read_csv_mapped(path: str | Path, mapping: str | Path | dict,
                    policy: GapPolicy | None = None, *, skiprows: int = 0,
                    source: str = "csv") -> FlightLog:
    """Read a CSV log according to ``mapping`` (a TOML file path or its parsed dict); the
    header row follows ``skiprows`` lines."""

    path = Path(path)
    file = str(path)
    mfile = str(mapping) if not isinstance(mapping, dict) else "<mapping>"
    m = mapping if isinstance(mapping, dict) else load_mapping(mapping)
    if isinstance(mapping, dict):
        check_mapping(m, mfile)
    df = read_csv_frame(path, skiprows)

    def block(section: str, key: str, width: int) -> tuple[np.ndarray, np.ndarray]:
        cols = list(m[section][key])
        if len(cols) != width:
            raise LogError(f"{key} needs {width} columns, got {len(cols)}", file=mfile,
                           stream=f"[{section}]")
        missing = [c for c in cols if c not in df.columns]
        if missing:
            raise LogError(f"missing column {missing[0]!r} (mapped as {section}.{key})",
                           file=file)
        try:
            x = df[cols].to_numpy(dtype=np.float64)
        except (ValueError, TypeError) as e:
            raise LogError(f"non-numeric value in {section}.{key}: {e}", file=file) from None
        filled = ~np.isnan(x)
        partial = np.flatnonzero(filled.any(axis=1) & ~filled.all(axis=1))
        if partial.size:
            raise LogError(f"row has only some of the columns {cols}", file=file,
                           stream=f"{section}.{key}", index=int(partial[0]))
        return x, filled.all(axis=1)

    tcol = m["time"]["column"]
    if tcol not in df.columns:
        raise LogError(f"missing time column {tcol!r}", file=file)
    try:
        t_all = df[tcol].to_numpy(dtype=np.float64) * float(m["time"].get("scale", 1.0))
    except ValueError as e:
        raise LogError(f"non-numeric time: {e}", file=file, stream=tcol) from None
    imu_m = m["imu"]
    R = _choose(imu_m, "frame", FRAMES, "flu", mfile, "imu")
    acc, rows_a = block("imu", "acc", 3)
    gyr, rows_g = block("imu", "gyr", 3)
    rows = rows_a & rows_g
    acc = acc[rows] * _scale(imu_m, "acc_unit", ACC_UNITS, "m/s^2", mfile, "imu", "acc_1g",
                             "counts per g") @ R.T
    gyr = gyr[rows] * _choose(imu_m, "gyr_unit", GYR_UNITS, "rad/s", mfile, "imu") @ R.T
    conversions = [f"CSV mapped by {mfile}; IMU frame {imu_m.get('frame', 'flu')} → body FLU"]
    extra: dict[str, Any] = {"R_body_imu": R}

    rotors = None
    collective = command = False
    if "rotors" in m:
        r = m["rotors"]
        command = "command" in r
        key = "command" if command else "speed"
        values, rows_r = block("rotors", key, len(r.get(key, [])))
        offset = float(r.get("time_offset", 0.0))
        if command:
            lo, hi = command_range(r.get("command_range", [0.0, 1.0]), "command_range",
                                   file=mfile, stream="[rotors]")
            values = command_fraction(values[rows_r], lo, hi)
            conversions.append(f"motor commands: ({key} − {lo:g}) / ({hi:g} − {lo:g}), "
                               "clipped to 0..1 (no rotor speeds)")
        else:
            values = values[rows_r] * _scale(r, "unit", ROTOR_UNITS, "rad/s", mfile, "rotors",
                                             "poles", "motor poles")
            conversions.append(f"rotor speed {r.get('unit', 'rad/s')} → rad/s")
        rotors = (t_all[rows_r] + offset, values)
        collective = bool(r.get("collective", False))
        extra["rotor_time_offset"] = offset

    gt = None
    if "gt" in m:
        g = m["gt"]
        p, rows_p = block("gt", "p", 3)
        q, rows_q = block("gt", "q", 4)
        rows_gt = rows_p & rows_q
        order = str(g.get("q_order", "xyzw")).lower()
        if order not in ("xyzw", "wxyz"):
            raise LogError(f"unknown q_order {order!r} (xyzw or wxyz)", file=mfile,
                           stream="[gt]")
        q = wxyz_to_xyzw(q[rows_gt]) if order == "wxyz" else q[rows_gt]
        q = unit_quaternions(q, file=file, stream="gt.q")
        tg, p = t_all[rows_gt], p[rows_gt]
        if "v" in g:
            v, _rows_v = block("gt", "v", 3)
            v = v[rows_gt]
            if str(g.get("v_frame", "world")).lower() == "body":
                v = Rotation.from_quat(q).apply(v)
                conversions.append("GT velocity body → world")
        else:
            v = np.gradient(p, tg, axis=0) if tg.size >= 2 else np.zeros_like(p)
            conversions.append("GT velocity by central differences of position")
        gt = (tg, p, q, v)
    plat = m.get("platform", {})
    return build_log(
        file=file, name=path.stem, source=source, imu=(t_all[rows], acc, gyr), rotors=rotors,
        collective=collective, command=command, gt=gt, conversions=conversions,
        repairs=df.attrs["repairs"], policy=policy,
        platform=Platform(name=str(plat.get("name", "unknown")), mass=plat.get("mass"),
                          n_motors=None if rotors is None else rotors[1].shape[1]),
        **extra,
    )
