"""The MAVLink side of ``aeroio live`` and ``aeroio replay`` (``--mavlink URL``)."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import typer

if TYPE_CHECKING:
    from aeroio.filter.sensors.mag import MagCalibration

PwmRange = tuple[float, float]


def save_trajectory(path: Path, rows: list) -> None:
    """The states a stream produced (t, p, q x,y,z,w, world frame) as a TUM file."""
    import numpy as np

    from aeroio.tables import write_tum

    path.parent.mkdir(parents=True, exist_ok=True)
    r = np.array(rows, np.float64).reshape(-1, 8)
    write_tum(path, r[:, 0], r[:, 1:4], r[:, 4:])
    typer.echo(f"  wrote {path}")


def live_mavlink(url: str, out_url: str | None, load, frame: str, vision: bool,
                 system: int | None, pwm_range: PwmRange, timeout: float,
                 output: Path | None, mag_calibration: MagCalibration | None = None) -> None:
    """Companion-computer odometry: an autopilot's IMU and ESC stream in, ODOMETRY back
    (the magnetometer through ``mag_calibration`` when given).
    ``load()`` gives the backend and filter settings; it runs once the link is open, so that
    the kernel keeps what the autopilot sends while the model loads (an export on first use,
    the warm-up) instead of dropping it."""
    import numpy as np

    from aeroio.choices import parse_choice
    from aeroio.realtime.mavlink.decode import MavlinkDecoder, RotorSource
    from aeroio.realtime.mavlink.encode import odometry_message
    from aeroio.realtime.mavlink.link import (
        MavlinkSource,
        link_address,
        open_link,
        serve_mavlink,
        write,
    )
    from aeroio.realtime.mavlink.options import OdometryFrame, OutputOptions
    from aeroio.realtime.odometry import Odometry, warm_up

    options = OutputOptions(parse_choice(OdometryFrame, frame, "--odometry-frame"), vision)
    if system is not None and not 1 <= system <= 255:
        raise typer.BadParameter(f"must be 1..255, got {system}", param_hint="--system-id")
    conn = open_link(url, "--mavlink")
    try:
        back = open_link(out_url, "--mavlink-out") if out_url else conn
        typer.echo(f"MAVLink on {link_address(conn)}")
        backend, fcfg = load()
        cfg = backend.cfg
        rotors = (RotorSource.none if not cfg.uses_rotors
                  else RotorSource.command if backend.command else RotorSource.speed)
        decoder = MavlinkDecoder(rotors, cfg.n_motors, pwm_range, system)
        # before the stream is read, so that nothing queues behind a first, compiling update
        odometry_message(warm_up(backend, fcfg), 0, np.zeros(3), "ned", 0, 100)
    except BaseException:
        conn.close()
        raise
    source = MavlinkSource(conn, decoder, timeout)
    rows: list = []
    kind = ("no rotor input (IMU only)" if rotors == RotorSource.none
            else f"{rotors.value} rotor input ({cfg.n_motors} motors)")
    typer.echo(f"  {kind}, network on {type(backend).__name__}; odometry to "
               f"{'the stream' if back is conn else out_url}")
    try:
        stats = serve_mavlink(
            lambda: Odometry(backend, fcfg, init="static", mag_calibration=mag_calibration),
            source,
            lambda buf: write(back, buf), options,
            on_sent=(lambda s, _: rows.append(np.concatenate([[s.t], s.p, s.q])))
            if output else None,
            on_status=lambda line: typer.echo(line, err=True))
    except KeyboardInterrupt:
        source.stop()
        stats = decoder.stats
        stats.ended_by = "interrupt"
    finally:
        conn.close()
        if back is not conn:
            back.close()
    typer.echo(stats.summary())
    if stats.ignored:
        typer.echo("  not used: " + ", ".join(f"{k} {v}" for k, v in sorted(stats.ignored.items())))
    if output is not None:
        save_trajectory(output, rows)


def replay_mavlink(flight, url: str, stack: str, pwm_range: PwmRange, speed: float | None,
                   linger: float) -> None:
    """Stream a log as an autopilot would; count the ODOMETRY that comes back."""
    from aeroio.choices import parse_choice
    from aeroio.realtime.mavlink.encode import autopilot_messages
    from aeroio.realtime.mavlink.link import open_link, stream_log
    from aeroio.realtime.mavlink.options import Stack

    kind = parse_choice(Stack, stack, "--stack")
    conn = open_link(url, "--mavlink")
    try:
        sent, got = stream_log(conn, autopilot_messages(flight, kind, pwm_range), speed,
                               linger=linger)
    finally:
        conn.close()
    pace = "as fast as the link takes them" if speed is None else f"at {speed:g}× real time"
    typer.echo(f"sent {sent} MAVLink messages ({kind.value}) {pace}; received {got} ODOMETRY")
