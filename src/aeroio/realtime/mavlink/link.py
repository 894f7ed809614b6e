"""MAVLink links: aeroio on a companion computer (``aeroio live --mavlink``) and a log streamed
as an autopilot would (``aeroio replay --mavlink``).

pymavlink opens the link (UDP, TCP or serial) and carries the bytes; a receiver thread drains
it into memory while the odometry works, so that a burst is not lost in the kernel's buffer
during a network update. Parsing, decoding and the odometry run in the caller's thread, in
arrival order.
"""

from __future__ import annotations

import os
import queue
import select
import socket
import struct
import threading
import time
from collections import deque
from collections.abc import Callable, Iterator
from typing import TYPE_CHECKING

import numpy as np

from aeroio.errors import AeroioError
from aeroio.geometry import US_TO_S
from aeroio.realtime.events import Event, ImuEvent, dispatch
from aeroio.realtime.mavlink.decode import LinkStats, MavlinkDecoder, Restart
from aeroio.realtime.mavlink.dialect import mavlink, pack
from aeroio.realtime.mavlink.encode import odometry_message, vision_messages
from aeroio.realtime.mavlink.options import OdometryFrame, OutputOptions

if TYPE_CHECKING:
    from aeroio.realtime.odometry import Odometry, State

SCHEMES = ("udpin:", "udpout:", "udp:", "tcp:", "tcpin:")
URL_FORMS = ("udpin:HOST:PORT, udpout:HOST:PORT, tcp:HOST:PORT, tcpin:HOST:PORT or a serial "
             "device DEVICE[,BAUD]")
RECEIVE_BUFFER = 8 << 20
"""Bytes of kernel receive buffer asked for on UDP links."""
FLOOD = 1000
"""Chunks waiting in the receive queue above which the input counts as a flood (the odometry
falls behind the link)."""
AEROIO_COMPONENT = mavlink.MAV_COMP_ID_VISUAL_INERTIAL_ODOMETRY
"""The component id aeroio sends as (within the autopilot's system)."""


def open_link(url: str, option: str = "--mavlink", baud: int = 921600):
    """A pymavlink connection for ``url`` (one of :data:`URL_FORMS`); a bad URL or a link that
    cannot open is one :class:`AeroioError` naming ``option``."""
    from pymavlink import mavutil

    url = url.strip()
    if not url.startswith(SCHEMES):  # a serial device (pymavlink's port, over pyserial)
        device, _, rate = url.partition(",")
        if not device or ":" in device or (rate and not rate.isdigit()):
            raise AeroioError(f"{option} {url!r}: not a MAVLink URL ({URL_FORMS})")
        if not os.path.exists(device):
            raise AeroioError(f"{option} {url!r}: not a MAVLink URL and no such serial device "
                              f"({URL_FORMS})")
        url, baud = device, int(rate or baud)
    else:
        host, sep, port = url.split(":", 1)[1].rpartition(":")
        if not sep or not host or not port.isdigit() or int(port) > 65535:
            raise AeroioError(f"{option} {url!r}: not a MAVLink URL ({URL_FORMS})")
    try:
        conn = mavutil.mavlink_connection(url, baud=baud, autoreconnect=True)
    except (OSError, ValueError) as e:
        raise AeroioError(f"{option} {url!r}: cannot open the link: {e}") from None
    sock = getattr(conn, "port", None)
    if url.startswith(("udpin:", "udp:", "udpout:")) and sock is not None:
        # a large receive buffer absorbs bursts while a network update runs
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, RECEIVE_BUFFER)
        if hasattr(socket, "SO_TIMESTAMPNS"):  # the kernel's arrival time of each datagram
            sock.setsockopt(socket.SOL_SOCKET, socket.SO_TIMESTAMPNS, 1)
    return conn


def receive(conn) -> tuple[bytes, float]:
    """The bytes waiting on ``conn`` and when they arrived (s, ``time.time``'s clock): for a
    UDP datagram the kernel's receive time (so that a busy process does not blur it), else
    now. A UDP server link learns its peers here, as pymavlink's own ``recv`` does."""
    sock = getattr(conn, "port", None)
    if isinstance(sock, socket.socket) and sock.type == socket.SOCK_DGRAM:
        try:
            data, anc, _, addr = sock.recvmsg(65536, 64)
        except BlockingIOError:
            return b"", time.time()
        arrival = None
        for level, kind, raw in anc:
            if level == socket.SOL_SOCKET and kind == getattr(socket, "SCM_TIMESTAMPNS", -1):
                sec, nsec = struct.unpack("ll", raw[:16])
                arrival = sec + nsec * 1e-9
        if getattr(conn, "udp_server", False):
            conn.clients.add(addr)
            conn.clients_last_alive[addr] = time.time()
        return data, time.time() if arrival is None else arrival
    data = conn.recv(65536)
    return (data.encode("latin-1") if isinstance(data, str) else bytes(data)), time.time()


def write(conn, buf: bytes) -> None:
    """Send ``buf`` on ``conn`` (a UDP server link sends to every peer that has sent to it;
    its peer set may grow in the receiver thread meanwhile: then once more)."""
    try:
        conn.write(buf)
    except RuntimeError:
        conn.write(buf)


def link_address(conn) -> str:
    """HOST:PORT a network link is bound to (for the user, and for port 0)."""
    sock = getattr(conn, "port", None)
    if sock is None or not hasattr(sock, "getsockname"):
        return str(getattr(conn, "address", "?"))
    host, port = sock.getsockname()[:2]
    return f"{host}:{port}"


class MavlinkSource:
    """Events of a MAVLink link (a :class:`~aeroio.realtime.udp.SensorSource`, plus
    :class:`~aeroio.realtime.mavlink.decode.Restart`): bytes from the link, parsed and decoded
    in arrival order until ``timeout`` s pass without data once data has come (before that it
    waits: aeroio may start before the autopilot; 0: never), or :meth:`stop`."""

    def __init__(self, conn, decoder: MavlinkDecoder, timeout: float = 10.0) -> None:
        self.conn = conn
        self.decoder = decoder
        self.stats = decoder.stats
        self.timeout = timeout
        self.parser = mavlink.MAVLink(None)
        self.parser.robust_parsing = True
        self._stop = threading.Event()
        self.backlog = 0
        """Chunks received and not yet parsed."""

    def stop(self) -> None:
        self._stop.set()

    def _receive(self, q: queue.Queue) -> None:
        fd = getattr(self.conn, "fd", None)
        idle_since = np.inf  # no timeout before the first data
        while not self._stop.is_set():
            try:
                ready = select.select([fd], [], [], 0.1)[0] if fd is not None else [True]
                data, arrival = receive(self.conn) if ready else (b"", 0.0)
            except OSError as e:  # the link went away: end as a timeout would
                self.stats.note(f"link error: {e}")
                break
            if data:
                idle_since = time.monotonic()
                q.put((data, arrival))
            elif self.timeout > 0 and time.monotonic() - idle_since > self.timeout:
                self.stats.ended_by = "timeout"
                break
        q.put(None)

    def events(self) -> Iterator[Event | Restart]:
        q: queue.Queue = queue.Queue()
        rx = threading.Thread(target=self._receive, args=(q,), daemon=True)
        rx.start()
        flooded = False
        try:
            while True:
                item = q.get()
                if item is None:
                    return
                chunk, arrival = item
                self.backlog = q.qsize()
                if self.backlog > FLOOD and not flooded:
                    self.stats.floods += 1
                flooded = self.backlog > FLOOD
                for msg in self.parser.parse_buffer(chunk) or ():
                    yield from self.decoder.decode(msg, arrival)
        finally:
            self._stop.set()


class Quality:
    """The ``quality`` (0..100) of the odometry sent: the share of the last ``window`` scheduled
    network updates the filter accepted, halved while the input is unhealthy (an IMU gap, or
    packets lost, corrupt or flooding within the last second of IMU time)."""

    def __init__(self, window: int = 20) -> None:
        self.outcomes: deque[bool] = deque(maxlen=window)
        self.trouble_until = -np.inf
        self._counts = (0, 0, 0)

    def update(self, health, stats: LinkStats, t: float) -> int:
        done = (health.updates, health.rejected + health.skipped)
        accepted = done[0] - self._counts[0]
        failed = done[1] - self._counts[1]
        self.outcomes.extend([True] * accepted + [False] * failed)
        link = stats.lost + stats.bad + stats.floods
        if health.imu_gap_last or link != self._counts[2]:
            self.trouble_until = t + 1.0
        self._counts = (*done, link)
        share = sum(self.outcomes) / len(self.outcomes) if self.outcomes else 1.0
        q = 100.0 * share * (0.5 if t < self.trouble_until else 1.0)
        return round(q)


def serve_mavlink(make_odometry: Callable[[], Odometry], source: MavlinkSource,
                  send: Callable[[bytes], None] | None,
                  options: OutputOptions = OutputOptions(),
                  on_sent: Callable[[State, int], None] | None = None,
                  on_status: Callable[[str], None] | None = None) -> LinkStats:
    """Run the odometry on a MAVLink source and send ``ODOMETRY`` (see
    :mod:`~aeroio.realtime.mavlink.encode`) through ``send`` after every network update (at
    least ``options.rate`` Hz), time-stamped with the IMU time it holds at. A gate recovery or
    an autopilot restart (a new odometry from ``make_odometry``) increments ``reset_counter``.
    ``on_sent(state, usec)`` sees each state sent; ``on_status(line)`` gets a health line every
    5 s of IMU time. Samples the odometry refuses are counted and dropped."""
    stats, dec = source.stats, source.decoder
    odo = make_odometry()
    packer = mavlink.MAVLink(None, srcSystem=1, srcComponent=AEROIO_COMPONENT)
    quality = Quality()
    frame: str | None = None if options.frame == OdometryFrame.auto else options.frame.value
    reset, recovered, scheduled = 0, 0, 0
    gyr, usec = np.zeros(3), 0
    t_sent = t_beat = t_status = -np.inf

    def out(msg) -> None:
        if send is not None:
            send(pack(msg, packer))

    for ev in source.events():
        if isinstance(ev, Restart):
            odo, quality = make_odometry(), Quality()
            reset, recovered, scheduled = reset + 1, 0, 0
            t_sent = t_beat = t_status = -np.inf
            continue
        try:
            dispatch(odo, ev)
            if isinstance(ev, ImuEvent):
                gyr, usec = ev.gyr, round(ev.t / US_TO_S)  # the autopilot's µs, exactly
        except AeroioError as e:
            stats.rejected += 1
            stats.note(str(e))
            continue
        if not odo.initialised:
            continue
        t = usec * US_TO_S  # the filter's time: the newest IMU sample it took
        if t - t_beat >= 1.0:  # a companion's heartbeat, on the IMU clock
            t_beat = t
            packer.srcSystem = dec.system or 1
            out(mavlink.MAVLink_heartbeat_message(
                mavlink.MAV_TYPE_ONBOARD_CONTROLLER, mavlink.MAV_AUTOPILOT_INVALID, 0, 0,
                mavlink.MAV_STATE_ACTIVE, 3))
        m = odo.health  # network updates run (accepted or gated) or skipped so far
        updated = m.updates + m.rejected + m.skipped != scheduled
        # an update waits up to the rotor hold for its telemetry: only a longer silence is a
        # stall that the fallback rate covers (else a state just before its update goes out)
        if not updated and t - t_sent < 1.0 / options.rate + odo.policy.hold:
            continue
        s = odo.state()
        h = s.health
        scheduled, t_sent = m.updates + m.rejected + m.skipped, t
        if h.recovered != recovered:
            reset, recovered = reset + h.recovered - recovered, h.recovered
        if frame is None:
            ardupilot = dec.autopilot.get(dec.system or 0) == mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA
            frame = "frd" if ardupilot else "ned"
        stats.frame = f"MAV_FRAME_LOCAL_{frame.upper()}"
        q = quality.update(h, stats, s.t)
        out(odometry_message(s, usec, gyr, frame, reset, q))
        if options.vision:
            for m in vision_messages(s, usec, frame, reset):
                out(m)
        stats.sent += 1
        if on_sent is not None:
            on_sent(s, usec)
        if on_status is not None and s.t - t_status >= 5.0:
            t_status = s.t
            on_status(f"t {s.t:9.2f} s  quality {q:3d}  updates "
                      f"{h.updates} gated {h.rejected} skipped {h.skipped}  IMU gaps "
                      f"{h.imu_gaps}  lost {stats.lost} bad {stats.bad} floods {stats.floods}")
    if odo.initialised:
        odo.finish()
    return stats


def stream_log(conn, messages, speed: float | None = 1.0,
               on_odometry: Callable[[object, float], None] | None = None,
               linger: float = 1.0) -> tuple[int, int]:
    """Send ``messages`` ((log time s, message) pairs, :func:`~aeroio.realtime.mavlink.encode.
    autopilot_messages`) over ``conn`` as an autopilot would: at ``speed`` × real time (None:
    as fast as possible), as system 1, component 1. Reads what comes back meanwhile and until
    ``linger`` s pass without any, calling ``on_odometry(message, arrival)`` for each ``ODOMETRY``
    (``arrival``: :func:`receive`'s, on ``time.time``'s clock).
    Returns (messages sent, ODOMETRY received)."""
    packer = mavlink.MAVLink(None, srcSystem=1, srcComponent=mavlink.MAV_COMP_ID_AUTOPILOT1)
    parser = mavlink.MAVLink(None)
    parser.robust_parsing = True
    got = 0

    def drain(wait: float = 0.0) -> None:
        nonlocal got
        fd = getattr(conn, "fd", None)
        while fd is not None and select.select([fd], [], [], wait)[0]:
            data, arrival = receive(conn)
            if not data:
                return
            for m in parser.parse_buffer(data) or ():
                if m.get_type() == "ODOMETRY":
                    got += 1
                    if on_odometry is not None:
                        on_odometry(m, arrival)
            wait = 0.0

    sent, t0_log, t0_wall = 0, None, time.perf_counter()
    for t, msg in messages:
        if t0_log is None:
            t0_log = t
        if speed is not None:
            due = t0_wall + (t - t0_log) / speed
            while (wait := due - time.perf_counter()) > 0:
                drain(wait)
        write(conn, pack(msg, packer))
        sent += 1
        if sent % 64 == 0:
            drain()
    end, seen = time.perf_counter() + linger, got
    while (left := end - time.perf_counter()) > 0:  # until `linger` s pass with nothing back
        drain(min(left, 0.05))
        if got != seen:
            end, seen = time.perf_counter() + linger, got
    return sent, got
