"""Live input/output over UDP: newline-delimited JSON datagrams (one message per line).

Input messages (flight computer → aeroio)::

    {"type": "imu", "t": 12.345, "acc": [ax, ay, az], "gyr": [gx, gy, gz]}   # s, m/s², rad/s, FLU
    {"type": "rotor", "t": 12.343, "rad_s": [w1, w2, w3, w4]}              # or "rpm": [...]
    {"type": "end"}                                                        # stop listening

Output (aeroio → the reply address), after every IMU sample once initialised::

    {"t": ..., "p": [x, y, z], "q": [qx, qy, qz, qw], "v": [vx, vy, vz], "flags": {...}}

Only loopback or the addresses a user configures are used; nothing is contacted otherwise.
"""

from __future__ import annotations

import json
import socket
from collections.abc import Iterator
from dataclasses import asdict, dataclass
from typing import Protocol

import numpy as np

from aeroio.errors import AeroioError
from aeroio.realtime.odometry import Odometry, State

RPM_TO_RAD_S = 2 * np.pi / 60


@dataclass(frozen=True)
class ImuEvent:
    t: float
    acc: np.ndarray
    gyr: np.ndarray


@dataclass(frozen=True)
class RotorEvent:
    t: float
    speed: np.ndarray
    """rad/s."""


def parse_message(line: str) -> ImuEvent | RotorEvent | None:
    """One JSON line → event (None for "end"); malformed input is one :class:`AeroioError`."""
    try:
        m = json.loads(line)
        kind = m["type"]
        if kind == "end":
            return None
        t = float(m["t"])
        if kind == "imu":
            acc, gyr = np.asarray(m["acc"], float), np.asarray(m["gyr"], float)
            if acc.shape != (3,) or gyr.shape != (3,):
                raise ValueError("acc and gyr need 3 values")
            return ImuEvent(t, acc, gyr)
        if kind == "rotor":
            if "rad_s" in m:
                return RotorEvent(t, np.asarray(m["rad_s"], float))
            return RotorEvent(t, np.asarray(m["rpm"], float) * RPM_TO_RAD_S)
        raise ValueError(f"unknown type {kind!r}")
    except (ValueError, KeyError, TypeError, json.JSONDecodeError) as e:
        raise AeroioError(f"bad live message {line[:80]!r}: {e}") from None


class SensorSource(Protocol):
    """The input-adapter interface: anything that yields IMU and rotor events in arrival order
    (a UDP socket, a serial port, a file being written by a flight computer)."""

    def events(self) -> Iterator[ImuEvent | RotorEvent]: ...


class UdpJsonSource:
    """Events from newline-delimited JSON datagrams on ``host:port`` (a :class:`SensorSource`)."""

    def __init__(self, host: str = "127.0.0.1", port: int = 9870, timeout: float = 5.0,
                 buffer_bytes: int = 4 << 20) -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        # a large receive buffer absorbs bursts while a network update runs
        self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, buffer_bytes)
        self.sock.bind((host, port))
        self.sock.settimeout(timeout)
        self.address = self.sock.getsockname()

    def events(self) -> Iterator[ImuEvent | RotorEvent]:
        """Yield events until an "end" message or ``timeout`` s without data."""
        while True:
            try:
                data, _ = self.sock.recvfrom(65536)
            except TimeoutError:
                return
            for line in data.decode("utf-8", errors="replace").splitlines():
                if not line.strip():
                    continue
                ev = parse_message(line)
                if ev is None:
                    return
                yield ev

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
          on_state=None) -> int:
    """Run the odometry on live events; return the number of IMU samples processed."""
    n = 0
    for ev in source.events():
        if isinstance(ev, RotorEvent):
            odo.add_rotor(ev.t, ev.speed)
            continue
        s = odo.add_imu(ev.t, ev.acc, ev.gyr)
        n += 1
        if s is not None:
            if sink is not None:
                sink.send(s)
            if on_state is not None:
                on_state(s)
    return n
