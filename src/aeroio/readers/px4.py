"""PX4 ULog (``.ulg``) with pyulog.

Publisher conventions → aeroio: timestamps are µs since boot (→ s); the body frame is
forward-right-down (FRD → FLU: y, z negated); the local frame is north-east-down (NED → ENU: x, y
swapped, z negated); quaternions ``q[0..3]`` are **w,x,y,z** FRD→NED.

* IMU: the fastest of ``sensor_combined`` (gyro_rad, accelerometer_m_s2 at
  timestamp + accelerometer_timestamp_relative), ``sensor_accel`` + ``sensor_gyro`` and
  ``vehicle_imu`` (delta_velocity / delta_velocity_dt, delta_angle / delta_angle_dt).
* Rotor speeds: ``esc_status`` ``esc[i].esc_rpm`` (|RPM| × 2π/60 → rad/s) for the slots below
  ``esc_count`` that ever report a speed. PX4 logs this topic at a few Hz by default; gaps up to
  2.5 of its nominal periods are bridged (noted), and ``aeroio inspect`` flags the rate.
* Without speeds, the motor commands (``Rotors.command``): ``actuator_motors`` ``control[i]``
  (0..1; NaN for a disarmed or unused motor → 0), else ``actuator_outputs`` instance 0
  ``output[i]`` PWM µs over ``PWM_MAIN_MINi``..``PWM_MAIN_MAXi`` (else ``PWM_MAIN_MIN``/``MAX``,
  else 1000..2000), for the leading channels that share a stopped value and move.
* Reference (``gt``): ``vehicle_local_position_groundtruth`` + ``vehicle_attitude_groundtruth``
  (the simulator's truth) when present, else PX4's own estimate ``vehicle_local_position`` +
  ``vehicle_attitude`` (format ``px4``); with format ``px4-gps``, the GPS velocity
  (``sensor_gps`` or ``vehicle_gps_position``, vel_n/e/d_m_s) with the estimate's attitude and
  position. Either is stated in the log's conversions: it is not motion capture.
* Aiding sensors: magnetometer ``vehicle_magnetometer`` ``magnetometer_ga`` (PX4's calibrated
  field, gauss × 100 → µT, FRD → FLU); barometer ``vehicle_air_data`` ``baro_alt_meter`` (m
  AMSL); GPS ``vehicle_gps_position`` or ``sensor_gps`` (the one logged faster), fixes with
  ``fix_type`` ≥ 3: latitude/longitude/altitude (``lat``/``lon`` 1e-7°, ``alt`` mm in older
  logs) → east-north-up about the first fix (WGS84), ``vel_n/e/d_m_s`` NED → ENU.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from aeroio.errors import LogError
from aeroio.geometry import (
    GAUSS_TO_UT,
    RPM_TO_RAD_S,
    US_TO_S,
    geodetic_to_enu,
    interp_vectors,
    median_interval,
    median_rate,
    slerp_quaternions,
)
from aeroio.log.clean import GapPolicy
from aeroio.log.types import FlightLog, Platform
from aeroio.readers.base import (
    SLOW_PERIODS,
    build_log,
    command_fraction,
    fc_policy,
    frd_to_flu,
    motor_columns,
    ned_frd_quat_to_enu_flu,
    ned_to_enu,
    require_imu_rate,
    slow_stream_policy,
    unit_quaternions,
)


def _topics(path: Path):
    try:
        from pyulog import ULog
    except ImportError:  # pragma: no cover - a declared dependency
        raise LogError("reading PX4 logs needs pyulog (pip install pyulog)", file=str(path)) \
            from None
    if not path.exists():
        raise LogError("file not found", file=str(path))
    import contextlib
    import io

    try:  # pyulog prints what it finds corrupt: aeroio says it once, in its own words
        with contextlib.redirect_stdout(io.StringIO()):
            ulog = ULog(str(path))
    except Exception as e:  # pyulog raises bare exceptions on corrupt or truncated files
        raise LogError(f"not a readable ULog file ({type(e).__name__}: {e})", file=str(path)) \
            from None
    out: dict[str, dict[str, np.ndarray]] = {}
    for d in sorted(ulog.data_list, key=lambda d: d.multi_id, reverse=True):
        out[d.name] = d.data  # instance 0 wins
    return ulog, out


def _time(topic: dict[str, np.ndarray]) -> np.ndarray:
    t = topic.get("timestamp_sample")
    if t is None or not np.all(t > 0):
        t = topic["timestamp"]
    return np.asarray(t, dtype=np.float64) * US_TO_S


def _fields(topic: dict[str, np.ndarray], names) -> np.ndarray:
    """Columns ``names`` of a topic as one (N, k) float64 array."""
    return np.stack([np.asarray(topic[k], dtype=np.float64) for k in names], axis=1)


def _vec(topic: dict[str, np.ndarray], fmt: str) -> np.ndarray:
    return _fields(topic, [fmt.format(i) for i in range(3)])


def _imu(topics: dict, file: str) -> tuple[np.ndarray, np.ndarray, np.ndarray, str]:
    """(t s, acc m/s² FRD, gyr rad/s FRD, which topic) from the fastest IMU topic logged."""
    cands = []
    if "sensor_combined" in topics:
        sc = topics["sensor_combined"]
        t = sc["timestamp"].astype(np.float64) * US_TO_S
        acc = _vec(sc, "accelerometer_m_s2[{}]")
        t_acc = t + sc["accelerometer_timestamp_relative"].astype(np.float64) * US_TO_S
        if np.any(t_acc != t):  # accelerometer samples onto the gyroscope's times
            acc = interp_vectors(t, t_acc, acc)
        cands.append((t, acc, _vec(sc, "gyro_rad[{}]"), "sensor_combined"))
    if "sensor_accel" in topics and "sensor_gyro" in topics:
        a, g = topics["sensor_accel"], topics["sensor_gyro"]
        t = _time(g)
        cands.append((t, interp_vectors(t, _time(a), _fields(a, "xyz")), _fields(g, "xyz"),
                      "sensor_accel + sensor_gyro"))
    if "vehicle_imu" in topics:
        v = topics["vehicle_imu"]
        dt_v = np.asarray(v["delta_velocity_dt"], np.float64)[:, None] * US_TO_S
        dt_a = np.asarray(v["delta_angle_dt"], np.float64)[:, None] * US_TO_S
        if np.all(dt_v > 0) and np.all(dt_a > 0):
            cands.append((_time(v), _vec(v, "delta_velocity[{}]") / dt_v,
                          _vec(v, "delta_angle[{}]") / dt_a, "vehicle_imu"))
    cands = [c for c in cands if c[0].size >= 2]
    if not cands:
        raise LogError("no IMU topic (sensor_combined, sensor_accel + sensor_gyro, vehicle_imu)",
                       file=file, stream="imu")
    return max(cands, key=lambda c: c[0].size / max(c[0][-1] - c[0][0], 1e-9))


def _rotors(topics: dict, file: str) -> tuple[np.ndarray, np.ndarray, list[int]] | None:
    """(t s, |ω| rad/s of the live ESC slots, their indices), or None without esc_status."""
    esc = topics.get("esc_status")
    if esc is None or esc["timestamp"].size < 2:
        return None
    count = int(np.max(esc["esc_count"]))
    slots = [i for i in range(count) if f"esc[{i}].esc_rpm" in esc
             and np.any(esc[f"esc[{i}].esc_rpm"] != 0)]
    if not slots:
        raise LogError(f"esc_status reports {count} ESCs but none ever gives a speed (no RPM "
                       "telemetry: enable DShot telemetry or the ESC's feedback)", file=file,
                       stream="esc_status")
    rpm = np.stack([np.abs(esc[f"esc[{i}].esc_rpm"].astype(np.float64)) for i in slots], axis=1)
    return esc["timestamp"].astype(np.float64) * US_TO_S, rpm * RPM_TO_RAD_S, slots


def _pwm_range(params: dict, i: int) -> tuple[float, float]:
    """PWM µs of a stopped and a full motor on main output ``i`` (0-based) from the log's
    parameters."""
    out = []
    for key, default in (("MIN", 1000.0), ("MAX", 2000.0)):
        v = params.get(f"PWM_MAIN_{key}{i + 1}", -1)
        v = v if v > 0 else params.get(f"PWM_MAIN_{key}", -1)
        out.append(float(v) if v > 0 else default)
    return out[0], out[1]


def _commands(topics: dict, params: dict) -> tuple[np.ndarray, np.ndarray, str] | None:
    """(t s, motor commands (M, n) 0..1, where from) or None without a motor-output topic."""
    am = topics.get("actuator_motors")
    if am is not None and am["timestamp"].size >= 2:
        cols = [k for k in (f"control[{i}]" for i in range(16))
                if k in am and np.any(np.isfinite(am[k]))]
        if cols:
            x = np.nan_to_num(_fields(am, cols), nan=0.0)
            return _time(am), np.clip(x, 0.0, 1.0), (
                f"actuator_motors control[0..{len(cols) - 1}] (0..1; NaN → 0)")
    ao = topics.get("actuator_outputs")
    if ao is None or ao["timestamp"].size < 2:
        return None
    x = _fields(ao, [k for k in (f"output[{i}]" for i in range(16)) if k in ao])
    n = motor_columns(x)
    if n == 0:
        return None
    lo, hi = np.array([_pwm_range(params, i) for i in range(n)]).T
    return _time(ao), command_fraction(x[:, :n], lo, hi), (
        f"actuator_outputs output[0..{n - 1}] PWM µs over {lo.min():g}..{hi.max():g} → 0..1")


def _reference(topics: dict, file: str, gps: bool) -> tuple[tuple, str]:
    """(t, p ENU, q x,y,z,w FLU→ENU, v ENU) and what it is, in words."""
    truth = ("vehicle_local_position_groundtruth" in topics
             and "vehicle_attitude_groundtruth" in topics and not gps)
    pos_name = "vehicle_local_position" + ("_groundtruth" if truth else "")
    att_name = "vehicle_attitude" + ("_groundtruth" if truth else "")
    if pos_name not in topics or att_name not in topics:
        raise LogError(f"no reference trajectory ({pos_name} and {att_name})", file=file,
                       stream="gt")
    lp, att = topics[pos_name], topics[att_name]
    t_att = _time(att)
    q_wxyz = unit_quaternions(_fields(att, [f"q[{i}]" for i in range(4)]), file=file,
                              stream=f"{att_name}.q")
    q = ned_frd_quat_to_enu_flu(q_wxyz)
    t = _time(lp)
    p = ned_to_enu(_fields(lp, "xyz"))
    v = ned_to_enu(_fields(lp, ("vx", "vy", "vz")))
    what = ("the simulator's truth (vehicle_local_position_groundtruth, "
            "vehicle_attitude_groundtruth)" if truth else
            "PX4's own estimate (vehicle_local_position, vehicle_attitude), not motion capture")
    if gps:
        names = [n for n in ("sensor_gps", "vehicle_gps_position")
                 if n in topics and "vel_n_m_s" in topics[n] and topics[n]["timestamp"].size > 1]
        if not names:
            raise LogError("no GPS velocity (sensor_gps or vehicle_gps_position with "
                           "vel_n_m_s)", file=file, stream="gt")
        name = max(names, key=lambda n: topics[n]["timestamp"].size)  # the faster one
        g = topics[name]
        ok = np.asarray(g.get("vel_ned_valid", np.ones(g["timestamp"].size)), bool)
        t_g = _time(g)[ok]
        v_g = ned_to_enu(_fields(g, ("vel_n_m_s", "vel_e_m_s", "vel_d_m_s"))[ok])
        inside = (t_g >= max(t[0], t_att[0])) & (t_g <= min(t[-1], t_att[-1]))
        t_g, v_g = t_g[inside], v_g[inside]
        if t_g.size < 2:
            raise LogError("fewer than two valid GPS velocity samples inside the estimate's "
                           "span", file=file, stream=name)
        return ((t_g, interp_vectors(t_g, t, p), slerp_quaternions(t_g, t_att, q), v_g),
                f"GPS velocity ({name}, NED → ENU) with PX4's attitude and position: not motion "
                "capture")
    inside = (t >= t_att[0]) & (t <= t_att[-1])
    t, p, v = t[inside], p[inside], v[inside]
    if t.size < 2:
        raise LogError(f"{pos_name} and {att_name} do not overlap in time", file=file,
                       stream="gt")
    return (t, p, slerp_quaternions(t, t_att, q), v), f"reference: {what}"


def _sensors(topics: dict) -> tuple[dict[str, tuple], list[str]]:
    """The aiding sensors the log has (module docstring) and what was done to them."""
    out: dict[str, tuple] = {}
    said = []
    m = topics.get("vehicle_magnetometer")
    if m is not None and "magnetometer_ga[0]" in m and m["timestamp"].size > 1:
        out["mag"] = (_time(m), frd_to_flu(_vec(m, "magnetometer_ga[{}]") * GAUSS_TO_UT))
        said.append("magnetometer from vehicle_magnetometer: gauss → µT, FRD → FLU")
    a = topics.get("vehicle_air_data")
    if a is not None and "baro_alt_meter" in a and a["timestamp"].size > 1:
        out["baro"] = (_time(a), np.asarray(a["baro_alt_meter"], np.float64))
        said.append("barometric height from vehicle_air_data.baro_alt_meter (m AMSL)")
    names = [n for n in ("vehicle_gps_position", "sensor_gps")
             if n in topics and "vel_n_m_s" in topics[n] and topics[n]["timestamp"].size > 1]
    if names:
        name = max(names, key=lambda n: topics[n]["timestamp"].size)
        g = topics[name]
        ok = np.asarray(g.get("fix_type", np.full(g["timestamp"].size, 3)), int) >= 3
        if "vel_ned_valid" in g:
            ok &= np.asarray(g["vel_ned_valid"], bool)
        if "latitude_deg" in g:
            lat, lon, alt = (np.asarray(g[k], np.float64) for k in
                             ("latitude_deg", "longitude_deg", "altitude_msl_m"))
        else:
            lat, lon = (np.asarray(g[k], np.float64) * 1e-7 for k in ("lat", "lon"))
            alt = np.asarray(g["alt"], np.float64) * 1e-3
        if ok.sum() > 1:
            f = np.flatnonzero(ok)
            p = geodetic_to_enu(lat[f], lon[f], alt[f], lat[f[0]], lon[f[0]], alt[f[0]])
            v = ned_to_enu(_fields(g, ("vel_n_m_s", "vel_e_m_s", "vel_d_m_s"))[f])
            out["gps"] = (np.asarray(g["timestamp"], np.float64)[f] * US_TO_S, p, v)
            said.append(f"GPS from {name}: {f.size} fixes with fix_type ≥ 3, WGS84 → ENU about "
                        f"the first ({lat[f[0]]:.5f}°, {lon[f[0]]:.5f}°, {alt[f[0]]:.1f} m), "
                        "velocity NED → ENU")
    return out, said



def read_px4(path: str | Path, policy: GapPolicy | None = None, *, gps: bool = False
             ) -> FlightLog:
    """Read a PX4 ``.ulg`` file (see the module docstring); ``gps``: the GPS velocity is the
    reference instead of the estimate."""
    path = Path(path)
    file = str(path)
    ulog, topics = _topics(path)
    corrupt = ulog.file_corruption
    try:
        t, acc, gyr, imu_topic = _imu(topics, file)
    except LogError as e:
        if corrupt:
            raise LogError(f"{e.problem} (the file is corrupt or cut off: pyulog read "
                           f"{len(topics)} topics before the damage)", file=file,
                           stream="imu") from None
        raise
    require_imu_rate(t, file=file, how="log it at full rate: set SDLOG_PROFILE to include "
                     "'high rate' (bit 2) or 'system identification' (bit 4)")
    policy = fc_policy(policy)
    conversions = [f"IMU from {imu_topic}: µs → s; body FRD → FLU (y, z negated)"]
    if corrupt:
        conversions.append("pyulog found the file corrupt or cut off: read what is intact "
                           "(the messages after a damaged one up to the next sync marker are "
                           "lost)")
    rot = _rotors(topics, file)
    rotors, command = None, False
    cmd = None if rot is not None else _commands(topics, ulog.initial_parameters)
    if cmd is not None:
        t_c, u, said = cmd
        command = True
        conversions.append(f"no rotor speeds (esc_status): motor commands from {said}, logged "
                           f"at {median_rate(t_c):.1f} Hz")
        policy = slow_stream_policy(policy, "rotors", t_c)
        rotors = (t_c, u)
    elif rot is not None:
        t_r, speed, slots = rot
        period = median_interval(t_r)
        conversions.append(f"rotor speeds from esc_status slots {slots}: |esc_rpm| × 2π/60 → "
                           f"rad/s, logged at {1 / period:.1f} Hz")
        slow = slow_stream_policy(policy, "rotors", t_r)
        if slow != policy:
            conversions.append(f"rotor gaps up to {slow.rotors * 1e3:.0f} ms bridged "
                               f"({SLOW_PERIODS} periods of the slow esc_status log)")
        policy = slow
        rotors = (t_r, speed)
    gt, what = _reference(topics, file, gps)
    conversions.append(what + "; local frame NED → ENU, attitude w,x,y,z FRD→NED → x,y,z,w "
                       "FLU→ENU")
    policy = slow_stream_policy(policy, "gt", gt[0])
    sensors, aided = _sensors(topics)
    conversions += aided
    name = path.stem
    return build_log(file=file, name=name, source="px4-gps" if gps else "px4",
                     imu=(t, frd_to_flu(acc), frd_to_flu(gyr)), rotors=rotors,
                     command=command, gt=gt,
                     platform=Platform(name=ulog.msg_info_dict.get("sys_name", "PX4"),
                                       n_motors=None if rotors is None else rotors[1].shape[1]),
                     conversions=conversions, policy=policy, split=True, sensors=sensors)


def read_px4_gps(path: str | Path, policy: GapPolicy | None = None) -> FlightLog:
    """:func:`read_px4` with the GPS velocity as the reference (format ``px4-gps``)."""
    return read_px4(path, policy, gps=True)
