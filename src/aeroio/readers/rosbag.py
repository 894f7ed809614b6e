"""ROS 1 bags and ROS 2 bags (MCAP or SQLite) through ``rosbags`` (pure Python, no ROS install).

Two layouts are recognised by their topics:

* **AI-IO dataset** (ROS 2 MCAP): ``/mavros/imu/data`` (sensor_msgs/Imu, MAVROS publishes it in the
  ROS body convention FLU, specific force +g on z at hover), ``/odom/global`` (nav_msgs/Odometry,
  motion-capture pose in a z-up world) and ``/mavros/esc`` (mavros_msgs/ESCStatus, per-motor
  mechanical RPM with a header stamp per motor); and where recorded, MAVROS's aiding sensors:
  ``/mavros/imu/mag`` (sensor_msgs/MagneticField, T, body FLU → µT),
  ``/mavros/imu/static_pressure`` (sensor_msgs/FluidPressure, Pa → m by the standard
  atmosphere), ``/mavros/global_position/raw/fix`` (sensor_msgs/NavSatFix, fixes with a status
  ≥ 0 → ENU about the first, WGS84) with ``/mavros/global_position/raw/gps_vel``
  (geometry_msgs/TwistStamped, ENU m/s, interpolated at each fix).
* **Blackbird raw** (ROS 1): ``/blackbird/imu`` (sensor_msgs/Imu in the forward-right-down IMU
  frame, as in the processed Blackbird data), ``/blackbird/rotor_rpm`` (blackbird/MotorRPM,
  per-motor RPM with a sample stamp per motor) and optionally ``/blackbird/state``
  (geometry_msgs/PoseStamped, pose of the IMU frame; velocity by finite differences).

Conventions checked rather than copied: every motor keeps its own timestamp (the AI-IO reference
code stamps all four with motor 0's) and is interpolated onto the packet time; the odometry twist
is ROS's child (body) frame by the message definition, but the AI-IO reference code treats it as
world-frame, so the reader compares both readings with the finite-difference velocity of the pose
and uses the one that agrees (recorded in ``conversions``).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from aeroio.errors import LogError
from aeroio.geometry import (
    NS_TO_S,
    RPM_TO_RAD_S,
    TESLA_TO_UT,
    geodetic_to_enu,
    interp_vectors,
    pressure_altitude,
)
from aeroio.log.clean import GapPolicy
from aeroio.log.types import FlightLog, Platform
from aeroio.readers.base import build_log, require, unit_quaternions
from aeroio.readers.blackbird import PLATFORM as BLACKBIRD
from aeroio.readers.blackbird import R_BODY_IMU

ESC_ITEM_MSG = """std_msgs/Header header
int32 rpm
float32 voltage
float32 current
"""
ESC_STATUS_MSG = """std_msgs/Header header
mavros_msgs/ESCStatusItem[] esc_status
"""
MOTOR_RPM_MSG = """std_msgs/Header header
time[] sample_stamp
float32[] rpm
"""
AIIO_TOPICS = {"imu": "/mavros/imu/data", "odom": "/odom/global", "esc": "/mavros/esc"}
MAVROS_SENSORS = {"mag": "/mavros/imu/mag", "baro": "/mavros/imu/static_pressure",
                  "fix": "/mavros/global_position/raw/fix",
                  "gps_vel": "/mavros/global_position/raw/gps_vel"}
BLACKBIRD_TOPICS = {"imu": "/blackbird/imu", "rpm": "/blackbird/rotor_rpm",
                    "state": "/blackbird/state"}
AIIO_PLATFORM = Platform(name="AI-IO 5-inch (SpeedyBee Bee35)", mass=None, n_motors=4)


def typestore(ros1: bool):
    """A rosbags typestore with the custom message types of both layouts registered."""
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    store = get_typestore(Stores.ROS1_NOETIC if ros1 else Stores.ROS2_HUMBLE)
    types = {}
    types.update(get_types_from_msg(ESC_ITEM_MSG, "mavros_msgs/msg/ESCStatusItem"))
    types.update(get_types_from_msg(ESC_STATUS_MSG, "mavros_msgs/msg/ESCStatus"))
    types.update(get_types_from_msg(MOTOR_RPM_MSG, "blackbird/msg/MotorRPM"))
    store.register(types)
    return store


def _stamp(s) -> float:
    return float(s.sec) + NS_TO_S * float(s.nanosec)


def _vec(v) -> list[float]:
    return [v.x, v.y, v.z]


def _collect(path: Path) -> dict[str, list]:
    """All messages of the known topics, deserialised, by topic."""
    from rosbags.highlevel import AnyReader

    ros1 = path.suffix == ".bag"
    try:
        reader = AnyReader([path], default_typestore=typestore(ros1))
        reader.open()
    except Exception as e:  # rosbags raises its own types for broken bags
        raise LogError(f"not a readable ROS bag (truncated or wrong format): {e}",
                       file=str(path)) from None
    wanted = set(AIIO_TOPICS.values()) | set(BLACKBIRD_TOPICS.values()) | set(
        MAVROS_SENSORS.values())
    out: dict[str, list] = {}
    try:
        conns = [c for c in reader.connections if c.topic in wanted]
        for conn, _, raw in reader.messages(connections=conns):
            out.setdefault(conn.topic, []).append(reader.deserialize(raw, conn.msgtype))
    except Exception as e:
        raise LogError(f"unreadable message (truncated bag?): {e}", file=str(path)) from None
    finally:
        reader.close()
    return out


def _imu_arrays(msgs: list, file: str, topic: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    require(len(msgs) >= 2, "fewer than 2 messages", file=file, stream=topic)
    t = np.array([_stamp(m.header.stamp) for m in msgs])
    acc = np.array([_vec(m.linear_acceleration) for m in msgs])
    gyr = np.array([_vec(m.angular_velocity) for m in msgs])
    return t, acc, gyr


def _per_motor(stamps: np.ndarray, rpm: np.ndarray, t_packet: np.ndarray) -> np.ndarray:
    """Interpolate each motor's own (stamp, rpm) series onto the packet times → (M, n) RPM."""
    out = np.empty((t_packet.size, rpm.shape[1]))
    for j in range(rpm.shape[1]):
        order = np.argsort(stamps[:, j], kind="stable")
        out[:, j] = np.interp(t_packet, stamps[order, j], rpm[order, j])
    return out


def _twist_frame(t: np.ndarray, p: np.ndarray, q: np.ndarray, twist: np.ndarray
                 ) -> tuple[np.ndarray, str]:
    """World velocity from an odometry twist, choosing body or world reading by agreement with
    the finite-difference velocity of the pose."""
    v_fd = np.gradient(p, t, axis=0)
    as_body = Rotation.from_quat(q).apply(twist)  # q checked by the caller
    err_body = np.sqrt(np.mean((as_body - v_fd) ** 2))
    err_world = np.sqrt(np.mean((twist - v_fd) ** 2))
    if err_world < err_body:
        return twist, (f"odometry twist read as world-frame (RMS {err_world:.3f} m/s vs "
                       f"{err_body:.3f} m/s as body-frame against pose differences)")
    return as_body, (f"odometry twist read as body (child) frame and rotated to world (RMS "
                     f"{err_body:.3f} m/s vs {err_world:.3f} m/s as world-frame)")


def _mavros_sensors(msgs: dict[str, list]) -> tuple[dict[str, tuple], list[str]]:
    """The aiding sensors MAVROS recorded (module docstring) and what was done to them."""
    out: dict[str, tuple] = {}
    said = []
    mag = msgs.get(MAVROS_SENSORS["mag"], [])
    if len(mag) > 1:
        out["mag"] = (np.array([_stamp(m.header.stamp) for m in mag]),
                      np.array([_vec(m.magnetic_field) for m in mag]) * TESLA_TO_UT)
        said.append(f"magnetometer from {MAVROS_SENSORS['mag']}: T → µT, body FLU")
    baro = msgs.get(MAVROS_SENSORS["baro"], [])
    if len(baro) > 1:
        out["baro"] = (np.array([_stamp(m.header.stamp) for m in baro]),
                       pressure_altitude(np.array([m.fluid_pressure for m in baro]) / 100.0))
        said.append(f"barometric height from {MAVROS_SENSORS['baro']}: Pa → m (standard "
                    "atmosphere)")
    fix = [m for m in msgs.get(MAVROS_SENSORS["fix"], []) if m.status.status >= 0]
    vel = msgs.get(MAVROS_SENSORS["gps_vel"], [])
    if len(fix) > 1 and len(vel) > 1:
        t = np.array([_stamp(m.header.stamp) for m in fix])
        lla = np.array([[m.latitude, m.longitude, m.altitude] for m in fix])
        tv = np.array([_stamp(m.header.stamp) for m in vel])
        v = np.array([_vec(m.twist.linear) for m in vel])
        p = geodetic_to_enu(lla[:, 0], lla[:, 1], lla[:, 2], *lla[0])
        out["gps"] = (t, p, interp_vectors(t, tv, v))
        said.append(f"GPS from {MAVROS_SENSORS['fix']} ({len(fix)} fixes → ENU about the "
                    f"first, WGS84) and {MAVROS_SENSORS['gps_vel']} (ENU, at each fix)")
    return out, said


def _read_aiio(path: Path, msgs: dict[str, list], policy: GapPolicy | None) -> FlightLog:
    file = str(path)
    imu = _imu_arrays(msgs[AIIO_TOPICS["imu"]], file, AIIO_TOPICS["imu"])
    conversions = ["/mavros/imu/data taken as body FLU (MAVROS ROS convention)"]
    rotors = None
    esc = msgs.get(AIIO_TOPICS["esc"], [])
    if esc:
        n = len(esc[0].esc_status)
        bad = [i for i, m in enumerate(esc) if len(m.esc_status) != n]
        if bad:
            raise LogError(f"ESC message has {len(esc[bad[0]].esc_status)} motors, expected {n}",
                           file=file, stream=AIIO_TOPICS["esc"], index=bad[0])
        t_pkt = np.array([_stamp(m.header.stamp) for m in esc])
        stamps = np.array([[_stamp(s.header.stamp) for s in m.esc_status] for m in esc])
        rpm = np.array([[float(s.rpm) for s in m.esc_status] for m in esc])
        rotors = (t_pkt, np.abs(_per_motor(stamps, rpm, t_pkt)) * RPM_TO_RAD_S)
        conversions.append("ESC rpm (mechanical RPM) → rad/s; each motor interpolated from its "
                           "own stamp onto the packet time")
    gt = None
    odom = msgs.get(AIIO_TOPICS["odom"], [])
    if odom:
        t = np.array([_stamp(m.header.stamp) for m in odom])
        p = np.array([_vec(m.pose.pose.position) for m in odom])
        o = [m.pose.pose.orientation for m in odom]
        q = unit_quaternions(np.array([[a.x, a.y, a.z, a.w] for a in o]), file=file,
                             stream=AIIO_TOPICS["odom"])
        twist = np.array([_vec(m.twist.twist.linear) for m in odom])
        v, note = _twist_frame(t, p, q, twist)
        conversions.append(note)
        gt = (t, p, q, v)
    sensors, said = _mavros_sensors(msgs)
    return build_log(file=file, name=path.stem, source="aiio-bag", imu=imu, rotors=rotors,
                     gt=gt, platform=AIIO_PLATFORM, conversions=conversions + said,
                     policy=policy, sensors=sensors)


def _read_blackbird_bag(path: Path, msgs: dict[str, list], policy: GapPolicy | None
                        ) -> FlightLog:
    file = str(path)
    t, acc, gyr = _imu_arrays(msgs[BLACKBIRD_TOPICS["imu"]], file, BLACKBIRD_TOPICS["imu"])
    conversions = ["IMU forward-right-down → body FLU: acc and gyro multiplied by diag(1, -1, -1)"]
    rotors = None
    rpm_msgs = msgs.get(BLACKBIRD_TOPICS["rpm"], [])
    if rpm_msgs:
        t_pkt = np.array([_stamp(m.header.stamp) for m in rpm_msgs])
        stamps = np.array([[_stamp(s) for s in m.sample_stamp] for m in rpm_msgs])
        rpm = np.array([list(m.rpm) for m in rpm_msgs], dtype=np.float64)
        require(stamps.shape == rpm.shape, "sample_stamp and rpm lengths differ", file=file,
                stream=BLACKBIRD_TOPICS["rpm"])
        rotors = (t_pkt, np.abs(_per_motor(stamps, rpm, t_pkt)) * RPM_TO_RAD_S)
        conversions.append("MotorRPM rpm → rad/s; each motor interpolated from its own "
                           "sample_stamp onto the header stamp")
    gt = None
    state = msgs.get(BLACKBIRD_TOPICS["state"], [])
    if state:
        tg = np.array([_stamp(m.header.stamp) for m in state])
        p = np.array([_vec(m.pose.position) for m in state])
        q_imu = np.array([[m.pose.orientation.x, m.pose.orientation.y, m.pose.orientation.z,
                           m.pose.orientation.w] for m in state])
        q_imu = unit_quaternions(q_imu, file=file, stream=BLACKBIRD_TOPICS["state"])
        q = (Rotation.from_quat(q_imu) * Rotation.from_matrix(R_BODY_IMU.T)).as_quat()
        gt = (tg, p, q, np.gradient(p, tg, axis=0))
        conversions.append("/blackbird/state pose of the IMU frame → body attitude; velocity "
                           "by central differences of position")
    return build_log(file=file, name=path.stem, source="blackbird-bag",
                     imu=(t, acc @ R_BODY_IMU.T, gyr @ R_BODY_IMU.T), rotors=rotors, gt=gt,
                     platform=BLACKBIRD, conversions=conversions, policy=policy,
                     R_body_imu=R_BODY_IMU)


def read_rosbag(path: str | Path, policy: GapPolicy | None = None) -> FlightLog:
    """Read an AI-IO ROS 2 bag (MCAP file or bag folder) or a raw Blackbird ROS 1 ``.bag``."""
    path = Path(path)
    if not path.exists():
        raise LogError("file not found", file=str(path))
    msgs = _collect(path)
    if AIIO_TOPICS["imu"] in msgs:
        return _read_aiio(path, msgs, policy)
    if BLACKBIRD_TOPICS["imu"] in msgs:
        return _read_blackbird_bag(path, msgs, policy)
    raise LogError(f"no IMU topic found (expected {AIIO_TOPICS['imu']} or "
                   f"{BLACKBIRD_TOPICS['imu']})", file=str(path))
