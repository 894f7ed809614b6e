"""aeroio's native on-disk format: one HDF5 file per flight (h5py), lossless round trip.

Layout (schema version 1)::

    /                 attrs: format="aeroio-flightlog", schema_version, name, source, origin,
                             platform (JSON), conversions (JSON), repairs (JSON),
                             rotor_time_offset, R_body_imu (3,3), lever_arm (3,)
    /imu/t, acc, gyr
    /rotors/t, speed  attrs: collective, command (optional)
    /gt/t, p, q, v    q in x,y,z,w order         (optional)
    /mag/t, field     µT body FLU                (optional)
    /baro/t, height   m up                       (optional)
    /gps/t, p, v      m, m/s world ENU           (optional) attrs: vertical

Files written before the aiding sensors existed read unchanged (the groups are optional).
"""

from __future__ import annotations

import json
from pathlib import Path

import h5py
import numpy as np

from aeroio.errors import LogError
from aeroio.files import replacing
from aeroio.log.types import SENSOR_FIELDS, FlightLog, Gps, GroundTruth, Imu, Platform, Rotors

FORMAT = "aeroio-flightlog"
SCHEMA_VERSION = 1
_STREAMS = {"imu": (Imu, ("t", "acc", "gyr")), "rotors": (Rotors, ("t", "speed")),
            "gt": (GroundTruth, ("t", "p", "q", "v")),
            **{k: (cls, ("t", *f)) for k, (cls, f) in SENSOR_FIELDS.items()}}


def write_native(log: FlightLog, path: str | Path) -> Path:
    """Write ``log`` to ``path`` (HDF5). The file is written to a temporary name and moved into
    place, so an existing file is never left half-written."""
    path = Path(path)
    with replacing(path) as tmp, h5py.File(tmp, "w") as f:
        a = f.attrs
        a["format"] = FORMAT
        a["schema_version"] = SCHEMA_VERSION
        a["name"], a["source"], a["origin"] = log.name, log.source, log.origin
        a["platform"] = json.dumps(
            {"name": log.platform.name, "mass": log.platform.mass,
             "n_motors": log.platform.n_motors})
        a["conversions"] = json.dumps(list(log.conversions))
        a["repairs"] = json.dumps(list(log.repairs))
        a["rotor_time_offset"] = log.rotor_time_offset
        a["R_body_imu"] = log.R_body_imu
        a["lever_arm"] = log.lever_arm
        for name, stream in {**log.streams(), **log.sensors()}.items():
            g = f.create_group(name)
            for key in _STREAMS[name][1]:
                g.create_dataset(key, data=getattr(stream, key))
            if isinstance(stream, Rotors):
                g.attrs["collective"] = bool(stream.collective)
                g.attrs["command"] = bool(stream.command)
            if isinstance(stream, Gps):
                g.attrs["vertical"] = bool(stream.vertical)
    return path


def is_native(path: str | Path) -> bool:
    """True when ``path`` is an HDF5 file in aeroio's native format."""
    try:
        with h5py.File(path, "r") as f:
            return f.attrs.get("format") == FORMAT
    except (OSError, ValueError):
        return False


def read_native(path: str | Path) -> FlightLog:
    """Read a native file written by :func:`write_native`."""
    file = str(path)
    try:
        f = h5py.File(path, "r")
    except FileNotFoundError:
        raise LogError("file not found", file=file) from None
    except OSError as e:
        raise LogError(f"not a readable HDF5 file (truncated or wrong format): {e}",
                       file=file) from None
    with f:
        if f.attrs.get("format") != FORMAT:
            raise LogError("not an aeroio flight log (missing format attribute)", file=file)
        version = int(f.attrs.get("schema_version", -1))
        if version != SCHEMA_VERSION:
            raise LogError(f"schema version {version} is not supported (this aeroio reads "
                           f"{SCHEMA_VERSION})", file=file)
        streams = {}
        for name, (cls, keys) in _STREAMS.items():
            if name not in f:
                if name == "imu":
                    raise LogError("missing group", file=file, stream="imu")
                continue
            g = f[name]
            missing = [k for k in keys if k not in g]
            if missing:
                raise LogError(f"missing dataset {missing[0]!r}", file=file, stream=name)
            arrays = {}
            for k in keys:
                try:
                    raw = g[k][()]
                except OSError as e:
                    raise LogError(f"unreadable data (truncated file?): {e}", file=file,
                                   stream=f"{name}/{k}") from None
                arr = np.asarray(raw)
                if arr.dtype.kind not in "fiu":
                    raise LogError(f"dataset holds {arr.dtype} values, not numbers", file=file,
                                   stream=f"{name}/{k}")
                arrays[k] = arr.astype(np.float64)
            extra = ({k: bool(g.attrs.get(k, False)) for k in ("collective", "command")}
                     if name == "rotors" else
                     {"vertical": bool(g.attrs.get("vertical", True))} if name == "gps" else {})
            streams[name] = cls(**arrays, **extra)
        meta = _metadata(f.attrs, file)
        return FlightLog(origin=file, **meta, **streams)


def _metadata(a, file: str) -> dict:
    """The file's attributes as FlightLog fields; a missing or malformed one is a LogError."""
    def attr(key: str):
        if key not in a:
            raise LogError("missing attribute", file=file, stream=f"attrs/{key}")
        return a[key]

    def text(key: str) -> str:
        v = attr(key)
        return v.decode() if isinstance(v, bytes) else str(v)

    def parsed(key: str, kind: type):
        try:
            v = json.loads(text(key))
        except (json.JSONDecodeError, UnicodeDecodeError):
            raise LogError("not valid JSON", file=file, stream=f"attrs/{key}") from None
        if not isinstance(v, kind):
            raise LogError(f"expected a JSON {kind.__name__}", file=file, stream=f"attrs/{key}")
        return v

    def numbers(key: str, shape: tuple[int, ...]) -> np.ndarray:
        try:
            v = np.asarray(attr(key), dtype=np.float64)
        except (TypeError, ValueError):
            raise LogError("not numeric", file=file, stream=f"attrs/{key}") from None
        if v.shape != shape or not np.all(np.isfinite(v)):
            raise LogError(f"expected finite numbers of shape {shape}, got {v.shape}",
                           file=file, stream=f"attrs/{key}")
        return v

    platform = parsed("platform", dict)
    try:
        plat = Platform(**platform)
    except TypeError as e:
        raise LogError(f"bad platform fields: {e}", file=file, stream="attrs/platform") from None
    return {"name": text("name"), "source": text("source"), "platform": plat,
            "rotor_time_offset": float(numbers("rotor_time_offset", ())),
            "R_body_imu": numbers("R_body_imu", (3, 3)), "lever_arm": numbers("lever_arm", (3,)),
            "conversions": tuple(str(x) for x in parsed("conversions", list)),
            "repairs": tuple(str(x) for x in parsed("repairs", list))}
