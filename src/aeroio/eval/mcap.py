"""The odometry and its input as an MCAP file (ROS 2 bag through ``rosbags``), for Foxglove,
RViz and ROS tools beside the user's own topics.

Topics: ``/aeroio/odometry`` (nav_msgs/Odometry: pose in ``world``, twist in ``base_link`` as
ROS defines it, covariances from the filter's diagonal: position, attitude error, body velocity),
``/aeroio/acc_bias`` and ``/aeroio/gyr_bias`` (geometry_msgs/Vector3Stamped, m/s², rad/s),
``/aeroio/nis`` (``aeroio run``; geometry_msgs/Vector3Stamped: x NIS, y status 1 accepted,
0 gated, 2 gate recovery), and the input in the AI-IO dataset's layout, which ``aeroio`` reads
back as a flight log: ``/mavros/imu/data`` (sensor_msgs/Imu, FLU), ``/mavros/esc``
(mavros_msgs/ESCStatus, RPM) and ``/odom/global`` (ground truth, when the log has it).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from aeroio.errors import AeroioError
from aeroio.log.types import FlightLog
from aeroio.readers.rosbag import AIIO_TOPICS, typestore

ODOM, ACC_BIAS, GYR_BIAS, NIS = ("/aeroio/odometry", "/aeroio/acc_bias", "/aeroio/gyr_bias",
                                 "/aeroio/nis")


def _ns(t: float) -> int:
    return round(t * 1e9)


def write_mcap(path: str | Path, flight: FlightLog, result) -> Path:
    """Write ``result`` (a :class:`~aeroio.filter.ekf.FilterResult`) and ``flight``'s streams
    into the ROS 2 bag folder ``path`` (MCAP storage); returns the ``.mcap`` file."""
    from rosbags.rosbag2 import StoragePlugin, Writer

    path = Path(path)
    if path.exists():
        raise AeroioError(f"{path}: exists; rosbag2 writes a new folder (remove it first)")
    store = typestore(ros1=False)
    T = store.types

    def header(t: float, frame: str = "base_link"):
        s = _ns(t)
        return T["std_msgs/msg/Header"](stamp=T["builtin_interfaces/msg/Time"](
            sec=s // 1_000_000_000, nanosec=s % 1_000_000_000), frame_id=frame)

    def vec(x):
        return T["geometry_msgs/msg/Vector3"](x=float(x[0]), y=float(x[1]), z=float(x[2]))

    msgs: list[tuple[float, str, str, object]] = []
    imu = flight.imu
    for i in range(imu.t.size):
        msgs.append((imu.t[i], AIIO_TOPICS["imu"], "sensor_msgs/msg/Imu", T["sensor_msgs/msg/Imu"](
            header=header(imu.t[i]), orientation=T["geometry_msgs/msg/Quaternion"](0, 0, 0, 1),
            orientation_covariance=np.r_[-1.0, np.zeros(8)], angular_velocity=vec(imu.gyr[i]),
            angular_velocity_covariance=np.zeros(9), linear_acceleration=vec(imu.acc[i]),
            linear_acceleration_covariance=np.zeros(9))))
    if flight.rotors is not None:
        r = flight.rotors
        rpm = np.rint(r.speed * 60 / (2 * np.pi)).astype(int)
        for i in range(r.t.size):
            items = [T["mavros_msgs/msg/ESCStatusItem"](header=header(r.t[i]), rpm=int(x),
                                                         voltage=0.0, current=0.0)
                     for x in rpm[i]]
            msgs.append((r.t[i], AIIO_TOPICS["esc"], "mavros_msgs/msg/ESCStatus",
                         T["mavros_msgs/msg/ESCStatus"](header=header(r.t[i]),
                                                        esc_status=items)))

    def odometry(t, p, q, v_b, cov_pose, cov_twist):
        pose = T["geometry_msgs/msg/Pose"](
            position=T["geometry_msgs/msg/Point"](x=float(p[0]), y=float(p[1]), z=float(p[2])),
            orientation=T["geometry_msgs/msg/Quaternion"](*map(float, q)))
        return T["nav_msgs/msg/Odometry"](
            header=header(t, "world"), child_frame_id="base_link",
            pose=T["geometry_msgs/msg/PoseWithCovariance"](pose=pose, covariance=cov_pose),
            twist=T["geometry_msgs/msg/TwistWithCovariance"](
                twist=T["geometry_msgs/msg/Twist"](linear=vec(v_b), angular=vec((0, 0, 0))),
                covariance=cov_twist))

    if flight.gt is not None:
        g = flight.gt
        vb = Rotation.from_quat(g.q).inv().apply(g.v)
        for i in range(g.t.size):
            msgs.append((g.t[i], AIIO_TOPICS["odom"], "nav_msgs/msg/Odometry",
                         odometry(g.t[i], g.p[i], g.q[i], vb[i], np.zeros(36), np.zeros(36))))
    res = result
    R = Rotation.from_quat(res.q).as_matrix()
    vb = res.v_body()
    # ROS pose covariance: (x, y, z, rot x, rot y, rot z); the filter's δθ is the attitude error
    P = res.P_diag
    var_vb = np.einsum("nji,nj,nji->ni", R, P[:, 3:6], R)  # diag(Rᵀ diag(Pv) R)
    for i in range(res.t.size):
        cp = np.diag(np.r_[P[i, 6:9], P[i, 0:3]]).ravel()
        ct = np.diag(np.r_[var_vb[i], np.zeros(3)]).ravel()
        msgs.append((res.t[i], ODOM, "nav_msgs/msg/Odometry",
                     odometry(res.t[i], res.p[i], res.q[i], vb[i], cp, ct)))
        for topic, b in ((ACC_BIAS, res.ba[i]), (GYR_BIAS, res.bg[i])):
            msgs.append((res.t[i], topic, "geometry_msgs/msg/Vector3Stamped",
                         T["geometry_msgs/msg/Vector3Stamped"](header=header(res.t[i]),
                                                              vector=vec(b))))
    for row in res.updates:
        status, nis, t = row[0], row[1], row[5]
        msgs.append((t, NIS, "geometry_msgs/msg/Vector3Stamped",
                     T["geometry_msgs/msg/Vector3Stamped"](header=header(t),
                                                          vector=vec((nis, status, 0.0)))))
    msgs.sort(key=lambda m: m[0])
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as w:
        conns = {}
        for _, topic, typ, _ in msgs:
            if topic not in conns:
                conns[topic] = w.add_connection(topic, typ, typestore=store)
        for t, topic, typ, m in msgs:
            w.write(conns[topic], _ns(t), store.serialize_cdr(m, typ))
    return next(path.glob("*.mcap"))
