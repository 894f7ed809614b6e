"""Betaflight-family blackbox logs (Betaflight, INAV, Indiflight): binary ``.bbl``/``.bfl``
files decoded by :mod:`aeroio.readers.blackbox`, and CSV exports (``blackbox_decode`` or
Blackbox Explorer) read through a built-in column mapping (:mod:`aeroio.readers.csvmap`).

Binary logs: one session per arming; the longest is read unless ``session`` (from 1, as the
blackbox tools count) names another, and the conversions say which was read and list the others.
Units from the header: ``gyroADC`` × ``gyro_scale`` deg/s (÷ 10 with
``blackbox_high_resolution``), the accelerometer ``accSmooth`` ÷ ``acc_1G`` g, read later by
the delay of its on-board low-pass (``acc_lpf_hz``; ``accUnfiltered`` only when that filter is
unknown: it aliases rotor vibration); rotor speeds from Indiflight's ``omega[i]`` (rad/s) or
Betaflight's ``eRPM[i]`` (eRPM/100, ``motor_poles``), one per ``motor[i]`` field; without them
the motor commands ``motor[i]`` over the header's ``motorOutput`` range (``Rotors.command``).
Motion capture
relayed to the flight controller (Indiflight's ``extPos`` mm NED, ``extAtt`` mrad roll, pitch,
yaw ZYX of the FRD body in NED) is the ground truth: it is held between mocap updates, so only
the instants where it changes are kept, position glitches are dropped, and the velocity is the
derivative of a smoothing spline through the positions (the logged ``extVel`` is noisier).

Publisher conventions → aeroio: ``time (us)`` µs (→ s); ``gyroADC[0..2]`` deg/s and
``accSmooth[0..2]`` raw counts (``acc_1G`` counts per g) in Betaflight's sensor frame, x forward,
y left, z up (already FLU); ``eRPM[0..3]`` electrical RPM / 100 (mechanical RPM = eRPM /
(poles / 2); rad/s = × 2π/60). Blackbox Explorer writes the log header as ``"key","value"`` rows
before the column names: ``motor_poles`` and ``acc_1G`` are taken from them when present, else the
defaults below (say so in the conversions). A blackbox has no velocity reference: such logs run
(``--init static``) but train only against a reference from elsewhere.
"""

from __future__ import annotations

import csv
import re
import struct
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from aeroio.errors import LogError
from aeroio.geometry import (
    STANDARD_G,
    US_TO_S,
    erpm_to_rad_s,
    geodetic_to_enu,
    interp_vectors,
    median_interval,
    median_rate,
)
from aeroio.log.clean import GapPolicy
from aeroio.log.types import FlightLog, Imu, Platform
from aeroio.readers.base import (
    build_log,
    command_fraction,
    command_range,
    fc_policy,
    held_mocap,
    mocap_policy,
    ned_frd_to_enu_flu,
    ned_to_enu,
    velocity_cutoff,
    velocity_from_positions,
)
from aeroio.readers.csvmap import read_csv_mapped

if TYPE_CHECKING:
    from aeroio.readers.blackbox import Session

DEFAULT_POLES = 14
"""Motor poles of a typical 5-inch motor (12N14P)."""
DEFAULT_MOTOR_OUTPUT = (48.0, 2047.0)
"""``motorOutput`` (stopped/idle, full) of DShot, the protocol of current Betaflight builds."""
DEFAULT_ACC_1G = 2048
"""Accelerometer counts per g at ±16 g (MPU6000, ICM426xx, BMI270 in Betaflight)."""
ACC_LPF_UNIT = 0.01
"""Hz per unit of the header's ``acc_lpf_hz`` (Betaflight 3.x and 4.x, Indiflight: 1000 = 10 Hz)."""
HEADER_SCAN = 400
"""Lines searched for the column-name row."""
_UNIT = re.compile(r"\s*\([^)]*\)$")


def is_betaflight_csv(path: Path) -> bool:
    """Whether the CSV at ``path`` looks like a blackbox export (its column row has gyroADC and
    eRPM columns within the first :data:`HEADER_SCAN` lines)."""
    return _header(path)[0] is not None


def _header(path: Path) -> tuple[int | None, dict[str, str]]:
    """Index of the column-name row (None when absent) and the ``"key","value"`` rows above it."""
    meta: dict[str, str] = {}
    with path.open(newline="", errors="replace") as f:
        for i, row in enumerate(csv.reader(f)):
            if i >= HEADER_SCAN:
                break
            cells = [_UNIT.sub("", c.strip()) for c in row]
            if "gyroADC[0]" in cells and "time" in cells:
                return i, meta
            if len(cells) == 2:
                meta[cells[0]] = cells[1]
    return None, meta


def _columns(path: Path, row: int) -> list[str]:
    with path.open(newline="", errors="replace") as f:
        for i, r in enumerate(csv.reader(f)):
            if i == row:
                return [c.strip() for c in r]
    return []


def _unit(col: str) -> str:
    """The unit suffix of an export's column name (``gyroADC[0] (deg/s)`` → ``deg/s``)."""
    m = _UNIT.search(col)
    return m.group(0).strip()[1:-1] if m else ""


_CSV_ACC = {"": "counts", "g": "g", "m/s/s": "m/s^2", "m/s^2": "m/s^2"}
_CSV_TIME = {"": 1e-6, "us": 1e-6, "ms": 1e-3, "s": 1.0}


def mapping(cols: list[str], poles: float, acc_1g: float, file: str,
            motor_output: tuple[float, float] = DEFAULT_MOTOR_OUTPUT) -> tuple[dict, str]:
    """The column mapping of a blackbox CSV export whose column row is ``cols`` (names with or
    without blackbox_decode's unit suffixes), and a sentence on the units found."""
    by_base = {_UNIT.sub("", c): c for c in cols}

    def col(name: str) -> str:
        if name not in by_base:
            raise LogError(f"blackbox export without column {name!r}", file=file)
        return by_base[name]

    t_unit, g_unit, a_unit = (_unit(col(n)) for n in ("time", "gyroADC[0]", "accSmooth[0]"))
    if t_unit not in _CSV_TIME or g_unit not in ("", "deg/s") or a_unit not in _CSV_ACC:
        raise LogError(f"unknown units in the column row (time {t_unit!r}, gyro {g_unit!r}, "
                       f"acc {a_unit!r}): export with blackbox_decode's default units", file=file)
    m = {
        "time": {"column": col("time"), "scale": _CSV_TIME[t_unit]},
        "imu": {"acc": [col(f"accSmooth[{i}]") for i in range(3)],
                "gyr": [col(f"gyroADC[{i}]") for i in range(3)], "acc_unit": _CSV_ACC[a_unit],
                "acc_1g": acc_1g, "gyr_unit": "deg/s", "frame": "flu"},
        "platform": {"name": "Betaflight"},
    }
    erpm = [by_base[f"eRPM[{i}]"] for i in range(8) if f"eRPM[{i}]" in by_base]
    motors = [by_base[f"motor[{i}]"] for i in range(8) if f"motor[{i}]" in by_base]
    if erpm:
        m["rotors"] = {"speed": erpm, "unit": "erpm100", "poles": poles}
    elif motors:
        m["rotors"] = {"command": motors, "command_range": list(motor_output)}
    return m, (f"units from the column row: time {t_unit or 'us'}, gyro deg/s, acc "
               f"{a_unit or 'counts'}")


def _motor_output(meta: dict[str, str], file: str) -> tuple[tuple[float, float], str]:
    """The ``motorOutput`` range (stopped/idle, full) of the motor[] values, and whence."""
    raw = meta.get("motorOutput")
    if raw is None:
        return DEFAULT_MOTOR_OUTPUT, ("motorOutput not in the log's header: assumed "
                                      f"{DEFAULT_MOTOR_OUTPUT[0]:g},{DEFAULT_MOTOR_OUTPUT[1]:g} "
                                      "(DShot)")
    lo, hi = command_range(raw.split(","), "header value motorOutput", file=file)
    return (lo, hi), f"motorOutput = {lo:g},{hi:g} from the log's header"


def _number(meta: dict[str, str], key: str, default: float, file: str) -> tuple[float, str]:
    if key not in meta:
        return default, f"{key} not in the log's header: assumed {default:g}"
    try:
        x = float(meta[key].split(",")[0])
    except ValueError:
        raise LogError(f"header value {key} = {meta[key]!r} is not a number", file=file) \
            from None
    if not x > 0:
        raise LogError(f"header value {key} = {meta[key]!r} must be > 0", file=file)
    return x, f"{key} = {x:g} from the log's header"


NO_RPM = ("no rotor speeds (no eRPM or omega field: enable bidirectional DShot and the "
          "blackbox's RPM field)")
COMMANDS = "motor commands from motor[i]: (motor − low) / (full − low), clipped to 0..1"


def read_betaflight(path: str | Path, policy: GapPolicy | None = None,
                    session: int | None = None) -> FlightLog:
    """Read a Betaflight-family blackbox log, binary or CSV export (see the module
    docstring)."""
    path = Path(path)
    file = str(path)
    if not path.exists():
        raise LogError("file not found", file=file)
    from aeroio.readers.blackbox import is_blackbox

    if is_blackbox(path):
        return read_blackbox(path, policy, session)
    if session not in (None, 1):
        raise LogError(f"--session {session}: a CSV export holds one session", file=file)
    row, meta = _header(path)
    if row is None:
        raise LogError("no blackbox column row (time, gyroADC[0], …) in the first "
                       f"{HEADER_SCAN} lines", file=file)
    poles, said_p = _number(meta, "motor_poles", DEFAULT_POLES, file)
    acc_1g, said_a = _number(meta, "acc_1G", DEFAULT_ACC_1G, file)
    motor_output, said_m = _motor_output(meta, file)
    m, said_u = mapping(_columns(path, row), poles, acc_1g, file, motor_output)
    log = read_csv_mapped(path, m, policy, skiprows=row, source="betaflight")
    _, delay, said_lpf = _accelerometer(["accSmooth[0]"], meta, file)
    log = _undelay(log, delay)
    said = [said_u, said_a, said_lpf]
    rotors = m.get("rotors", {})
    said += ([said_p, "eRPM/100 × 100 / (poles/2) × 2π/60 → rad/s"] if "speed" in rotors
             else [NO_RPM, f"{COMMANDS}; {said_m}"] if rotors else [f"{NO_RPM}: IMU only"])
    return log.replace(conversions=(*log.conversions, *said))


# ---------------------------------------------------------------------------------------------
# binary logs


def _fields(s, fmt: str, n: int) -> np.ndarray | None:
    names = [fmt.format(i) for i in range(n)]
    if not all(k in s.main_names for k in names):
        return None
    return np.stack([s.column(k) for k in names], axis=1).astype(np.float64)


def acc_filter_delay(header: dict[str, str], file: str) -> float | None:
    """s: the delay of ``accSmooth`` behind the accelerometer, or None when the header does not
    give its filter. Betaflight (3.x, 4.x) and Indiflight low-pass it on board by a 2nd-order
    Butterworth biquad at ``acc_lpf_hz`` (the header writes hundredths of Hz: 1000 = 10 Hz),
    before the blackbox decimates it; below its cutoff f_c the biquad delays by

        τ = √2 / (2π f_c)                                                                  (1)

    (9.0 ms at Indiflight's 25 Hz: 8.2–8.9 ms measured against ``accUnfiltered`` on its long
    February flights, by the phase of their cross-spectrum at 0.5–8 Hz)."""
    raw = header.get("acc_lpf_hz")
    if raw is None:
        return None
    try:
        hz = float(raw.split(",")[0]) * ACC_LPF_UNIT
    except ValueError:
        raise LogError(f"header value acc_lpf_hz = {raw!r} is not a number", file=file) from None
    if not hz >= 0:
        raise LogError(f"header value acc_lpf_hz = {raw!r} must be ≥ 0", file=file)
    return _biquad_delay(hz) if hz > 0 else 0.0


def _biquad_delay(x: float) -> float:
    """Equation (1) either way: the delay τ (s) of a cutoff f_c (Hz), or the cutoff of a delay
    (x ↦ √2 / (2π x) is its own inverse)."""
    return float(np.sqrt(2.0) / (2.0 * np.pi * x))


def _accelerometer(names: Sequence[str], header: dict[str, str], file: str
                   ) -> tuple[str, float, str]:
    """The accelerometer field to read, the delay (s) to take out of it, and a sentence on both.

    ``accSmooth`` is preferred whenever its filter is known: ``accUnfiltered`` is the sensor
    decimated to the logging rate without that filter, and rotor vibration aliases into it
    (Indiflight's 504 Hz: 1.4–2.2 m/s² RMS below 5 Hz; over 0.5 s of its launches, IMU dead
    reckoning with the reference's attitude errs 0.67 m/s RMS on it and 0.45 on ``accSmooth``
    read :func:`acc_filter_delay` later)."""
    delay = acc_filter_delay(header, file)
    if "accSmooth[0]" not in names:
        return "accUnfiltered", 0.0, "accUnfiltered (accSmooth not logged)"
    if delay is None:
        if "accUnfiltered[0]" in names:
            return "accUnfiltered", 0.0, ("accUnfiltered: acc_lpf_hz not in the header, so "
                                          "accSmooth's delay is unknown")
        return "accSmooth", 0.0, ("accSmooth as logged (acc_lpf_hz not in the header: its "
                                  "on-board filter's delay is not taken out)")
    if delay == 0:
        return "accSmooth", 0.0, "accSmooth as logged (acc_lpf_hz = 0: not filtered on board)"
    cutoff = _biquad_delay(delay)  # (1) read back
    return "accSmooth", delay, (f"accSmooth read {delay * 1e3:.1f} ms later: the delay of its "
                                f"on-board low-pass (biquad at acc_lpf_hz = {cutoff:.4g} Hz)")


def undelayed(t: np.ndarray, acc: np.ndarray, gyr: np.ndarray, delay: float
              ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The IMU with ``delay`` (s) taken out of the accelerometer: ``acc`` (N, 3) read at
    ``t + delay`` (linear interpolation), kept where that instant lies within one sample
    interval of the log (none of it bridges a logging gap, none extrapolates) → ``t`` (M,),
    ``acc`` (M, 3), ``gyr`` (M, 3), M ≤ N. Timestamps that do not increase are returned as they
    are, for the log's checks to name."""
    if delay <= 0 or t.size < 2 or not np.all(np.diff(t) > 0):
        return t, acc, gyr
    j = np.searchsorted(t, t + delay)
    step = 2.0 * median_interval(t)
    inside = j < t.size
    keep = np.zeros(t.size, dtype=bool)
    keep[inside] = t[j[inside]] - t[np.maximum(j[inside] - 1, 0)] <= step
    return t[keep], interp_vectors(t[keep] + delay, t, acc), gyr[keep]


def _undelay(log: FlightLog, delay: float) -> FlightLog:
    """``log`` with :func:`undelayed` applied to its IMU (after the log's repairs and checks,
    so its timestamps increase)."""
    if delay <= 0:
        return log
    return log.replace(imu=Imu(*undelayed(log.imu.t, log.imu.acc, log.imu.gyr, delay)))


def _gyro_scale(header: dict[str, str], file: str) -> tuple[float, str]:
    """rad/s per logged gyro count."""
    raw = header.get("gyro_scale", "0x3f800000")
    try:
        scale = struct.unpack("<f", struct.pack("<I", int(raw, 16)))[0]
    except (ValueError, struct.error):
        raise LogError(f"header gyro_scale = {raw!r} is not a hex float", file=file) from None
    high = header.get("blackbox_high_resolution", "0").strip() == "1"
    deg = scale / (10.0 if high else 1.0)
    return deg * np.pi / 180.0, (f"gyroADC × gyro_scale {scale:g} deg/s"
                                 + (" ÷ 10 (blackbox_high_resolution)" if high else "")
                                 + " → rad/s")


def _mocap(s, t: np.ndarray, file: str) -> tuple[tuple | None, list[str], list[str]]:
    """Relayed motion capture (``extPos``/``extAtt``) as (t, p, q, v) or None, the conversion
    and the repair sentences."""
    pos = _fields(s, "extPos[{}]", 3)
    att = _fields(s, "extAtt[{}]", 3)
    if pos is None or att is None or not np.any(pos != pos[0]):
        return None, [], []
    from scipy.spatial.transform import Rotation

    p_all = ned_to_enu(pos * 1e-3)
    idx, notes = held_mocap(t, p_all, np.concatenate([pos, att], axis=1))
    tc, p, a = t[idx], p_all[idx], att[idx] * 1e-3
    R = Rotation.from_euler("ZYX", a[:, ::-1]).as_matrix()  # yaw, pitch, roll of FRD in NED
    v = velocity_from_positions(tc, p)
    said = [f"ground truth: motion capture relayed to the FC (extPos mm NED, extAtt mrad ZYX), "
            f"{tc.size} updates kept (held values between them dropped, median "
            f"{median_rate(tc):.1f} Hz); velocity from a {velocity_cutoff(tc):.1f} Hz "
            "smoothing spline through the positions (extVel not used)"]
    return (tc, p, ned_frd_to_enu_flu(R), v), said, notes


GPS_MIN_SATS = 5
"""A blackbox GPS frame with fewer satellites is not a fix (the frame has no fix type)."""
GPS_MIN_PERIOD = 0.05
"""s: G frames closer than this to the last kept one are dropped (receivers give ≤ 20 Hz)."""


def _gps(s) -> tuple[tuple | None, list[str]]:
    """GPS frames as (t s, p m ENU about the first fix, v m/s ENU) or None, and what was done:
    ``GPS_coord`` 1e-7°, ``GPS_altitude`` dm, ``GPS_speed`` cm/s, ``GPS_ground_course`` 0.1°;
    the frames carry no vertical speed, so it is the altitude's central difference."""
    names = list(s.gps_names)
    need = ("time", "GPS_numSat", "GPS_coord[0]", "GPS_coord[1]", "GPS_altitude", "GPS_speed",
            "GPS_ground_course")
    if not s.gps.size or not all(k in names for k in need):
        return None, []
    g = {k: s.gps[:, names.index(k)].astype(np.float64) for k in need}
    ok = g["GPS_numSat"] >= GPS_MIN_SATS
    t = g["time"][ok] * US_TO_S
    keep = np.zeros(t.size, bool)  # one frame per fix: a frame within GPS_MIN_PERIOD of the
    last = -np.inf  # kept one re-logs it (the G frame follows the main frames, not the fix)
    for k in range(t.size):
        if t[k] - last >= GPS_MIN_PERIOD:
            keep[k], last = True, t[k]
    if keep.sum() < 3:
        return None, []
    g = {k: x[np.flatnonzero(ok)[keep]] for k, x in g.items()}  # the fixes kept
    lat, lon = g["GPS_coord[0]"] * 1e-7, g["GPS_coord[1]"] * 1e-7
    alt = g["GPS_altitude"] * 0.1
    t = t[keep]
    spd = g["GPS_speed"] * 0.01
    course = g["GPS_ground_course"]
    course = np.where(course >= 32768, course - 65536, course)  # some firmware logs it signed
    crs = np.radians(course * 0.1)
    up = np.gradient(alt, t)
    v = np.column_stack([spd * np.sin(crs), spd * np.cos(crs), up])  # ENU
    p = geodetic_to_enu(lat, lon, alt, lat[0], lon[0], alt[0])
    said = (f"GPS from {t.size} blackbox G frames with ≥ {GPS_MIN_SATS} satellites: 1e-7° → "
            f"ENU about the first ({lat[0]:.5f}°, {lon[0]:.5f}°, {alt[0]:.1f} m, WGS84), "
            "altitude dm → m, speed cm/s and course 0.1° → horizontal velocity; vertical "
            "velocity not logged (the altitude's central differences shown, not fused)")
    return (t, p, v, False), [said]


RELAY_TOL = 0.1
"""m: GPS frames whose positions follow the relayed motion capture this closely (per axis, rms
after a scale and offset: Indiflight's relay scales east by cos(latitude)) are that motion
capture (Indiflight feeds it to its GPS input)."""


def _relays(gps: tuple, gt: tuple) -> bool:
    """Whether the GPS fixes (t, p, v, ...) are the motion capture (t, p, q, v) relayed: each
    axis an affine map of the mocap's to within :data:`RELAY_TOL`."""
    t, p = gps[0], gps[1]
    inside = (t >= gt[0][0]) & (t <= gt[0][-1])
    if inside.sum() < 3:
        return False
    for j in range(3):
        ref = np.interp(t[inside], gt[0], gt[1][:, j])
        A = np.column_stack([ref, np.ones(ref.size)])
        fit = A @ np.linalg.lstsq(A, p[inside, j], rcond=None)[0]
        if np.sqrt(np.mean((p[inside, j] - fit) ** 2)) >= RELAY_TOL:
            return False
    return True


def choose_session(sessions: list[Session], session: int | None, file: str
                   ) -> tuple[Session, str]:
    """The session to read (``session`` from 1, else the longest) and a sentence naming it and
    the others."""
    if session is None:
        chosen = max(sessions, key=lambda x: x.duration)
    elif not 1 <= session <= len(sessions):
        raise LogError(f"--session {session}: the file holds {len(sessions)} session(s) "
                       f"(1..{len(sessions)})", file=file)
    else:
        chosen = sessions[session - 1]
    others = ", ".join(f"{x.index} ({x.duration:.0f} s)" for x in sessions if x is not chosen)
    how = "--session" if session is not None else "the longest"
    said = f"session {chosen.index} of {len(sessions)} ({chosen.duration:.1f} s, {how})"
    return chosen, said + (f"; others: {others} (--session N)" if others else "")


def read_blackbox(path: str | Path, policy: GapPolicy | None = None,
                  session: int | None = None) -> FlightLog:
    """Read one session of a binary blackbox log (see the module docstring)."""
    from aeroio.readers.blackbox import read_sessions

    path = Path(path)
    file = str(path)
    sessions = [x for x in read_sessions(path) if x.main.shape[0] >= 2]
    if not sessions:
        raise LogError("no main frames in any session (empty or corrupt log)", file=file)
    s, said_session = choose_session(sessions, session, file)
    h = s.header
    t_us = s.column("time").astype(np.float64)
    t = t_us * US_TO_S
    gyro = _fields(s, "gyroADC[{}]", 3)
    acc_name, delay, said_lpf = _accelerometer(s.main_names, h, file)
    acc = _fields(s, acc_name + "[{}]", 3)
    if gyro is None or acc is None:
        raise LogError("session logs no gyroADC or accelerometer field (enable them in the "
                       "blackbox's fields)", file=file, stream="imu")
    g_scale, said_g = _gyro_scale(h, file)
    acc_1g, _ = _number(h, "acc_1G", DEFAULT_ACC_1G, file)
    n_motors = len([k for k in s.main_names if re.fullmatch(r"motor\[\d+\]", k)])
    conversions = [f"binary blackbox ({h.get('Firmware revision', 'unknown firmware')}), "
                   + said_session, f"time µs → s; {said_g}",
                   f"{acc_name} ÷ acc_1G {acc_1g:g} × {STANDARD_G} → m/s²; axes FLU as logged",
                   said_lpf]
    if s.corrupt:
        conversions.append(f"{s.corrupt} corrupt frames skipped (decoding resumed at the next "
                           "intra frame)")
    if not s.ended:
        conversions.append(f"session {s.index} has no end-of-log event: the log was cut off "
                           "(power lost in flight, or an incomplete copy); read to its last "
                           "whole frame")
    rotors, command = None, False
    omega = _fields(s, "omega[{}]", n_motors) if n_motors else None
    erpm = _fields(s, "eRPM[{}]", n_motors) if n_motors else None
    motor = _fields(s, "motor[{}]", n_motors) if n_motors else None
    if omega is not None:
        rotors = (t, np.abs(omega))
        conversions.append(f"rotor speeds from omega[0..{n_motors - 1}] (rad/s as logged)")
    elif erpm is not None:
        poles, said_p = _number(h, "motor_poles", DEFAULT_POLES, file)
        rotors = (t, erpm_to_rad_s(np.abs(erpm) * 100.0, poles))
        conversions.append(f"rotor speeds from eRPM[i]/100 × 100 / (poles/2) × 2π/60; {said_p}")
    elif motor is not None:
        (lo, hi), said_m = _motor_output(h, file)
        rotors, command = (t, command_fraction(motor, lo, hi)), True
        conversions.append(f"{NO_RPM}: {COMMANDS}; {said_m}")
    else:
        conversions.append(f"{NO_RPM}: IMU only")
    gt, said_gt, repairs = _mocap(s, t, file)
    conversions += said_gt
    policy = fc_policy(policy)
    if gt is not None:
        policy, said_gap = mocap_policy(policy)
        conversions += said_gap
    gps, said_gps = _gps(s)
    if gps is not None and gt is not None and _relays(gps, gt):
        said_gps = ["GPS frames left out: they hold the motion capture relayed as GPS (their "
                    f"positions follow extPos to within {RELAY_TOL * 100:.0f} cm per axis, east "
                    "scaled by cos(latitude)), not a receiver"]
        gps = None
    conversions += said_gps
    firmware = h.get("Firmware revision", "").split(" ")[0] or "blackbox"
    name = firmware + (f" ({h['Craft name']})" if h.get("Craft name") else "")
    log = build_log(file=file, name=path.stem, source="blackbox",
                    imu=(t, acc / acc_1g * STANDARD_G, gyro * g_scale), rotors=rotors,
                    command=command, gt=gt,
                    platform=Platform(name=name, n_motors=n_motors or None),
                    conversions=conversions, policy=policy, split=True,
                    sensors={"gps": gps} if gps is not None else None)
    return _undelay(log, delay).replace(repairs=(*repairs, *log.repairs))
