"""Readers: third-party flight-log formats → :class:`aeroio.log.types.FlightLog`.

:func:`read_log` detects the format from the path and the file's content; ``fmt`` forces one.
"""

from __future__ import annotations

import itertools
from collections.abc import Callable
from pathlib import Path

from aeroio.errors import LogError
from aeroio.log.clean import GapPolicy
from aeroio.log.types import FlightLog

HDF5_SIGNATURE = b"\x89HDF\r\n\x1a\n"
"""First bytes of every HDF5 file (a native file is one, under any name)."""

FORMATS = ("native", "dido", "blackbird", "neurobem-mat", "neurobem-csv", "rosbag", "px4",
           "px4-gps", "ardupilot", "ardupilot-gps", "betaflight", "crazyflie", "crazyflie-cmd",
           "csv")


def _hdf5_keys(path: Path) -> set[str] | None:
    import h5py

    try:
        with h5py.File(path, "r") as f:
            return set(f.keys()) | ({"__native__"} if f.attrs.get("format") ==
                                    "aeroio-flightlog" else set())
    except OSError:
        return None


def detect_format(path: str | Path) -> str:
    """Name of the reader for ``path`` (one of :data:`FORMATS`), from its name and content."""
    path = Path(path)
    if not path.exists():
        raise LogError("file not found", file=str(path))
    if path.is_dir():
        if (path / "metadata.yaml").exists() or any(path.glob("*.mcap")):
            return "rosbag"
        if (path / "data.hdf5").exists():
            path = path / "data.hdf5"
        else:
            raise LogError("folder holds no known flight log (data.hdf5 or a ROS 2 bag)",
                           file=str(path))
    suffix = path.suffix.lower()
    with path.open("rb") as f:
        first = f.read(4096)
    if first[:8] == HDF5_SIGNATURE:  # whatever the file is called (x.native, x.flight)
        suffix = ".h5"
    from aeroio.readers.blackbox import SESSION_MARKER

    if SESSION_MARKER[:40] in first:  # .bbl, .bfl, .txt or any other name
        return "betaflight"
    if suffix in (".bbl", ".bfl"):
        raise LogError("no blackbox header ('H Product:Blackbox flight data recorder') in "
                       "the first 4 KiB: not a blackbox log, or its start is lost", file=str(path))
    if suffix == ".parquet":
        from aeroio.readers.base import parquet_columns
        from aeroio.readers.crazyflie import is_crazyflie

        # one line for a truncated or foreign file
        return "crazyflie" if is_crazyflie(parquet_columns(path)) else "csv"
    if suffix in (".bag", ".mcap", ".db3"):
        return "rosbag"
    if suffix == ".mat":
        return "neurobem-mat"
    if suffix == ".ulg":
        return "px4"
    if suffix == ".bin":
        return "ardupilot"
    if suffix == ".csv":
        head = path.open(errors="replace").readline()
        if "mot 1" in head and "quat w" in head:
            return "neurobem-csv"
        from aeroio.readers.betaflight import is_betaflight_csv

        if is_betaflight_csv(path):
            return "betaflight"
        return "csv"
    if suffix in (".h5", ".hdf5", ".hdf"):
        keys = _hdf5_keys(path)
        if keys is None:
            raise LogError("not a readable HDF5 file (truncated or wrong format)", file=str(path))
        if "__native__" in keys:
            return "native"
        if "meas_rpm" in keys:
            return "dido"
        if "thrust" in keys and "accel_calib" in keys:
            return "blackbird"
        raise LogError(f"HDF5 file of unknown layout (fields: {', '.join(sorted(keys))})",
                       file=str(path))
    raise LogError(f"unknown file type {suffix!r}; pass --format (one of {', '.join(FORMATS)})",
                   file=str(path))


def _reader(fmt: str) -> Callable[..., FlightLog]:
    if fmt == "native":
        return _read_native_checked
    if fmt == "dido":
        from aeroio.readers.dido import read_dido as r
    elif fmt == "blackbird":
        from aeroio.readers.blackbird import read_blackbird as r
    elif fmt == "neurobem-mat":
        from aeroio.readers.neurobem import read_neurobem_mat as r
    elif fmt == "neurobem-csv":
        from aeroio.readers.neurobem import read_neurobem_csv as r
    elif fmt == "rosbag":
        from aeroio.readers.rosbag import read_rosbag as r
    elif fmt == "px4":
        from aeroio.readers.px4 import read_px4 as r
    elif fmt == "px4-gps":
        from aeroio.readers.px4 import read_px4_gps as r
    elif fmt == "ardupilot":
        from aeroio.readers.ardupilot import read_ardupilot as r
    elif fmt == "betaflight":
        from aeroio.readers.betaflight import read_betaflight as r
    elif fmt == "crazyflie":
        from aeroio.readers.crazyflie import read_crazyflie as r
    elif fmt == "crazyflie-cmd":
        from aeroio.readers.crazyflie import read_crazyflie_commands as r
    elif fmt == "ardupilot-gps":
        from aeroio.readers.ardupilot import read_ardupilot_gps as r
    else:
        raise LogError(f"unknown format {fmt!r} (one of {', '.join(FORMATS)})")
    return r


def _read_native_checked(path: str | Path, policy: GapPolicy | None = None) -> FlightLog:
    """A native file, held to the same gap policy as every other reader (a file written by
    another tool, or edited, may have holes that no reader ever checked)."""
    from aeroio.log.clean import check_gaps
    from aeroio.log.native import read_native
    from aeroio.readers.base import reader_policy, slow_stream_policy

    log = read_native(path)
    # the policy its reader applied: a converted flight-controller log keeps its bridged
    # dropouts, slow streams (2 Hz GPS, 4 Hz ESC telemetry) and held mocap
    policy = reader_policy(log.source, policy)
    for stream, s in log.streams().items():
        if stream != "imu" and s.t.size > 2:
            policy = slow_stream_policy(policy, stream, s.t)
        check_gaps(stream, s.t, log.origin, policy)
    return log


def read_log(path: str | Path, fmt: str | None = None, *, mapping: str | Path | None = None,
             policy: GapPolicy | None = None, session: int | None = None) -> FlightLog:
    """Read any supported flight log into a checked :class:`FlightLog`.

    ``mapping`` (TOML) is required for the generic CSV reader (see :mod:`aeroio.readers.csvmap`).
    ``session`` (from 1) picks one session of a file that holds several (blackbox logs); by
    default the longest is read.
    """
    fmt = fmt or ("csv" if mapping is not None else detect_format(path))
    if fmt == "csv":
        if mapping is None:
            raise LogError("generic CSV needs a column mapping (--mapping FILE.toml; to train "
                           "or adapt on it, convert it first: aeroio convert LOG --mapping "
                           "FILE.toml -o LOG.h5)", file=str(path))
        from aeroio.readers.csvmap import read_csv_mapped

        return read_csv_mapped(path, mapping, policy)
    if fmt == "betaflight":
        from aeroio.readers.betaflight import read_betaflight

        return read_betaflight(path, policy, session)
    if session not in (None, 1):
        raise LogError(f"--session {session}: {fmt} logs hold one session", file=str(path))
    return _reader(fmt)(path, policy=policy)


MIN_PART = 2.0
"""s: parts of a split log shorter than this are not run."""


def read_parts(path: str | Path, fmt: str | None = None, *, mapping: str | Path | None = None,
               policy: GapPolicy | None = None, session: int | None = None) -> list[FlightLog]:
    """Every part of a log that IMU gaps over the limit split (flight-controller logs: a
    logging resume, several sessions in one ``.bin``), as one :class:`FlightLog` each, named
    ``NAME.seg1``, ``NAME.seg2``, … (parts under :data:`MIN_PART` s left out). A log in one
    piece is ``[the log]``, exactly as :func:`read_log` reads it."""
    import dataclasses

    from aeroio.log.clean import check_gaps
    from aeroio.readers.base import SPLIT_NOTE, reader_policy, run_edges, slow_stream_policy

    log = read_log(path, fmt, mapping=mapping, policy=policy, session=session)
    if not any(SPLIT_NOTE in r for r in log.repairs):
        return [log]
    limits = reader_policy(log.source, policy)
    whole = read_log(path, fmt, mapping=mapping, session=session,
                     policy=dataclasses.replace(limits, imu=1e9, rotors=1e9, gt=1e9))
    t = whole.imu.t
    edges = run_edges(t, limits.imu)
    parts: list[FlightLog] = []
    for a, b in itertools.pairwise(edges):
        t_a, t_b = float(t[a]), float(t[b - 1])
        if t_b - t_a < MIN_PART:
            continue
        part = whole.replace(gt=None).crop(t_a, t_b)
        notes = [f"part {len(parts) + 1} of the log split at IMU gaps over "
                 f"{limits.imu * 1e3:.0f} ms: {t_a:.3f}..{t_b:.3f} s",
                 *check_gaps("imu", part.imu.t, log.origin, limits)]
        if part.rotors is not None:  # the logger's gap beside the IMU's is cut off with it
            try:
                notes += check_gaps("rotors", part.rotors.t, log.origin,
                                    slow_stream_policy(limits, "rotors", part.rotors.t))
            except LogError as e:
                part = part.replace(rotors=None)
                notes.append(f"rotors: {e.problem}: this part runs without rotor input")
        if whole.gt is not None:
            keep = (whole.gt.t >= t_a) & (whole.gt.t <= t_b)
            try:
                if keep.sum() < 2:
                    raise LogError("no reference in this part", file=log.origin, stream="gt")
                gt = dataclasses.replace(whole.gt, **{k: getattr(whole.gt, k)[keep]
                                                      for k in ("t", "p", "q", "v")})
                check_gaps("gt", gt.t, log.origin, slow_stream_policy(limits, "gt", gt.t))
                part = part.replace(gt=gt)
            except LogError as e:
                notes.append(f"gt: {e.problem}: this part runs without a reference")
        kept = tuple(r for r in part.repairs if not r.startswith("imu:"))
        parts.append(part.replace(name=f"{log.name}.seg{len(parts) + 1}",
                                  repairs=(*kept, *notes)))
    return parts or [log]


__all__ = ["FORMATS", "detect_format", "read_log", "read_parts"]
