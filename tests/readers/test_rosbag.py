"""ROS bags written through rosbags with the AI-IO and Blackbird topics, read back."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from aeroio.errors import LogError
from aeroio.log.checks import check_conventions
from aeroio.readers import detect_format, read_log
from aeroio.readers.rosbag import typestore
from tests.conftest import analytic_log


def _time(store, t):
    sec = int(np.floor(t))
    return store.types["builtin_interfaces/msg/Time"](sec=sec, nanosec=round((t - sec) * 1e9))


def _header(store, t, frame="base_link", ros1=False):
    H = store.types["std_msgs/msg/Header"]
    kw = {"seq": 0} if ros1 else {}
    return H(**kw, stamp=_time(store, t), frame_id=frame)


def _vec3(store, v):
    return store.types["geometry_msgs/msg/Vector3"](x=float(v[0]), y=float(v[1]), z=float(v[2]))


def _imu_msg(store, t, acc, gyr, ros1=False):
    T = store.types
    q = T["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0)
    cov = np.zeros(9)
    return T["sensor_msgs/msg/Imu"](
        header=_header(store, t, ros1=ros1), orientation=q, orientation_covariance=cov,
        angular_velocity=_vec3(store, gyr), angular_velocity_covariance=cov,
        linear_acceleration=_vec3(store, acc), linear_acceleration_covariance=cov)


FIELD_T = np.array([0.0, 2.1e-5, -4.3e-5])  # tesla, ENU
LLA0 = (47.4, 8.5, 420.0)


def write_aiio_bag(path, log, twist_in_world=False, motor_skew=0.002, sensors=False):
    """MCAP ROS 2 bag with /mavros/imu/data, /odom/global and /mavros/esc from ``log``. Motor j is
    sampled at its own stamp t + (j - 3)·skew and reads its true speed there plus 10·j RPM.
    ``sensors``: also MAVROS's magnetometer, static pressure and raw GPS fix and velocity."""
    from rosbags.rosbag2 import StoragePlugin, Writer

    store = typestore(ros1=False)
    T = store.types
    rot = Rotation.from_quat(log.gt.q)
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as w:
        c_imu = w.add_connection("/mavros/imu/data", "sensor_msgs/msg/Imu", typestore=store)
        c_odom = w.add_connection("/odom/global", "nav_msgs/msg/Odometry", typestore=store)
        c_esc = w.add_connection("/mavros/esc", "mavros_msgs/msg/ESCStatus", typestore=store)
        msgs = []
        for i, t in enumerate(log.imu.t):
            msgs.append((t, c_imu, "sensor_msgs/msg/Imu",
                         _imu_msg(store, t, log.imu.acc[i], log.imu.gyr[i])))
        for i in range(0, log.gt.t.size, 2):
            t = log.gt.t[i]
            v = log.gt.v[i] if twist_in_world else rot[i].inv().apply(log.gt.v[i])
            pose = T["geometry_msgs/msg/Pose"](
                position=T["geometry_msgs/msg/Point"](x=log.gt.p[i, 0], y=log.gt.p[i, 1],
                                                      z=log.gt.p[i, 2]),
                orientation=T["geometry_msgs/msg/Quaternion"](*log.gt.q[i]))
            odom = T["nav_msgs/msg/Odometry"](
                header=_header(store, t, "world"), child_frame_id="base_link",
                pose=T["geometry_msgs/msg/PoseWithCovariance"](pose=pose, covariance=np.zeros(36)),
                twist=T["geometry_msgs/msg/TwistWithCovariance"](
                    twist=T["geometry_msgs/msg/Twist"](linear=_vec3(store, v),
                                                      angular=_vec3(store, [0, 0, 0])),
                    covariance=np.zeros(36)))
            msgs.append((t, c_odom, "nav_msgs/msg/Odometry", odom))
        for i in range(0, log.rotors.t.size, 4):
            t = log.rotors.t[i]
            stamps = t + (np.arange(4) - 3) * motor_skew
            rpm = [np.interp(stamps[j], log.rotors.t, log.rotors.speed[:, j]) * 60 / (2 * np.pi)
                   for j in range(4)]
            items = [T["mavros_msgs/msg/ESCStatusItem"](
                header=_header(store, stamps[j]), rpm=round(rpm[j] + 10 * j),
                voltage=16.0, current=5.0) for j in range(4)]
            msgs.append((t, c_esc, "mavros_msgs/msg/ESCStatus",
                         T["mavros_msgs/msg/ESCStatus"](header=_header(store, t),
                                                        esc_status=items)))
        if sensors:
            from aeroio.geometry import enu_to_geodetic

            c_mag = w.add_connection("/mavros/imu/mag", "sensor_msgs/msg/MagneticField",
                                     typestore=store)
            c_p = w.add_connection("/mavros/imu/static_pressure",
                                   "sensor_msgs/msg/FluidPressure", typestore=store)
            c_fix = w.add_connection("/mavros/global_position/raw/fix",
                                     "sensor_msgs/msg/NavSatFix", typestore=store)
            c_vel = w.add_connection("/mavros/global_position/raw/gps_vel",
                                     "geometry_msgs/msg/TwistStamped", typestore=store)
            for i in range(0, log.gt.t.size, 10):
                t = log.gt.t[i]
                msgs.append((t, c_mag, "sensor_msgs/msg/MagneticField",
                             T["sensor_msgs/msg/MagneticField"](
                                 header=_header(store, t),
                                 magnetic_field=_vec3(store, rot[i].inv().apply(FIELD_T)),
                                 magnetic_field_covariance=np.zeros(9))))
                hpa = 1013.25 * (1 - (log.gt.p[i, 2] + 300.0) / 44330.8) ** (1 / 0.190263)
                msgs.append((t, c_p, "sensor_msgs/msg/FluidPressure",
                             T["sensor_msgs/msg/FluidPressure"](
                                 header=_header(store, t), fluid_pressure=hpa * 100.0,
                                 variance=0.0)))
                lat, lon, alt = (x[0] for x in enu_to_geodetic(log.gt.p[i][None], *LLA0))
                status = T["sensor_msgs/msg/NavSatStatus"](status=0, service=1)
                msgs.append((t, c_fix, "sensor_msgs/msg/NavSatFix",
                             T["sensor_msgs/msg/NavSatFix"](
                                 header=_header(store, t), status=status, latitude=lat,
                                 longitude=lon, altitude=alt, position_covariance=np.zeros(9),
                                 position_covariance_type=0)))
                msgs.append((t, c_vel, "geometry_msgs/msg/TwistStamped",
                             T["geometry_msgs/msg/TwistStamped"](
                                 header=_header(store, t), twist=T["geometry_msgs/msg/Twist"](
                                     linear=_vec3(store, log.gt.v[i]),
                                     angular=_vec3(store, [0, 0, 0])))))
        for t, conn, typ, m in sorted(msgs, key=lambda x: x[0]):
            w.write(conn, int(t * 1e9), store.serialize_cdr(m, typ))
    return path


def test_mavros_magnetometer_pressure_and_gps_read_into_the_aiding_streams(tmp_path):
    src = analytic_log(duration=4.0, rate=200.0)
    log = read_log(write_aiio_bag(tmp_path / "flight", src, sensors=True))
    k = slice(None, None, 10)
    body = Rotation.from_quat(src.gt.q[k]).inv().apply(FIELD_T * 1e6)
    np.testing.assert_allclose(log.mag.field, body, atol=1e-6)
    np.testing.assert_allclose(log.baro.height, src.gt.p[k, 2] + 300.0, atol=1e-3)
    np.testing.assert_allclose(log.gps.p, src.gt.p[k] - src.gt.p[0], atol=1e-4)
    np.testing.assert_allclose(log.gps.v, src.gt.v[k], atol=1e-9)
    assert sum("/mavros/" in c for c in log.conversions) >= 3


@pytest.mark.parametrize("twist_in_world", [False, True])
def test_aiio_mcap_round_trip(tmp_path, twist_in_world):
    src = analytic_log(duration=6.0, rate=200.0)
    src = src.replace(rotors=src.rotors.__class__(
        src.rotors.t, src.rotors.speed * (1 + 0.1 * np.sin(src.rotors.t))[:, None]))
    bag = write_aiio_bag(tmp_path / "flight", src, twist_in_world=twist_in_world)
    assert detect_format(bag) == "rosbag"
    log = read_log(bag)
    assert log.source == "aiio-bag"
    np.testing.assert_allclose(log.imu.acc, src.imu.acc, atol=1e-12)
    np.testing.assert_allclose(log.imu.t, src.imu.t, atol=1e-9)
    # velocity lands in the world frame whichever way the twist was written
    np.testing.assert_allclose(log.gt.v, src.gt.v[::2], atol=1e-9)
    note = " ".join(log.conversions)
    assert ("world-frame (RMS" in note) == twist_in_world
    # rotor speed: rpm integers + 10·j offset per motor, per-motor stamps honoured
    rpm = log.rotors.speed * 60 / (2 * np.pi)
    # (motor 0's stamp for all four, as the AI-IO reference code does, is off by ~8 RPM here)
    assert np.all(np.abs(rpm[1:-1, 3] - rpm[1:-1, 0] - 30) < 1.5)
    assert check_conventions(log).passed


def test_blackbird_ros1_bag(tmp_path):
    from rosbags.rosbag1 import Writer

    src = analytic_log(duration=5.0, rate=100.0)
    store = typestore(ros1=True)
    T = store.types
    frd = np.diag([1.0, -1.0, -1.0])
    path = tmp_path / "bb.bag"
    q_imu = (Rotation.from_quat(src.gt.q) * Rotation.from_matrix(frd)).as_quat()
    with Writer(path) as w:
        ci = w.add_connection("/blackbird/imu", "sensor_msgs/msg/Imu", typestore=store)
        cr = w.add_connection("/blackbird/rotor_rpm", "blackbird/msg/MotorRPM", typestore=store)
        cs = w.add_connection("/blackbird/state", "geometry_msgs/msg/PoseStamped",
                              typestore=store)
        for i, t in enumerate(src.imu.t):
            m = _imu_msg(store, t, frd @ src.imu.acc[i], frd @ src.imu.gyr[i], ros1=True)
            w.write(ci, int(t * 1e9), store.serialize_ros1(m, "sensor_msgs/msg/Imu"))
            rpm = T["blackbird/msg/MotorRPM"](
                header=_header(store, t, ros1=True),
                sample_stamp=[_time(store, t - 0.001 * j) for j in range(4)],
                rpm=np.full(4, 14000.0, dtype=np.float32))
            w.write(cr, int(t * 1e9), store.serialize_ros1(rpm, "blackbird/msg/MotorRPM"))
            pose = T["geometry_msgs/msg/PoseStamped"](
                header=_header(store, t, ros1=True), pose=T["geometry_msgs/msg/Pose"](
                    position=T["geometry_msgs/msg/Point"](*src.gt.p[i]),
                    orientation=T["geometry_msgs/msg/Quaternion"](*q_imu[i])))
            w.write(cs, int(t * 1e9), store.serialize_ros1(pose, "geometry_msgs/msg/PoseStamped"))
    log = read_log(path)
    assert log.source == "blackbird-bag"
    np.testing.assert_allclose(log.imu.acc, src.imu.acc, atol=1e-9)
    np.testing.assert_allclose(log.rotors.speed, 14000 * 2 * np.pi / 60, rtol=1e-6)
    assert check_conventions(log).passed


def test_truncated_bag_is_a_clear_error(tmp_path):
    bag = write_aiio_bag(tmp_path / "flight", analytic_log(duration=2.0))
    mcap = next(bag.glob("*.mcap"))
    data = mcap.read_bytes()
    mcap.write_bytes(data[: len(data) // 2])
    with pytest.raises(LogError) as e:
        read_log(bag)
    assert "\n" not in str(e.value) and str(bag) in str(e.value)
