"""MAVLink in and out: the message set, the decoder's units, frames and clocks, the odometry's
frames and covariances against closed forms and numeric Jacobians, robustness, and the whole
link over loopback UDP with pymavlink on both ends against `aeroio run`."""

from __future__ import annotations

import threading

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from aeroio.cli import main
from aeroio.filter.kinds import NX
from aeroio.filter.pipeline import OdometryOptions, run_odometry
from aeroio.filter.settings import filter_config
from aeroio.geometry import FRD_TO_FLU, MILLI_G, NED_TO_ENU, RPM_TO_RAD_S
from aeroio.log.native import write_native
from aeroio.models.inference import Predictor
from aeroio.models.shipped import shipped_checkpoint
from aeroio.realtime.backends import load_backend
from aeroio.realtime.events import ImuEvent, RotorEvent
from aeroio.realtime.health import Health
from aeroio.realtime.mavlink.decode import MavlinkDecoder, Restart, RotorSource
from aeroio.realtime.mavlink.dialect import (
    ESC_STATUS_FIELDS,
    MAVLink_esc_status_message,
    mavlink,
    pack,
)
from aeroio.realtime.mavlink.encode import autopilot_messages, odometry_message, vision_messages
from aeroio.realtime.mavlink.link import (
    MavlinkSource,
    link_address,
    open_link,
    serve_mavlink,
    stream_log,
    write,
)
from aeroio.realtime.mavlink.options import OutputOptions, Stack
from aeroio.realtime.odometry import Odometry, State
from aeroio.sim.aiding import AidingConfig
from aeroio.sim.simulate import SimConfig, simulate
from aeroio.sim.trajectories import TrajectoryConfig

SIZE = {"uint8_t": 1, "uint16_t": 2, "int32_t": 4, "float": 4, "uint64_t": 8}


def _checksum(name: str, fields) -> int:
    """MAVLink's CRC extra of a message definition, by pymavlink's own generator function."""
    from pymavlink.generator.mavparse import message_checksum

    class F:
        def __init__(self, n, t, a):
            self.name, self.type, self.array_length = n, t, a

    class M:
        ordered_fields = sorted((F(*f) for f in fields), key=lambda f: -SIZE[f.type])

        def base_fields(self):
            return len(self.ordered_fields)

    M.name = name
    return message_checksum(M())


def test_esc_status_is_px4s_message():
    # the checksum function reproduces a message pymavlink generated...
    telemetry = [("temperature", "uint8_t", 4), ("voltage", "uint16_t", 4),
                 ("current", "uint16_t", 4), ("totalcurrent", "uint16_t", 4),
                 ("rpm", "uint16_t", 4), ("count", "uint16_t", 4)]
    assert _checksum("ESC_TELEMETRY_1_TO_4", telemetry) == \
        mavlink.MAVLink_esc_telemetry_1_to_4_message.crc_extra
    # ...and gives ESC_STATUS the value of MAVLink's C headers (MAVLINK_MSG_ID_ESC_STATUS_CRC)
    assert _checksum("ESC_STATUS", ESC_STATUS_FIELDS) == 10
    tx = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
    rx = mavlink.MAVLink(None)
    buf = pack(MAVLink_esc_status_message(4, 2**40 + 7, [1, -2, 3, 40000], [1.5] * 4,
                                          [0.25] * 4), tx)
    (m,) = rx.parse_buffer(buf)
    assert m.get_type() == "ESC_STATUS" and m.index == 4 and m.time_usec == 2**40 + 7
    assert list(m.rpm) == [1, -2, 3, 40000] and tx.seq == 1


def _msgs(*messages, system=1, component=1):
    """Messages as a peer sends them, parsed back (real MAVLink bytes)."""
    tx = mavlink.MAVLink(None, srcSystem=system, srcComponent=component)
    rx = mavlink.MAVLink(None)
    return rx.parse_buffer(b"".join(pack(m, tx) for m in messages))


def _highres(usec, acc=(0.0, 0.0, -9.81), gyr=(0.0, 0.0, 0.0), instance=0):
    return mavlink.MAVLink_highres_imu_message(usec, *acc, *gyr, 0, 0, 0, 0, 0, 0, 0, 0b111111,
                                               instance)


def _telemetry(rpm, count=0):
    z = [0] * 4
    return mavlink.MAVLink_esc_telemetry_1_to_4_message(z, z, z, z, list(rpm), [count] * 4)


def test_imu_units_frames_and_clock():
    dec = MavlinkDecoder()
    (hi,) = [e for m in _msgs(_highres(2_500_000, (1.0, 2.0, 3.0), (0.1, 0.2, 0.3)))
             for e in dec.decode(m)]
    assert hi.t == 2.5  # time_usec, s
    np.testing.assert_allclose(hi.acc, [1.0, -2.0, -3.0], rtol=1e-6)  # FRD → FLU
    np.testing.assert_allclose(hi.gyr, [0.1, -0.2, -0.3], rtol=1e-6)
    dec = MavlinkDecoder()
    scaled = mavlink.MAVLink_scaled_imu_message(1500, 0, 0, -1000, 100, 0, 0, 0, 0, 0, 0)
    (sc,) = [e for m in _msgs(scaled) for e in dec.decode(m)]
    assert sc.t == 1.5 and dec.imu_usec == 1_500_000  # time_boot_ms
    np.testing.assert_allclose(sc.acc, [0, 0, 1000 * MILLI_G])  # mG, z down → up
    np.testing.assert_allclose(sc.gyr, [0.1, 0, 0])  # mrad/s


def test_only_the_locked_autopilot_and_imu_are_taken_and_the_rest_is_counted():
    dec = MavlinkDecoder()
    out = []
    for m in (_msgs(_highres(1_000_000)) + _msgs(_highres(1_001_000), system=7)
              + _msgs(_highres(1_002_000, instance=1)) + _msgs(
                  mavlink.MAVLink_scaled_imu_message(1, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0))):
        out += dec.decode(m)
    assert [e.t for e in out] == [1.0] and dec.system == 1
    assert dec.stats.foreign == 3 and dec.stats.imu == 1


def test_bad_bytes_lost_and_reordered_packets_are_counted_not_fatal():
    tx = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
    a, b, c, d = (pack(_highres(1_000_000 + 5000 * i), tx) for i in range(4))
    tx.seq += 3  # three packets never sent
    e = pack(_highres(1_040_000), tx)
    corrupt = bytearray(b)
    corrupt[12] ^= 0xFF  # payload byte: the CRC fails
    rx = mavlink.MAVLink(None)
    rx.robust_parsing = True
    dec = MavlinkDecoder()
    events = [ev for m in rx.parse_buffer(a + b"\x00garbage\xfd\x01" + bytes(corrupt) + d + c
                                          + e) for ev in dec.decode(m)]
    s = dec.stats
    assert s.bad >= 2 and s.reordered == 1 and s.lost == 1 + 3  # b's slot, then the gap
    assert [ev.t for ev in events if isinstance(ev, ImuEvent)] == [1.0, 1.015, 1.01, 1.04]


def test_an_autopilot_restart_is_an_event():
    dec = MavlinkDecoder()
    out = [e for m in _msgs(_highres(90_000_000), _highres(90_005_000), _highres(2_000))
           for e in dec.decode(m)]
    assert isinstance(out[2], Restart) and out[3].t == 0.002 and dec.stats.restarts == 1


def test_esc_telemetry_is_stamped_with_the_imu_sample_it_came_with():
    """No timestamp in ESC_TELEMETRY: the IMU sample nearest in arrival (an autopilot sends one
    tick's messages together, in either order)."""
    imu = [_msgs(_highres(1_000_000 + 5000 * i))[0] for i in range(4)]
    esc = _msgs(_telemetry([6000, 6000, 6000, 6000]))[0]
    dec = MavlinkDecoder()
    stream = [(imu[0], 0.0), (esc, 0.0049), (imu[1], 0.00491),  # sent with the next sample
              (imu[2], 0.0100), (esc, 0.01002),  # sent after its sample: it waits for
              (imu[3], 0.0150)]  # the next one, which arrives later than its own came before
    out = [e for m, t in stream for e in dec.decode(m, t)]
    rot = [e for e in out if isinstance(e, RotorEvent)]
    assert [e.t for e in rot] == [1.005, 1.010]
    np.testing.assert_allclose(rot[0].speed, 6000 * RPM_TO_RAD_S)
    assert isinstance(out[1], RotorEvent) and out[2].t == 1.005  # rotor first, as log_events
    # a burst (a sender that fell behind: its last ESC packet arrives with the samples on
    # both sides of it): arrival says nothing, so the way the clear packets went — with the
    # sample after them, or with the one before
    dec = MavlinkDecoder()
    clear = [(imu[0], 0.0), (esc, 0.0049), (imu[1], 0.00491)]
    burst = [(esc, 0.02), (imu[2], 0.02), (esc, 0.02), (imu[3], 0.02)]
    out = [e for m, t in clear + burst for e in dec.decode(m, t)]
    assert [e.t for e in out if isinstance(e, RotorEvent)] == [1.005, 1.010, 1.015]
    dec = MavlinkDecoder()
    clear = [(imu[0], 0.0), (esc, 0.0001), (imu[1], 0.005), (esc, 0.0051)]
    burst = [(imu[2], 0.02), (esc, 0.02), (imu[3], 0.02)]
    out = [e for m, t in clear + burst for e in dec.decode(m, t)]
    assert [e.t for e in out if isinstance(e, RotorEvent)] == [1.0, 1.005, 1.010]
    # without arrival times: the newest IMU time; before any IMU sample: dropped, counted
    dec = MavlinkDecoder(system=1)
    assert dec.decode(esc) == [] and dec.stats.unstamped == 1
    dec.decode(imu[0])
    assert dec.decode(esc)[0].t == 1.0


def test_more_than_four_motors_and_motor_commands():
    z = [0] * 4
    low = _telemetry([1000, 2000, 3000, 4000])
    high = mavlink.MAVLink_esc_telemetry_5_to_8_message(z, z, z, z, [5000, 6000, 0, 0], z)
    dec = MavlinkDecoder(n_motors=6)
    out = [e for m in _msgs(_highres(1_000_000), low, high) for e in dec.decode(m)]
    np.testing.assert_allclose(out[-1].speed, np.arange(1, 7) * 1000 * RPM_TO_RAD_S)
    st = [MAVLink_esc_status_message(i, 1_000_100, [1000 * (i + k) for k in range(1, 5)],
                                     [0.0] * 4, [0.0] * 4) for i in (4, 0)]  # out of order
    dec = MavlinkDecoder(n_motors=6)
    out = [e for m in _msgs(_highres(1_000_000), *st) for e in dec.decode(m)]
    assert out[-1].t == 1.0001
    np.testing.assert_allclose(out[-1].speed, np.arange(1, 7) * 1000 * RPM_TO_RAD_S)
    # commands: PWM over the range, and the 32-bit servo clock unwrapped onto the IMU's
    dec = MavlinkDecoder(RotorSource.command, 4, (1100.0, 1900.0))
    usec = 2**32 + 3_000_000  # 71.6 min + 3 s since boot
    servo = mavlink.MAVLink_servo_output_raw_message(usec % 2**32 - 1000, 0, 1100, 1500, 1900,
                                                     2000, *[0] * 12)
    out = [e for m in _msgs(_highres(usec), servo) for e in dec.decode(m)]
    assert out[-1].t == pytest.approx((usec - 1000) * 1e-6, abs=1e-9)
    np.testing.assert_allclose(out[-1].speed, [0.0, 0.5, 1.0, 1.0])
    # a speed model does not take commands, a command model not speeds
    assert MavlinkDecoder().decode(_msgs(servo)[0]) == []
    assert dec.decode(_msgs(_telemetry([1, 2, 3, 4]))[0]) == []


def _state(yaw_deg=90.0, p=(1.0, 2.0, 3.0), v=(0.0, 2.0, 0.0), P=None) -> State:
    q = Rotation.from_euler("z", yaw_deg, degrees=True).as_quat()
    health = Health(True, False, False, False, 0, 0, 0, 0)
    return State(1.0, q, np.array(v), np.array(p), np.zeros(3), np.zeros(3),
                 np.eye(NX) * 1e-4 if P is None else P, health)


def test_odometry_frames_in_closed_form():
    """Heading north (aeroio yaw 90°, x east) at 2 m/s forward: in NED, yaw 0 and body velocity
    (2, 0, 0); in the start's FRD frame the nose points left, yaw −90°."""
    s = _state()
    m = odometry_message(s, 1_000_000, np.array([0.0, 0.0, 0.5]), "ned", 0, 100)
    assert m.frame_id == mavlink.MAV_FRAME_LOCAL_NED
    assert m.child_frame_id == mavlink.MAV_FRAME_BODY_FRD and m.time_usec == 1_000_000
    np.testing.assert_allclose([m.x, m.y, m.z], [2.0, 1.0, -3.0])
    np.testing.assert_allclose(np.abs(m.q), [1, 0, 0, 0], atol=1e-12)  # w, x, y, z
    np.testing.assert_allclose([m.vx, m.vy, m.vz], [2.0, 0.0, 0.0], atol=1e-12)
    np.testing.assert_allclose([m.rollspeed, m.pitchspeed, m.yawspeed], [0, 0, -0.5])
    f = odometry_message(s, 1_000_000, np.zeros(3), "frd", 0, 100)
    assert f.frame_id == mavlink.MAV_FRAME_LOCAL_FRD
    np.testing.assert_allclose([f.x, f.y, f.z], [1.0, -2.0, -3.0])
    w, x, y, z = f.q
    yaw = Rotation.from_quat([x, y, z, w]).as_euler("ZYX", degrees=True)
    np.testing.assert_allclose(yaw, [-90.0, 0.0, 0.0], atol=1e-9)


def test_vision_messages_for_older_autopilots():
    s = _state(P=np.diag(np.arange(1.0, NX + 1.0)))
    pos, speed = vision_messages(s, 7, "ned", 3)
    assert pos.usec == speed.usec == 7 and pos.reset_counter == speed.reset_counter == 3
    np.testing.assert_allclose([pos.x, pos.y, pos.z], [2.0, 1.0, -3.0])
    np.testing.assert_allclose([pos.roll, pos.pitch, pos.yaw], 0.0, atol=1e-12)  # north
    np.testing.assert_allclose([speed.x, speed.y, speed.z], [2.0, 0.0, 0.0], atol=1e-12)
    # world (east, north, up) variances 4, 5, 6 of δv → north, east, down
    np.testing.assert_allclose(np.reshape(speed.covariance, (3, 3)), np.diag([5.0, 4.0, 6.0]))
    np.testing.assert_allclose(np.diag(_full(pos.covariance)), [8, 7, 9, 2, 1, 3])


def _full(triu21):
    C = np.zeros((6, 6))
    C[np.triu_indices(6)] = triu21
    return C + np.triu(C, 1).T


def test_odometry_covariances_match_numeric_jacobians():
    """Pose and body-velocity covariances against finite differences of the maps they come
    from, with aeroio's left (world-frame) attitude error, at an arbitrary attitude."""
    rng = np.random.default_rng(4)
    A = rng.normal(size=(NX, NX))
    P = A @ A.T * 1e-3
    q = Rotation.from_rotvec([0.3, -0.5, 1.2]).as_quat()
    v = np.array([1.5, -0.7, 0.4])
    s = _state(p=(0.0, 0.0, 0.0), v=v, P=P)
    s = State(s.t, q, v, s.p, s.ba, np.array([0.01, 0.0, -0.02]), P, s.health)
    R = Rotation.from_quat(q)

    def body_velocity(dx):  # (v_b, ω_b) of the true state R = Exp(δθ) R̂, v + δv, b_g + δb_g
        Rt = Rotation.from_rotvec(dx[0:3]) * R
        return np.concatenate([FRD_TO_FLU @ Rt.inv().apply(v + dx[3:6]),
                               FRD_TO_FLU @ (-(s.bg + dx[12:15]))])

    eps = 1e-6
    J = np.stack([(body_velocity(eps * e) - body_velocity(-eps * e)) / (2 * eps)
                  for e in np.eye(NX)], axis=1)
    m = odometry_message(s, 1, np.zeros(3), "ned", 0, 100)
    np.testing.assert_allclose(_full(m.velocity_covariance), J @ P @ J.T, rtol=1e-5, atol=1e-10)
    L = NED_TO_ENU.T
    Jp = np.zeros((6, NX))
    Jp[0:3, 6:9], Jp[3:6, 0:3] = L, L
    np.testing.assert_allclose(_full(m.pose_covariance), Jp @ P @ Jp.T, rtol=1e-6)


@pytest.fixture(scope="module")
def flight(tmp_path_factory):
    cfg = SimConfig(trajectory=TrajectoryConfig(kind="manual", level="low"), duration=8, seed=2,
                    sensors=AidingConfig(enabled=False))  # MAVLink carries no aiding sensor yet
    log = simulate(cfg)[0]
    path = tmp_path_factory.mktemp("mav") / "flight.h5"
    write_native(log, path)
    return log, path


def _offline(log):
    ck = shipped_checkpoint()
    cfg = filter_config(ck)
    res, meas = run_odometry(log, OdometryOptions(init="static"), cfg,
                             Predictor.from_checkpoint(str(ck)))
    return res, meas, ck, cfg


def test_live_mavlink_equals_aeroio_run_over_loopback(flight):
    """pymavlink on both ends of a local UDP link, real MAVLink bytes: a PX4-style stream in
    (HIGHRES_IMU FRD, ESC_STATUS), ODOMETRY back; converted NED → ENU its positions are those
    of `aeroio run --init static` with the shipped model's settings (to the RPM rounding of
    the ESC messages), one message per network update."""
    log, _ = flight
    res, meas, ck, cfg = _offline(log)
    conn = open_link("udpin:127.0.0.1:0")
    source = MavlinkSource(conn, MavlinkDecoder(), timeout=1.0)
    got = []

    def autopilot():
        tx = open_link(f"udpout:{link_address(conn)}", "peer")
        stream_log(tx, autopilot_messages(log, Stack.px4), None,
                   on_odometry=lambda m, _: got.append(m), linger=1.5)
        tx.close()

    peer = threading.Thread(target=autopilot)
    peer.start()
    backend = load_backend(ck)
    stats = serve_mavlink(lambda: Odometry(backend, cfg, init="static"), source,
                          lambda buf: write(conn, buf), OutputOptions())
    peer.join()
    conn.close()
    assert stats.imu == log.imu.t.size and stats.rotor == log.rotors.t.size
    assert stats.bad == stats.lost == stats.rejected == 0
    assert len(got) == stats.sent == len(meas.t) + 1  # + the first, at the alignment
    at = {round(t * 1e6): i for i, t in enumerate(res.t)}
    p = np.array([NED_TO_ENU @ [m.x, m.y, m.z] for m in got])
    d = p - res.p[[at[m.time_usec] for m in got]]
    assert np.sqrt(np.mean(np.sum(d**2, axis=1))) < 1e-3
    assert all(m.frame_id == mavlink.MAV_FRAME_LOCAL_NED and 0 <= m.quality <= 100 for m in got)


class _Timed:
    """A MAVLink source of a log's messages as an autopilot sends them in real time: real bytes,
    each message arriving at its log time (a tick's rotor packet 10 µs before its IMU sample,
    log_events' order)."""

    def __init__(self, log, stack):
        self.log, self.stack = log, stack
        self.decoder = MavlinkDecoder()
        self.stats = self.decoder.stats

    def events(self):
        tx = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
        rx = mavlink.MAVLink(None)
        for t, m in autopilot_messages(self.log, self.stack):
            arrival = t - (1e-5 if m.get_type().startswith("ESC") else 0.0)
            for msg in rx.parse_buffer(pack(m, tx)):
                yield from self.decoder.decode(msg, arrival)


def test_unstamped_esc_telemetry_in_real_time_equals_aeroio_run(flight):
    """ArduPilot's ESC_TELEMETRY has no time: arriving with its IMU sample, each packet takes
    that sample's time, and the odometry equals `aeroio run` as with PX4's stamped ESC_STATUS;
    each ODOMETRY is stamped with the IMU time of the state it carries (a packet that waited for
    the next sample must not lend that sample's time to the state before it)."""
    log, _ = flight
    res, meas, ck, cfg = _offline(log)
    backend = load_backend(ck)
    sent, msgs = [], []
    stats = serve_mavlink(lambda: Odometry(backend, cfg, init="static"),
                          _Timed(log, Stack.ardupilot),
                          lambda buf: msgs.extend(mavlink.MAVLink(None).parse_buffer(buf)),
                          OutputOptions(), on_sent=lambda s, u: sent.append((s.t, u)))
    assert all(u == round(t * 1e6) for t, u in sent)
    odo = [m for m in msgs if m.get_type() == "ODOMETRY"]
    assert len(odo) == stats.sent == len(meas.t) + 1
    assert odo[0].frame_id == mavlink.MAV_FRAME_LOCAL_FRD  # the ArduPilot heartbeat
    at = {round(t * 1e6): i for i, t in enumerate(res.t)}
    p = np.array([FRD_TO_FLU @ [m.x, m.y, m.z] for m in odo])
    d = p - res.p[[at[m.time_usec] for m in odo]]
    assert np.sqrt(np.mean(np.sum(d**2, axis=1))) < 1e-3


def test_a_serial_link_carries_the_stream_and_the_odometry(flight):
    """A serial device (a pseudo-terminal here; pyserial opens it raw) as DEVICE,BAUD: the
    autopilot's bytes in, ODOMETRY out on the same line, as on a companion's UART."""
    import os
    import select

    log, _ = flight
    res, meas, ck, cfg = _offline(log)
    master, slave = os.openpty()
    conn = open_link(f"{os.ttyname(slave)},921600")
    tx = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
    stream = b"".join(pack(m, tx) for _, m in autopilot_messages(log, Stack.px4))
    back = bytearray()
    done = threading.Event()

    def autopilot():  # writes the stream (the pty's buffer paces it) and reads what comes
        sent = 0  # back, until aeroio has finished and nothing is left to read
        while True:
            readable, writable, _ = select.select([master], [master] if sent < len(stream)
                                                  else [], [], 0.05)
            if readable:
                back.extend(os.read(master, 65536))
            elif done.is_set():
                return
            if writable:
                sent += os.write(master, stream[sent:sent + 4096])

    peer = threading.Thread(target=autopilot)
    peer.start()
    backend = load_backend(ck)
    try:
        stats = serve_mavlink(lambda: Odometry(backend, cfg, init="static"),
                              MavlinkSource(conn, MavlinkDecoder(), timeout=1.0),
                              lambda buf: write(conn, buf), OutputOptions())
    finally:
        done.set()
    peer.join()
    conn.close()
    os.close(master)
    odo = [m for m in mavlink.MAVLink(None).parse_buffer(bytes(back)) or ()
           if m.get_type() == "ODOMETRY"]
    assert stats.bad == 0 and stats.imu == log.imu.t.size
    assert len(odo) == stats.sent == len(meas.t) + 1
    at = {round(t * 1e6): i for i, t in enumerate(res.t)}
    d = np.array([NED_TO_ENU @ [m.x, m.y, m.z] for m in odo]) - \
        res.p[[at[m.time_usec] for m in odo]]
    assert np.sqrt(np.mean(np.sum(d**2, axis=1))) < 1e-3


class _Bytes:
    """A MAVLink source of given byte strings, in order."""

    def __init__(self, chunks):
        self.chunks = chunks
        self.decoder = MavlinkDecoder()
        self.stats = self.decoder.stats

    def events(self):
        rx = mavlink.MAVLink(None)
        rx.robust_parsing = True
        for chunk in self.chunks:
            for msg in rx.parse_buffer(chunk) or ():
                yield from self.decoder.decode(msg)


def test_a_stalling_reordering_corrupt_link_is_survived_and_reported_in_quality(flight):
    """A link that stalls for 0.3 s (IMU time jumps), delivers two ESC packets swapped, a
    corrupt packet and a foreign system's message keeps the session: all counted, the
    odometry keeps coming, and ``quality`` drops after the stall, then recovers."""
    log, _ = flight
    tx = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
    other = mavlink.MAVLink(None, srcSystem=9, srcComponent=1)
    chunks = []
    for t, m in autopilot_messages(log, Stack.px4):
        if 4.0 < t < 4.3:
            continue  # the stall: nothing of these 0.3 s arrives
        chunks.append(pack(m, tx))
    i = next(k for k, c in enumerate(chunks) if k > 1500 and c[7] == 0x23)  # an ESC_STATUS
    j = next(k for k in range(i + 1, len(chunks)) if chunks[k][7] == 0x23)
    chunks[i], chunks[j] = chunks[j], chunks[i]  # reordered ESC telemetry
    chunks.insert(1000, b"\xfd\x09garbage-bytes")
    chunks.insert(1200, pack(_highres(5_000_000), other))
    ck = shipped_checkpoint()
    cfg = filter_config(ck)
    backend = load_backend(ck)
    got = []
    stats = serve_mavlink(lambda: Odometry(backend, cfg, init="static"), _Bytes(chunks),
                          lambda buf: got.extend(mavlink.MAVLink(None).parse_buffer(buf)),
                          OutputOptions())
    odo = [m for m in got if m.get_type() == "ODOMETRY"]
    # (the swapped packet passes the ones between: each of those arrives behind it; the
    # garbage may take the next packet's first bytes with it)
    assert stats.bad >= 1 and stats.foreign == 1 and stats.reordered == j - i
    assert stats.lost <= 1 and stats.restarts == 0 and stats.sent == len(odo) > 100
    q = {m.time_usec: m.quality for m in odo}
    after = [v for u, v in q.items() if 4.3e6 < u < 5.3e6]
    assert max(after) <= 50 and min(v for u, v in q.items() if u > 6.5e6) == 100
    assert odo[-1].time_usec > 7.9e6  # to the end of the flight


def test_live_and_replay_commands_talk_mavlink(flight, tmp_path, capsys, monkeypatch):
    """`aeroio live --mavlink` beside `aeroio replay --mavlink --stack ardupilot`: the peer's
    ArduPilot heartbeat selects the FRD frame; the states live writes are `aeroio run`'s
    (ESC_TELEMETRY carries no time and replay feeds it as fast as the link goes, so each packet
    takes an IMU time up to a sample off: this compares loosely)."""
    import re

    log, path = flight
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))  # (any export live makes)
    out = tmp_path / "live.txt"
    codes = []
    live = threading.Thread(target=lambda: codes.append(main(
        ["live", "--mavlink", "udpin:127.0.0.1:0", "--timeout", "1.5", "-o", str(out)])))
    live.start()
    seen = ""
    while live.is_alive() and not (found := re.search(r"MAVLink on ([\d.]+:\d+)", seen)):
        live.join(0.01)  # until live has bound its port and says which
        seen += capsys.readouterr().out
    assert found, seen
    assert main(["replay", str(path), "--mavlink", f"udpout:{found[1]}", "--stack",
                 "ardupilot", "--linger", "1.0"]) == 0
    replayed = capsys.readouterr().out
    live.join()
    text = seen + replayed + capsys.readouterr().out
    assert codes == [0], text
    assert "MAV_FRAME_LOCAL_FRD" in text and "MAVLink messages (ardupilot)" in text, text
    assert "network on OnnxBackend" in text  # the default model's shipped export
    rows = np.loadtxt(out)
    res, meas, *_ = _offline(log)
    assert len(rows) >= 0.95 * len(meas.t)  # (how many depends on the stamps, see above)
    at = {round(t * 1e6): i for i, t in enumerate(res.t)}
    d = rows[:, 1:4] - res.p[[at[round(t * 1e6)] for t in rows[:, 0]]]
    assert np.sqrt(np.mean(np.sum(d**2, axis=1))) < 1.0


@pytest.mark.parametrize("argv, needle", [
    (["live", "--mavlink", "bogus"], "--mavlink 'bogus': not a MAVLink URL and no such serial"),
    (["live", "--mavlink", "udpin:127.0.0.1:99999"], "not a MAVLink URL"),
    (["live", "--mavlink", "udpin:127.0.0.1:0", "--odometry-frame", "enu"],
     "--odometry-frame 'enu' is not one of auto, ned, frd"),
])
def test_bad_mavlink_options_are_one_line_errors(argv, needle, capsys):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert needle in err and err.count("\n") == 1


def test_mavlink_options_that_do_not_go_together(capsys):
    assert main(["live", "--mavlink", "udpin:127.0.0.1:0", "--reply", "127.0.0.1:9"]) == 2
    assert main(["live", "--mavlink-out", "udpout:127.0.0.1:9"]) == 2
    assert "--mavlink-out" in capsys.readouterr().err
    assert main(["live", "--mavlink", "udpin:127.0.0.1:0", "--timeout", "-1"]) == 2
    assert "must be ≥ 0 (0: never)" in capsys.readouterr().err
    for extra in (["-o", "x.txt"], ["-m", "aiio-sim"], ["--init", "static"]):
        assert main(["replay", "no.h5", "--mavlink", "udpout:127.0.0.1:9", *extra]) == 2
        assert "does not apply with --mavlink" in capsys.readouterr().err


def test_live_mavlink_carries_the_magnetometer_barometer_and_gps(tmp_path):
    """A PX4-style stream with the aiding sensors (magnetometer and pressure altitude in
    HIGHRES_IMU, GPS_RAW_INT): the decoder gives their events, the live odometry fuses them
    (heading from the magnetometer at the static start, so GPS too), and ends near where
    `aeroio run --init static` does on the log (the stream stamps a magnetometer or barometer
    sample with the next IMU sample's time, and GPS_RAW_INT has no vertical velocity)."""
    from aeroio.filter.kinds import Kind

    sensors = AidingConfig(hard_iron=(0.0, 0.0, 0.0), soft_iron=0.0, motor_field=0.0,
                           disturbance_rate=0.0)  # a field the autopilot calibrated
    cfg = SimConfig(trajectory=TrajectoryConfig(kind="manual", level="low"), duration=10,
                    seed=7, sensors=sensors)
    log = simulate(cfg)[0]
    res, _, ck, fcfg = _offline(log)
    assert res.init.north and "magnetometer" in res.init.how
    dec = MavlinkDecoder()
    events = [e for m in _msgs(*(m for _, m in autopilot_messages(log, Stack.px4)))
              for e in dec.decode(m)]
    kinds = {type(e).__name__ for e in events}
    assert {"MagEvent", "BaroEvent", "GpsEvent"} <= kinds
    assert dec.stats.sensors == log.mag.t.size + log.baro.t.size + log.gps.t.size
    gps = [e for e in events if type(e).__name__ == "GpsEvent"]
    np.testing.assert_allclose(np.array([e.p for e in gps]), log.gps.p, atol=0.02)
    np.testing.assert_allclose(np.array([e.v[:2] for e in gps]), log.gps.v[:, :2], atol=0.01)
    assert not any(e.vertical or e.v[2] for e in gps)  # no climb rate invented
    odo = Odometry(load_backend(ck), fcfg, init="static")
    from aeroio.realtime.events import feed

    feed(odo, events)
    odo.finish()
    assert odo.start is not None and odo.start.north
    applied = {k for _, k, st in odo.aiding if st >= 1}
    assert {Kind.GPS_POSITION, Kind.GPS_VELOCITY, Kind.HEIGHT, Kind.MAGNETOMETER} <= applied
    assert np.linalg.norm(odo.state().p - res.p[-1]) < 0.3
