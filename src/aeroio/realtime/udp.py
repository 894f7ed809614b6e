"""Live input/output over UDP: newline-delimited JSON datagrams (one message per line).

Input messages (flight computer → aeroio)::

    {"type": "imu", "t": 12.345, "acc": [ax, ay, az], "gyr": [gx, gy, gz]}   # s, m/s², rad/s, FLU
    {"type": "rotor", "t": 12.343, "rad_s": [w1, w2, w3, w4]}              # or "rpm": [...]
    {"type": "gps", "t": 12.3, "p": [e, n, u], "v": [ve, vn, vu]}          # m, m/s ENU
                                            # ("vertical": false: vu not measured)
    {"type": "baro", "t": 12.31, "height": 131.2}                          # m, any datum
    {"type": "mag", "t": 12.32, "field": [mx, my, mz]}                     # µT body FLU
    {"type": "end"}                                                        # stop listening

Output (aeroio → the reply address), after every IMU sample once initialised::

    {"t": ..., "p": [x, y, z], "q": [qx, qy, qz, qw], "v": [vx, vy, vz], "flags": {...}}

Only loopback or the addresses a user configures are used; nothing is contacted otherwise.

A stream must keep flying: a malformed datagram, or a sample the odometry refuses (out of order,
not finite, wrong motor count), is dropped and counted (:class:`LiveStats`), never the end of
the session; the one-line error contract belongs to files and options.
"""

from __future__ import annotations

import json
import socket
from collections.abc import Iterator
from dataclasses import asdict, dataclass
from typing import Protocol

import numpy as np

from aeroio.errors import AeroioError
from aeroio.geometry import RPM_TO_RAD_S
from aeroio.realtime.events import (
    BaroEvent,
    Event,
    GpsEvent,
    ImuEvent,
    MagEvent,
    RotorEvent,
    feed,
)
from aeroio.realtime.odometry import Odometry, State


def parse_message(line: str) -> Event | None:
    """One JSON line → event (None for "end"); malformed input is one :class:`AeroioError`."""
    try:
        m = json.loads(line)
        kind = m["type"]
        if kind == "end":
            return None
        if isinstance(m["t"], bool):
            raise ValueError("t must be a number")
        t = float(m["t"])
        if not np.isfinite(t):
            raise ValueError("t is not finite")
        if kind == "imu":
            acc, gyr = np.asarray(m["acc"], float), np.asarray(m["gyr"], float)
            if acc.shape != (3,) or gyr.shape != (3,):
                raise ValueError("acc and gyr need 3 values")
            if not (np.all(np.isfinite(acc)) and np.all(np.isfinite(gyr))):
                raise ValueError("acc or gyr not finite")
            return ImuEvent(t, acc, gyr)
        if kind == "rotor":
            w = (np.asarray(m["rad_s"], float) if "rad_s" in m
                 else np.asarray(m["rpm"], float) * RPM_TO_RAD_S)
            if w.ndim != 1 or w.size == 0 or not np.all(np.isfinite(w)):
                raise ValueError("rotor speeds must be a non-empty list of finite numbers")
            return RotorEvent(t, w)
        if kind in ("gps", "mag"):
            keys = ("p", "v") if kind == "gps" else ("field",)
            x = [np.asarray(m[k], float) for k in keys]
            if any(a.shape != (3,) or not np.all(np.isfinite(a)) for a in x):
                raise ValueError(f"{', '.join(keys)} need 3 finite values")
            if kind == "mag":
                return MagEvent(t, x[0])
            vertical = m.get("vertical", True)
            if not isinstance(vertical, bool):
                raise ValueError("vertical must be true or false")
            return GpsEvent(t, x[0], x[1], vertical)
        if kind == "baro":
            h = m["height"]
            if isinstance(h, bool) or not np.isfinite(float(h)):
                raise ValueError("height must be a finite number")
            return BaroEvent(t, float(h))
        raise ValueError(f"unknown type {kind!r}")
    except (ValueError, KeyError, TypeError, json.JSONDecodeError) as e:
        raise AeroioError(f"bad live message {line[:80]!r}: {e}") from None


class SensorSource(Protocol):
    """The input-adapter interface: anything that yields sensor events in arrival order
    (a UDP socket, a serial port, a file being written by a flight computer)."""

    def events(self) -> Iterator[Event]: ...


@dataclass
class LiveStats:
    """What a live session received and what became of it."""

    messages: int = 0
    """Lines received."""
    malformed: int = 0
    """Lines that were not a valid message (dropped)."""
    imu: int = 0
    """IMU samples processed."""
    rotor: int = 0
    """Rotor packets accepted."""
    rejected: int = 0
    """Samples the odometry refused (out of order, not finite, wrong shape; dropped)."""
    ended_by: str = "timeout"
    """"end message", "timeout" or "end of input"."""
    first_problem: str = ""
    """The first dropped line's problem, for the summary."""
    buffer_bytes: int = 0
    """Receive buffer the kernel granted (bursts beyond it are lost before aeroio sees them)."""
    datagrams: int = 0
    """Datagrams the receiver thread took off the socket (ahead of what was processed)."""

    def note(self, problem: str) -> None:
        if not self.first_problem:
            self.first_problem = problem

    def summary(self) -> str:
        s = (f"{self.messages} messages: {self.imu} IMU samples, {self.rotor} rotor packets; "
             f"{self.malformed} malformed and {self.rejected} refused (dropped); ended by "
             f"{self.ended_by}")
        return s + (f"; first problem: {self.first_problem}" if self.first_problem else "")


def parse_lines(lines, stats: LiveStats) -> Iterator[Event | None]:
    """Events of JSON ``lines``; malformed ones are dropped and counted in ``stats``; None (and
    stop) at an "end" message."""
    for line in lines:
        if not line.strip():
            continue
        stats.messages += 1
        try:
            ev = parse_message(line)
        except AeroioError as e:
            stats.malformed += 1
            stats.note(str(e))
            continue
        if ev is None:
            stats.ended_by = "end message"
            yield None
            return
        yield ev


class LineSource:
    """A :class:`SensorSource` over JSON lines already at hand (a file, a list, a pipe)."""

    def __init__(self, lines) -> None:
        self.lines = lines
        self.stats = LiveStats(ended_by="end of input")

    def events(self) -> Iterator[Event]:
        for ev in parse_lines(self.lines, self.stats):
            if ev is None:
                return
            yield ev


class UdpJsonSource:
    """Events from newline-delimited JSON datagrams on ``host:port`` (a :class:`SensorSource`).
    Malformed lines are dropped and counted in ``stats``."""

    def __init__(self, host: str = "127.0.0.1", port: int = 9870, timeout: float = 5.0,
                 buffer_bytes: int = 8 << 20) -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        # a large receive buffer absorbs bursts while a network update runs
        self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, buffer_bytes)
        self.sock.bind((host, port))
        self.sock.settimeout(timeout)
        self.address = self.sock.getsockname()
        self.stats = LiveStats(buffer_bytes=self.sock.getsockopt(socket.SOL_SOCKET,
                                                                 socket.SO_RCVBUF))

    def events(self) -> Iterator[Event]:
        """Yield events until an "end" message or ``timeout`` s without data. A receiver thread
        drains the socket into memory while the odometry works, so that a burst larger than
        the kernel's buffer is not lost while a network update runs."""
        import queue
        import threading

        q: queue.Queue = queue.Queue()
        stop = threading.Event()

        def receive() -> None:
            while not stop.is_set():
                try:
                    data, _ = self.sock.recvfrom(65536)
                except TimeoutError:
                    q.put(None)
                    return
                except OSError:  # socket closed
                    q.put(None)
                    return
                self.stats.datagrams += 1
                q.put(data)

        rx = threading.Thread(target=receive, daemon=True)
        rx.start()
        try:
            while True:
                data = q.get()
                if data is None:
                    self.stats.ended_by = "timeout"
                    return
                for ev in parse_lines(data.decode("utf-8", errors="replace").splitlines(),
                                      self.stats):
                    if ev is None:
                        return
                    yield ev
        finally:
            stop.set()

    def close(self) -> None:
        self.sock.close()


class UdpJsonSink:
    """Writes states as JSON lines to ``host:port``."""

    def __init__(self, host: str, port: int) -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.target = (host, port)

    def send(self, s: State) -> None:
        msg = {"t": s.t, "p": s.p.tolist(), "q": s.q.tolist(), "v": s.v.tolist(),
               "flags": {k: v for k, v in asdict(s.health).items()}}
        self.sock.sendto((json.dumps(msg) + "\n").encode(), self.target)

    def close(self) -> None:
        self.sock.close()


def serve(odo: Odometry, source: SensorSource, sink: UdpJsonSink | None = None,
          on_state=None) -> LiveStats:
    """Run the odometry on live events; samples it refuses are dropped and counted. Returns the
    source's :class:`LiveStats` (a fresh one for sources without)."""
    stats = getattr(source, "stats", None) or LiveStats()

    def refused(_: Event, e: AeroioError) -> None:
        stats.rejected += 1
        stats.note(str(e))

    def took(ev: Event, s: State | None, _: float) -> None:
        if isinstance(ev, RotorEvent):
            stats.rotor += 1
            return
        stats.imu += 1
        if s is not None:
            if sink is not None:
                sink.send(s)
            if on_state is not None:
                on_state(s)

    feed(odo, source.events(), took, refused)
    return stats
