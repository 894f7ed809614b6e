"""ArduPilot DataFlash logs (``.bin``) with pymavlink's DFReader.

Publisher conventions → aeroio: ``TimeUS`` µs since boot (→ s); body frame FRD (→ FLU: y, z
negated); navigation frame NED (→ ENU: x, y swapped, z negated); attitude as Euler angles in
degrees (yaw-pitch-roll, FRD→NED).

* IMU: ``IMU`` instance 0 (``I`` = 0; GyrX..Z rad/s, AccX..Z m/s²), at the loop rate when
  ``LOG_BITMASK``'s IMU_FAST bit is set, else at 25 Hz. When that is too slow for odometry and
  the log holds the raw samples (``ACC`` and ``GYR`` instance 0, the IMU_RAW bit: one message
  per sensor sample, stamped ``SampleUS``), those are read instead: the slower sensor's samples
  set the times, and the faster one's mean over each of their intervals (centred on the sample)
  is taken, so that its vibration does not alias.
* Rotor speeds: ``ESC`` (``Instance``, ``RPM``; |RPM| × 2π/60 → rad/s), one column per ESC
  instance, each interpolated onto instance 0's times. Without ESC messages, the motor commands
  (``Rotors.command``): ``RCOU`` ``C1..Cn`` PWM µs over ``MOT_PWM_MIN``..``MOT_PWM_MAX`` (when
  0, ArduPilot's own fallback ``RC3_MIN``..``RC3_MAX``), for the leading channels that share a
  stopped value and move.
* Reference (``gt``): the EKF's own estimate ``XKF1`` (EKF3; ``NKF1`` for EKF2) of the lowest
  core: Roll/Pitch/Yaw, VN/VE/VD, PN/PE/PD; with format ``ardupilot-gps`` the ``GPS`` velocity
  (Spd, GCrs, VZ positive down) with that attitude and position. Not motion capture.
* Aiding sensors: ``MAG`` instance 0 (MagX..Z milligauss with the autopilot's offsets applied,
  → µT, FRD → FLU), ``BARO`` instance 0 (Alt, m above the boot level), ``GPS`` instance 0 with a
  3-D fix (Lat/Lng degrees, Alt m → east-north-up about the first fix, WGS84; Spd, GCrs, VZ →
  ENU velocity).
"""

from __future__ import annotations

import contextlib
import ctypes
import io
import os
import sys
import tempfile
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from aeroio.errors import LogError
from aeroio.geometry import (
    MILLIGAUSS_TO_UT,
    RPM_TO_RAD_S,
    US_TO_S,
    geodetic_to_enu,
    interp_vectors,
    interval_means,
    median_interval,
    median_rate,
    slerp_quaternions,
)
from aeroio.log.clean import GapPolicy
from aeroio.log.types import FlightLog, Platform
from aeroio.readers.base import (
    build_log,
    command_fraction,
    fast_enough,
    fc_policy,
    frd_to_flu,
    motor_columns,
    ned_frd_to_enu_flu,
    ned_to_enu,
    require_imu_rate,
    slow_stream_policy,
)

TYPES = ("IMU", "ACC", "GYR", "ESC", "RCOU", "PARM", "XKF1", "NKF1", "GPS", "MAG", "BARO")
FAST_IMU = ("LOG_BITMASK's IMU_FAST bit (IMU at the loop rate) or its IMU_RAW bit (ACC and GYR "
            "at the sensor rate)")
"""How to make ArduPilot log the IMU fast enough for odometry."""


@contextlib.contextmanager
def _captured_output():
    """Collect what is written to stdout and stderr, at the file-descriptor level (DFReader's C
    indexer prints a line per corrupt byte), into the StringIO yielded."""
    buf = io.StringIO()
    libc = ctypes.CDLL(None)
    with tempfile.TemporaryFile(mode="w+") as tmp:
        sys.stdout.flush()
        sys.stderr.flush()
        saved = [os.dup(1), os.dup(2)]
        os.dup2(tmp.fileno(), 1)
        os.dup2(tmp.fileno(), 2)
        try:
            with contextlib.redirect_stdout(tmp), contextlib.redirect_stderr(tmp):
                yield buf
        finally:
            libc.fflush(None)  # the C library's buffers, before the descriptors are restored
            for fd, old in zip((1, 2), saved, strict=True):
                os.dup2(old, fd)
                os.close(old)
            tmp.seek(0)
            buf.write(tmp.read())


def _messages(path: Path) -> tuple[dict[str, list[dict]], int]:
    """The messages of :data:`TYPES` in the file, as dictionaries, by type, and the number of
    corrupt bytes DFReader skipped."""
    try:
        from pymavlink import DFReader
    except ImportError:  # pragma: no cover - a declared dependency
        raise LogError("reading ArduPilot logs needs pymavlink (pip install pymavlink)",
                       file=str(path)) from None
    if not path.exists():
        raise LogError("file not found", file=str(path))
    out: dict[str, list[dict]] = {k: [] for k in TYPES}
    try:
        with _captured_output() as said:
            log = DFReader.DFReader_binary(str(path))
            while (m := log.recv_match(type=list(TYPES))) is not None:
                out[m.get_type()].append(m.to_dict())
    except Exception as e:  # DFReader raises bare exceptions on corrupt files
        raise LogError(f"not a readable DataFlash log ({type(e).__name__}: {e})",
                       file=str(path)) from None
    bad = said.getvalue().count("bad header")
    if bad and not any(out.values()):
        raise LogError(f"not a DataFlash log (no valid message in {bad} bytes)", file=str(path))
    return out, bad


def _columns(rows: list[dict], names: tuple[str, ...], file: str, msg: str) -> np.ndarray:
    try:
        return np.array([[r[k] for k in names] for r in rows], dtype=np.float64)
    except KeyError as e:
        raise LogError(f"{msg} message without field {e.args[0]}", file=file, stream=msg) \
            from None


def _first_instance(rows: list[dict], key: str) -> list[dict]:
    if not rows or key not in rows[0]:
        return rows
    lowest = min(r[key] for r in rows)
    return [r for r in rows if r[key] == lowest]


def _imu(msgs: dict, file: str) -> tuple[tuple[np.ndarray, np.ndarray, np.ndarray], str]:
    """(t s, acc (N, 3) m/s² FLU, gyr (N, 3) rad/s FLU) and how they were read: the ``IMU``
    messages, else (too slow or none) the raw ``ACC``/``GYR`` samples (module docstring)."""
    rows = _first_instance(msgs["IMU"], "I")
    how = "IMU instance 0: µs → s; body FRD → FLU (y, z negated)"
    imu = None
    if len(rows) >= 2:
        x = _columns(rows, ("TimeUS", "AccX", "AccY", "AccZ", "GyrX", "GyrY", "GyrZ"), file,
                     "IMU")
        imu = x[:, 0] * US_TO_S, frd_to_flu(x[:, 1:4]), frd_to_flu(x[:, 4:7])
        if fast_enough(median_rate(imu[0])):
            return imu, how
    raw = _raw_imu(msgs, file)
    if raw is not None:
        return raw
    if imu is None:
        raise LogError(f"no IMU messages (enable the IMU bit of LOG_BITMASK, and {FAST_IMU})",
                       file=file, stream="imu")
    return imu, how  # too slow, and no raw samples: require_imu_rate refuses it by its rate


def _raw_imu(msgs: dict, file: str
             ) -> tuple[tuple[np.ndarray, np.ndarray, np.ndarray], str] | None:
    """The raw ``ACC``/``GYR`` samples of instance 0 on one time base, or None without both."""
    acc, gyr = (_first_instance(msgs[k], "I") for k in ("ACC", "GYR"))
    if len(acc) < 2 or len(gyr) < 2:
        return None
    a = _columns(acc, ("SampleUS", "AccX", "AccY", "AccZ"), file, "ACC")
    g = _columns(gyr, ("SampleUS", "GyrX", "GyrY", "GyrZ"), file, "GYR")
    for x, name in ((a, "ACC"), (g, "GYR")):
        if not np.all(np.diff(x[:, 0]) > 0):
            raise LogError(f"{name} SampleUS stamps do not increase", file=file, stream="imu")
    (base, bn), (fast, fn) = sorted(((a, "ACC"), (g, "GYR")), key=lambda p: len(p[0]))
    t, tf = base[:, 0] * US_TO_S, fast[:, 0] * US_TO_S
    h = median_interval(t)
    means = interval_means(t + 0.5 * h, h, tf, fast[:, 1:4])
    xa, xg = (base[:, 1:4], means) if bn == "ACC" else (means, base[:, 1:4])
    fast_rate = median_rate(tf)
    return (t, frd_to_flu(xa), frd_to_flu(xg)), (
        f"raw IMU samples (the IMU messages too slow or absent): ACC and GYR instance 0, "
        f"SampleUS µs → s; {bn} at {1.0 / h:.0f} Hz sets the times, {fn} at {fast_rate:.0f} Hz "
        "averaged over each of its intervals; body FRD → FLU (y, z negated)")


def _rotors(msgs: dict, file: str) -> tuple[np.ndarray, np.ndarray] | None:
    rows = msgs["ESC"]
    if not rows:
        return None
    series: dict[int, list[tuple[float, float]]] = {}
    for r in rows:
        series.setdefault(int(r.get("Instance", 0)), []).append((r["TimeUS"] * US_TO_S,
                                                               abs(r["RPM"])))
    motors = sorted(series)
    t = np.array([s[0] for s in series[motors[0]]])
    cols = []
    for m in motors:
        s = np.array(series[m])
        if s.shape[0] < 2:
            raise LogError(f"ESC instance {m} has fewer than two messages", file=file,
                           stream="rotors")
        cols.append(np.interp(t, s[:, 0], s[:, 1]))
    return t, np.stack(cols, axis=1) * RPM_TO_RAD_S


def _commands(msgs: dict, file: str) -> tuple[np.ndarray, np.ndarray, str] | None:
    """(t s, motor commands (M, n) 0..1, how) from ``RCOU``, or None without it."""
    rows = msgs["RCOU"]
    if len(rows) < 2:
        return None
    chans = [f"C{i}" for i in range(1, 15) if f"C{i}" in rows[0]]
    x = _columns(rows, ("TimeUS", *chans), file, "RCOU")
    n = motor_columns(x[:, 1:])
    if n == 0:
        return None
    params = {r["Name"]: float(r["Value"]) for r in msgs["PARM"]}
    lo, hi = params.get("MOT_PWM_MIN", 0.0), params.get("MOT_PWM_MAX", 0.0)
    whence = "MOT_PWM_MIN/MAX"
    if not (lo > 0 and hi > lo):
        lo, hi, whence = params.get("RC3_MIN", 1000.0), params.get("RC3_MAX", 2000.0), \
            "RC3_MIN/MAX (MOT_PWM_MIN/MAX unset)"
    return x[:, 0] * US_TO_S, command_fraction(x[:, 1:n + 1], lo, hi), (
        f"RCOU C1..C{n} PWM µs over {lo:g}..{hi:g} ({whence}) → 0..1")


def _reference(msgs: dict, file: str, gps: bool) -> tuple[tuple, str]:
    name = "XKF1" if msgs["XKF1"] else "NKF1"
    rows = _first_instance(msgs[name], "C")
    if len(rows) < 2:
        raise LogError("no EKF estimate (XKF1 or NKF1 messages)", file=file, stream="gt")
    x = _columns(rows, ("TimeUS", "Roll", "Pitch", "Yaw", "PN", "PE", "PD", "VN", "VE", "VD"),
                 file, name)
    t = x[:, 0] * US_TO_S
    R = Rotation.from_euler("ZYX", x[:, [3, 2, 1]], degrees=True).as_matrix()  # FRD→NED
    q, p, v = ned_frd_to_enu_flu(R), ned_to_enu(x[:, 4:7]), ned_to_enu(x[:, 7:10])
    if not gps:
        return (t, p, q, v), (f"reference: the EKF's estimate ({name}), not motion capture; "
                              "NED → ENU, Euler FRD→NED → x,y,z,w FLU→ENU")
    g = _first_instance(msgs["GPS"], "I")
    g = [r for r in g if r.get("Status", 3) >= 3]  # a 3-D fix
    if len(g) < 2:
        raise LogError("fewer than two GPS messages with a 3-D fix", file=file, stream="GPS")
    y = _columns(g, ("TimeUS", "Spd", "GCrs", "VZ"), file, "GPS")
    t_g = y[:, 0] * US_TO_S
    v_ned = _gps_velocity(y[:, 1:4])
    inside = (t_g >= t[0]) & (t_g <= t[-1])
    t_g, v_ned = t_g[inside], v_ned[inside]
    if t_g.size < 2:
        raise LogError("GPS and EKF messages do not overlap in time", file=file, stream="GPS")
    return ((t_g, interp_vectors(t_g, t, p), slerp_quaternions(t_g, t, q), ned_to_enu(v_ned)),
            f"reference: GPS velocity (Spd, GCrs, VZ; NED → ENU) with the attitude and position "
            f"of {name}: not motion capture")


def _gps_velocity(y: np.ndarray) -> np.ndarray:
    """(N, 3) m/s NED of GPS rows (Spd m/s, GCrs degrees, VZ m/s down)."""
    crs = np.radians(y[:, 1])
    return np.stack([y[:, 0] * np.cos(crs), y[:, 0] * np.sin(crs), y[:, 2]], axis=1)


def _sensors(msgs: dict, file: str) -> tuple[dict[str, tuple], list[str]]:
    """The aiding sensors the log has (module docstring) and what was done to them."""
    out: dict[str, tuple] = {}
    said = []
    mag = _first_instance(msgs["MAG"], "I")
    if len(mag) > 1:
        x = _columns(mag, ("TimeUS", "MagX", "MagY", "MagZ"), file, "MAG")
        out["mag"] = (x[:, 0] * US_TO_S, frd_to_flu(x[:, 1:4] * MILLIGAUSS_TO_UT))
        said.append("magnetometer from MAG: milligauss → µT, FRD → FLU")
    baro = _first_instance(msgs["BARO"], "I")
    if len(baro) > 1:
        x = _columns(baro, ("TimeUS", "Alt"), file, "BARO")
        out["baro"] = (x[:, 0] * US_TO_S, x[:, 1])
        said.append("barometric height from BARO.Alt (m above the boot level)")
    g = [r for r in _first_instance(msgs["GPS"], "I") if r.get("Status", 0) >= 3]
    if len(g) > 1:
        y = _columns(g, ("TimeUS", "Lat", "Lng", "Alt", "Spd", "GCrs", "VZ"), file, "GPS")
        p = geodetic_to_enu(y[:, 1], y[:, 2], y[:, 3], *y[0, 1:4])
        out["gps"] = (y[:, 0] * US_TO_S, p, ned_to_enu(_gps_velocity(y[:, 4:7])))
        said.append(f"GPS from GPS: {len(g)} fixes with a 3-D fix, WGS84 → ENU about the first "
                    f"({y[0, 1]:.5f}°, {y[0, 2]:.5f}°, {y[0, 3]:.1f} m), Spd/GCrs/VZ → ENU")
    return out, said


def read_ardupilot(path: str | Path, policy: GapPolicy | None = None, *, gps: bool = False
                   ) -> FlightLog:
    """Read an ArduPilot DataFlash ``.bin`` log (see the module docstring); ``gps``: the GPS
    velocity is the reference instead of the EKF's."""
    path = Path(path)
    file = str(path)
    msgs, bad = _messages(path)
    imu, how = _imu(msgs, file)
    require_imu_rate(imu[0], file=file, how="ArduPilot logs the IMU at 25 Hz by default; log "
                     f"it fast: {FAST_IMU}")
    policy = fc_policy(policy)
    conversions = [how]
    if bad:
        conversions.append(f"skipped {bad} corrupt bytes between messages")
    rotors = _rotors(msgs, file)
    cmd = _commands(msgs, file) if rotors is None else None
    if cmd is not None:
        rotors = cmd[:2]
        policy = slow_stream_policy(policy, "rotors", rotors[0])
        conversions.append(f"no rotor speeds (ESC): motor commands from {cmd[2]}, logged at "
                           f"{median_rate(rotors[0]):.1f} Hz")
    elif rotors is not None:
        policy = slow_stream_policy(policy, "rotors", rotors[0])
        conversions.append(f"rotor speeds from {rotors[1].shape[1]} ESC instances: |RPM| × "
                           f"2π/60 → rad/s, logged at {median_rate(rotors[0]):.1f} Hz")
    gt, what = _reference(msgs, file, gps)
    policy = slow_stream_policy(policy, "gt", gt[0])
    conversions.append(what)
    sensors, aided = _sensors(msgs, file)
    conversions += aided
    return build_log(file=file, name=path.stem, source="ardupilot-gps" if gps else "ardupilot",
                     imu=imu, rotors=rotors, command=cmd is not None, gt=gt,
                     platform=Platform("ArduPilot", n_motors=None if rotors is None
                                       else rotors[1].shape[1]),
                     conversions=conversions, policy=policy, split=True, sensors=sensors)


def read_ardupilot_gps(path: str | Path, policy: GapPolicy | None = None) -> FlightLog:
    """:func:`read_ardupilot` with the GPS velocity as the reference (format ``ardupilot-gps``)."""
    return read_ardupilot(path, policy, gps=True)
