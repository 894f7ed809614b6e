"""aeroio's state → what an autopilot's estimator takes (``ODOMETRY``, optionally
``VISION_POSITION_ESTIMATE`` / ``VISION_SPEED_ESTIMATE``), and a flight log → what an autopilot
streams (for ``aeroio replay --mavlink``). Pure: states and logs in, pymavlink messages out.

Frames. aeroio's world is z-up with the heading of the start (x, y, z = "east, north, up" for
a local NED peer); its body is FLU. MAVLink's body is FRD. The local frame sent is

* ``ned`` (MAV_FRAME_LOCAL_NED, PX4 and the default): p_NED = N p with N = [[0,1,0],[1,0,0],
  [0,0,-1]] (aeroio's x → east, y → north);
* ``frd`` (MAV_FRAME_LOCAL_FRD, what ArduPilot accepts): x forward at the start, y right, z
  down: p_FRD = D p with D = diag(1, −1, −1).

With L the local frame's rotation from aeroio's world and R body FLU → world, the attitude sent
is L R D (body FRD → local), the velocity D Rᵀ v (body FRD, ``child_frame_id``
MAV_FRAME_BODY_FRD), the rates D (ω − b_g). Covariances are the filter's, carried through the
same maps to first order (the attitude error is aeroio's left, world-frame δθ: R = Exp(δθ) R̂,
so δ(Rᵀv) = R̂ᵀ δv + R̂ᵀ[v]× δθ); MAVLink's roll/pitch/yaw entries hold the attitude error
about the local axes. The rate covariance is the gyro bias's (the sensor's white noise is not in
the filter state).
"""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np
from scipy.spatial.transform import Rotation

from aeroio.errors import AeroioError
from aeroio.filter.kinds import NX
from aeroio.geometry import (
    FRD_TO_FLU,
    GAUSS_TO_UT,
    NED_TO_ENU,
    RPM_TO_RAD_S,
    enu_to_geodetic,
    matrix_to_quat,
    quat_to_matrix,
    skew,
)
from aeroio.log.types import FlightLog
from aeroio.realtime.events import (
    BaroEvent,
    GpsEvent,
    ImuEvent,
    MagEvent,
    RotorEvent,
    log_events,
)
from aeroio.realtime.mavlink.decode import (
    HIGHRES_ACC_GYR,
    HIGHRES_MAG,
    HIGHRES_PRESSURE_ALT,
    SERVO_CLOCK,
    UNKNOWN_U16,
)
from aeroio.realtime.mavlink.dialect import MAVLink_esc_status_message, mavlink
from aeroio.realtime.mavlink.options import Stack

LOCAL_FROM_WORLD = {"ned": NED_TO_ENU.T, "frd": FRD_TO_FLU.T}
"""Rotation of each local frame from aeroio's world frame (see the module docstring)."""
MAV_FRAME = {"ned": mavlink.MAV_FRAME_LOCAL_NED, "frd": mavlink.MAV_FRAME_LOCAL_FRD}
FLU_TO_FRD = FRD_TO_FLU.T
_TRIU = np.triu_indices(6)  # MAVLink's 21 covariance entries: the upper triangle, by rows


def _pose_covariance(P: np.ndarray, L: np.ndarray) -> list[float]:
    """MAVLink's 21 pose-covariance entries (x, y, z, roll, pitch, yaw) of the filter's P:
    position and attitude error, both in the local axes ``L``."""
    J = np.zeros((6, NX))
    J[0:3, 6:9] = J[3:6, 0:3] = L
    return (J @ P @ J.T)[_TRIU].tolist()


def odometry_message(state, usec: int, gyr: np.ndarray, frame: str, reset_counter: int,
                     quality: int):
    """MAVLink ``ODOMETRY`` of a :class:`~aeroio.realtime.odometry.State` valid at ``usec``
    (µs, the autopilot's IMU clock); ``gyr`` (3,) rad/s body FLU, the newest gyro sample;
    ``frame`` "ned" or "frd"; ``quality`` 0..100 (−1: failed)."""
    L = LOCAL_FROM_WORLD[frame]
    R = quat_to_matrix(state.q)
    x, y, z = L @ state.p
    qx, qy, qz, qw = matrix_to_quat(L @ R @ FRD_TO_FLU)
    vb = FLU_TO_FRD @ R.T @ state.v
    wb = FLU_TO_FRD @ (np.asarray(gyr, float) - state.bg)
    vel = np.zeros((6, NX))
    vel[0:3, 3:6] = FLU_TO_FRD @ R.T
    vel[0:3, 0:3] = FLU_TO_FRD @ R.T @ skew(state.v)
    vel[3:6, 12:15] = -FLU_TO_FRD
    P = state.P
    return mavlink.MAVLink_odometry_message(
        int(usec), MAV_FRAME[frame], mavlink.MAV_FRAME_BODY_FRD, x, y, z, [qw, qx, qy, qz],
        vb[0], vb[1], vb[2], wb[0], wb[1], wb[2], _pose_covariance(P, L),
        (vel @ P @ vel.T)[_TRIU].tolist(), reset_counter % 256,
        mavlink.MAV_ESTIMATOR_TYPE_VIO, int(quality))


def vision_messages(state, usec: int, frame: str, reset_counter: int) -> list:
    """``VISION_POSITION_ESTIMATE`` and ``VISION_SPEED_ESTIMATE`` of ``state`` for autopilots
    without ``ODOMETRY`` support: position, roll/pitch/yaw (ZYX Euler of body FRD → local) and
    the local-frame velocity, with their covariances, in the same local frame."""
    L = LOCAL_FROM_WORLD[frame]
    R = quat_to_matrix(state.q)
    yaw, pitch, roll = Rotation.from_matrix(L @ R @ FRD_TO_FLU).as_euler("ZYX")
    x, y, z = L @ state.p
    P = state.P
    pos = mavlink.MAVLink_vision_position_estimate_message(
        int(usec), x, y, z, roll, pitch, yaw, _pose_covariance(P, L), reset_counter % 256)
    vx, vy, vz = L @ state.v
    cv = L @ P[3:6, 3:6] @ L.T
    speed = mavlink.MAVLink_vision_speed_estimate_message(
        int(usec), vx, vy, vz, cv.ravel().tolist(), reset_counter % 256)
    return [pos, speed]


# --------------------------------------------------------------------- the autopilot's side
def _usec(t: float, log: FlightLog) -> int:
    if t < 0:
        raise AeroioError(f"{log.origin or log.name}: times before 0 s ({t:.3f} s) have no "
                          "MAVLink time_usec")
    return round(t * 1e6)


def _imu_message(ev: ImuEvent, log: FlightLog, mag: np.ndarray | None = None,
                 height: float | None = None):
    """``HIGHRES_IMU`` of one IMU sample, with a magnetometer sample (3,) µT FLU and a
    barometric height m when new ones came since the last (``fields_updated`` says which)."""
    a, g = FLU_TO_FRD @ ev.acc, FLU_TO_FRD @ ev.gyr
    m = np.zeros(3) if mag is None else FLU_TO_FRD @ mag / GAUSS_TO_UT
    bits = HIGHRES_ACC_GYR | (HIGHRES_MAG if mag is not None else 0) | (
        HIGHRES_PRESSURE_ALT if height is not None else 0)
    return mavlink.MAVLink_highres_imu_message(
        _usec(ev.t, log), a[0], a[1], a[2], g[0], g[1], g[2], m[0], m[1], m[2], 0.0, 0.0,
        0.0 if height is None else height, 0.0, bits, 0)


GPS_ORIGIN = (47.3977, 8.5456, 488.0)
"""WGS84 point a replayed log's GPS positions (m ENU about their first fix) are sent about."""


def _gps_message(ev: GpsEvent, log: FlightLog):
    """``GPS_RAW_INT`` of one fix (the vertical velocity is not in the message)."""
    lat, lon, alt = (x[0] for x in enu_to_geodetic(ev.p[None], *GPS_ORIGIN))
    speed = float(np.hypot(ev.v[0], ev.v[1]))
    cog = float(np.degrees(np.arctan2(ev.v[0], ev.v[1])) % 360.0)
    return mavlink.MAVLink_gps_raw_int_message(
        _usec(ev.t, log), 3, round(lat * 1e7), round(lon * 1e7), round(alt * 1e3), 100, 150,
        min(round(speed * 100), UNKNOWN_U16 - 1), round(cog * 100) % 36000, 12)


def _rotor_messages(t: float, values: np.ndarray, log: FlightLog, stack: Stack,
                    pwm: tuple[float, float], count: int) -> list:
    usec = _usec(t, log)
    n = values.size
    groups = [np.pad(values[i:i + 4], (0, max(0, 4 - values[i:i + 4].size)))
              for i in range(0, n, 4)]
    assert log.rotors is not None
    if log.rotors.command:  # PWM µs of the fractions
        pwm_us = pwm[0] + np.clip(values, 0.0, 1.0) * (pwm[1] - pwm[0])
        if stack == Stack.px4:
            out = np.zeros(32)
            out[:n] = pwm_us
            return [mavlink.MAVLink_actuator_output_status_message(usec, (1 << n) - 1,
                                                                  out.tolist())]
        servo = np.zeros(16, dtype=int)
        servo[:n] = np.round(pwm_us)
        return [mavlink.MAVLink_servo_output_raw_message(usec % SERVO_CLOCK, 0,
                                                         *servo.tolist())]
    rpm = [np.round(gr / RPM_TO_RAD_S) for gr in groups]
    zeros = [0] * 4
    if stack == Stack.px4:
        return [MAVLink_esc_status_message(4 * i, usec, r.astype(int).tolist(), [0.0] * 4,
                                           [0.0] * 4) for i, r in enumerate(rpm)]
    kinds = (mavlink.MAVLink_esc_telemetry_1_to_4_message,
             mavlink.MAVLink_esc_telemetry_5_to_8_message)
    return [kinds[i](zeros, zeros, zeros, zeros, np.clip(r, 0, 65535).astype(int).tolist(),
                     [count % 65536] * 4) for i, r in enumerate(rpm[:2])]


def autopilot_messages(log: FlightLog, stack: Stack = Stack.px4,
                       pwm_range: tuple[float, float] = (1000.0, 2000.0)
                       ) -> Iterator[tuple[float, object]]:
    """(log time s, message) of ``log`` as an autopilot streams it, in feeding order
    (:func:`~aeroio.realtime.events.log_events`): ``HIGHRES_IMU`` per IMU sample (body FRD),
    the rotor stream in ``stack``'s messages (speeds as ESC telemetry, commands as PWM over
    ``pwm_range`` µs), and a ``HEARTBEAT`` every second of log time. The log's magnetometer and
    barometer ride in the next ``HIGHRES_IMU`` after each of their samples (so they arrive
    stamped with its time, up to one IMU period late), its GPS fixes as ``GPS_RAW_INT``."""
    if log.rotors is not None and log.rotors.n_motors > (8 if stack == Stack.ardupilot
                                                         or log.rotors.command else 64):
        raise AeroioError(f"{log.origin or log.name}: {log.rotors.n_motors} motors do not fit "
                          f"{stack.value}'s messages")
    autopilot = (mavlink.MAV_AUTOPILOT_PX4 if stack == Stack.px4
                 else mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA)
    next_beat, count = -np.inf, 0
    mag: np.ndarray | None = None
    height: float | None = None
    for ev in log_events(log):
        if ev.t >= next_beat:
            next_beat = ev.t + 1.0
            yield ev.t, mavlink.MAVLink_heartbeat_message(
                mavlink.MAV_TYPE_QUADROTOR, autopilot, 0, 0, mavlink.MAV_STATE_ACTIVE, 3)
        if isinstance(ev, ImuEvent):
            yield ev.t, _imu_message(ev, log, mag, height)
            mag = height = None
            continue
        if isinstance(ev, MagEvent):
            mag = ev.field
            continue
        if isinstance(ev, BaroEvent):
            height = ev.height
            continue
        if isinstance(ev, GpsEvent):
            yield ev.t, _gps_message(ev, log)
            continue
        assert isinstance(ev, RotorEvent)
        count += 1
        for m in _rotor_messages(ev.t, ev.speed, log, stack, pwm_range, count):
            yield ev.t, m
