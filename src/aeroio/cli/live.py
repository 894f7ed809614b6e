"""``aeroio export``, ``aeroio replay`` and ``aeroio live``."""

from __future__ import annotations

import time
from pathlib import Path
from typing import TYPE_CHECKING, Annotated

import typer

from aeroio.cli.app import app
from aeroio.cli.options import (
    FormatOpt,
    MappingOpt,
    field_docs,
    filter_options,
    recommended_model,
)
from aeroio.realtime.mavlink.options import OutputOptions

if TYPE_CHECKING:
    from aeroio.filter.sensors.mag import MagCalibration

MAVLINK = "MAVLink (docs/live.md)"
PwmRangeOpt = Annotated[tuple[float, float], typer.Option(
    help="µs: the motor outputs' PWM range (motor commands over MAVLink).",
    rich_help_panel=MAVLINK)]


OUTPUT_DOCS = field_docs(OutputOptions)


def _backend_and_filter(model: str | None, filter_settings, kind: str = "torch"):
    """The backend for a shipped name, checkpoint or .onnx file, and its filter settings: the
    tuned ones (``X.json`` beside ``X.pt`` or ``X.onnx``) with the command's overrides."""
    from aeroio.choices import parse_choice
    from aeroio.models.shipped import resolve
    from aeroio.realtime.backends import BackendKind, load_backend

    path = resolve(model)
    net = path
    if parse_choice(BackendKind, kind, "--backend") == BackendKind.onnx and path.suffix != ".onnx":
        from aeroio.realtime.export import cached_export

        net = cached_export(path)  # made once, then kept
    return load_backend(net), filter_settings(path)


@app.command()
def export(
    checkpoint: Annotated[Path | None, typer.Argument(
        help="Checkpoint (.pt); default: the shipped model.")] = None,
    output: Annotated[Path, typer.Option("-o", "--output", help="ONNX file.")] =
    Path("model.onnx"),
) -> None:
    """Export a checkpoint to ONNX with the rotor normalisation baked in and a dynamic batch
    axis; checks that onnxruntime agrees with torch."""
    from aeroio.filter.settings import load_settings, save_settings
    from aeroio.models.shipped import resolve
    from aeroio.realtime.export import export_onnx, input_dims, max_abs_difference

    ck = resolve(checkpoint)
    path = export_onnx(ck, output)
    tuned = load_settings(ck)
    if tuned is not None:  # the model's filter settings travel with the exported graph
        save_settings(path, tuned, {"from": str(ck)})
    diff = max_abs_difference(ck, path)
    dims = input_dims(path)
    typer.echo(f"wrote {path}: inputs {dims}; max |torch − onnxruntime| = {diff:.2e}")


class _Latency:
    def __init__(self) -> None:
        self.samples: list[float] = []

    def add(self, dt: float) -> None:
        self.samples.append(dt)

    def text(self) -> str:
        import numpy as np

        if not self.samples:
            return "–"
        x = np.array(self.samples[-2000:]) * 1e3
        return f"p50 {np.percentile(x, 50):.3f} ms  p99 {np.percentile(x, 99):.3f} ms"


def _mag_calibration(path: Path | None) -> MagCalibration | None:
    """The calibration file given with --mag-calibration, or None."""
    if path is None:
        return None
    from aeroio.filter.sensors.mag import MagCalibration

    return MagCalibration.load(path)


@app.command()
@filter_options
def replay(
    log: Annotated[Path, typer.Argument(help="Flight log.")],
    model: Annotated[str | None, typer.Option(
        "--model", "-m", help="Shipped model name, checkpoint or .onnx; default: the one "
        "`aeroio inspect` recommends for the log (said), as `aeroio run` takes.")] = None,
    realtime: Annotated[bool, typer.Option(help="Play at wall-clock speed.")] = False,
    speed: Annotated[float, typer.Option(help="Playback speed factor with --realtime.")] = 1.0,
    init: Annotated[str, typer.Option(help="gt or static.")] = "gt",
    fmt: FormatOpt = None,
    mapping: MappingOpt = None,
    mag_calibration: Annotated[Path | None, typer.Option(
        "--mag-calibration", help="Magnetometer calibration (the NAME.mag.json `aeroio run` "
        "writes) instead of the one fitted on this log, as a live session takes it.")] = None,
    output: Annotated[Path | None, typer.Option(
        "-o", "--output", help="Write the streamed trajectory (TUM).")] = None,
    mcap: Annotated[Path | None, typer.Option(
        "--mcap", help="Also write the streamed estimate and the input streams as a ROS 2 bag "
        "(MCAP) folder for Foxglove/RViz.")] = None,
    mavlink: Annotated[str | None, typer.Option(
        "--mavlink", help="Instead: stream the log as an autopilot would, as MAVLink to this "
        "URL (e.g. udpout:127.0.0.1:14550; with --realtime at the log's own rate), and count "
        "the ODOMETRY that comes back.", rich_help_panel=MAVLINK)] = None,
    stack: Annotated[str, typer.Option(
        help="Autopilot to stream as with --mavlink: px4 (HIGHRES_IMU, ESC_STATUS) or ardupilot "
        "(HIGHRES_IMU, ESC_TELEMETRY_1_TO_4).", rich_help_panel=MAVLINK)] = "px4",
    pwm_range: PwmRangeOpt = (1000.0, 2000.0),
    linger: Annotated[float, typer.Option(
        help="With --mavlink: seconds to wait for ODOMETRY after the last message.",
        rich_help_panel=MAVLINK)] = 1.0,
    filter_settings=None,
) -> None:
    """Play a log through the streaming API, with a live status line and latency statistics;
    or, with --mavlink, stream it to a MAVLink peer (`aeroio live --mavlink`)."""
    from aeroio.cli.options import require_positive

    require_positive(speed=speed)
    if mavlink is not None:
        from aeroio.cli.mavlink import replay_mavlink
        from aeroio.readers import read_log

        for given, hint in ((model, "--model"), (output, "--output"), (mcap, "--mcap"),
                            (None if init == "gt" else init, "--init"),
                            (mag_calibration, "--mag-calibration")):
            if given is not None:
                raise typer.BadParameter("does not apply with --mavlink: the peer runs the "
                                         "odometry", param_hint=hint)
        require_positive(linger=linger)
        replay_mavlink(read_log(log, fmt, mapping=mapping), mavlink, stack, pwm_range,
                       speed if realtime else None, linger)
        return
    if init not in ("gt", "static"):
        raise typer.BadParameter(f"{init!r} is not one of gt, static", param_hint="--init")
    import numpy as np
    from rich.live import Live

    from aeroio.filter.init import from_ground_truth
    from aeroio.readers import read_log
    from aeroio.realtime.events import ImuEvent, feed, log_events
    from aeroio.realtime.odometry import Odometry

    flight = read_log(log, fmt, mapping=mapping)
    if model is None:  # as `aeroio run` chooses
        model = recommended_model(flight)
    backend, fcfg = _backend_and_filter(model, filter_settings)
    start = (from_ground_truth(flight, flight.t0, level=fcfg.level_at_rest) if init == "gt"
             else "static")
    cal = _mag_calibration(mag_calibration)
    if cal is None and flight.mag is not None and fcfg.mag:  # as `aeroio run` does, on the log
        from aeroio.filter.sensors.mag import calibrate

        cal = calibrate(flight)
    odo = Odometry(backend, fcfg, init=start, mag_calibration=cal,
                   rotor_command=None if flight.rotors is None else flight.rotors.command)
    lat = _Latency()
    rows = []
    t_log0 = min(flight.imu.t[0], flight.rotors.t[0] if flight.rotors is not None else np.inf)

    def paced(events):
        t_wall0 = time.perf_counter()
        for ev in events:
            wait = (ev.t - t_log0) / speed - (time.perf_counter() - t_wall0)
            if realtime and wait > 0:
                time.sleep(wait)
            yield ev

    with Live(refresh_per_second=8, transient=False) as live:
        def took(ev, s, seconds: float) -> None:
            if not isinstance(ev, ImuEvent):
                return
            lat.add(seconds)
            if s is None:
                return
            rows.append(np.concatenate([[s.t], s.p, s.q, s.v, s.ba, s.bg, np.diag(s.P)]))
            if len(rows) % 50 == 0:
                h = s.health
                live.update(f"t {s.t - t_log0:7.2f} s  p ({s.p[0]:+.2f}, {s.p[1]:+.2f}, "
                            f"{s.p[2]:+.2f}) m  |v| {np.linalg.norm(s.v):.2f} m/s  updates "
                            f"{h.updates} rejected {h.rejected} skipped {h.skipped}  per IMU "
                            f"sample {lat.text()}")

        feed(odo, paced(log_events(flight)), took, timer=time.perf_counter)
    h = odo.state().health
    typer.echo(f"{len(rows)} states, {h.updates} network updates ({h.rejected} rejected, "
               f"{h.recovered} gate recoveries, {h.skipped} skipped, {h.late_dropped} late rotor "
               f"packets, {h.imu_gaps} IMU gaps); per IMU sample {lat.text()}")
    if flight.gt is not None and rows:
        from aeroio.eval.metrics import compute

        a = np.array(rows)
        m = compute(a[:, 0], a[:, 1:4], a[:, 8:11], flight.gt, a[:, 4:8],
                    align="none" if init == "gt" else "yaw")
        typer.echo(f"  ATE {m.ate:.3f} m  RTE {m.rte:.3f} m  AVE {m.ave:.3f} m/s  "
                   f"attitude {m.att_deg:.2f}°")
    if output is not None:
        from aeroio.cli.mavlink import save_trajectory

        save_trajectory(output, [r[:8] for r in rows])
    if mcap is not None and rows:
        from aeroio.eval.mcap import write_mcap
        from aeroio.filter.ekf import FilterResult
        from aeroio.filter.kinds import NX
        from aeroio.filter.state import InitialState

        a = np.array(rows)
        first = InitialState(a[0, 0], a[0, 4:8], a[0, 8:11], a[0, 1:4], how="streaming")
        res = FilterResult(a[:, 0], a[:, 4:8], a[:, 8:11], a[:, 1:4], a[:, 11:14], a[:, 14:17],
                           a[:, 17:17 + NX], np.zeros((0, 7)), fcfg, first, odo.state().P)
        typer.echo(f"  MCAP for Foxglove/RViz: {write_mcap(mcap, flight, res)}")


@app.command()
@filter_options
def live(
    listen: Annotated[str, typer.Option(help="HOST:PORT to receive JSON lines on.")] =
    "127.0.0.1:9870",
    reply: Annotated[str | None, typer.Option(help="HOST:PORT to send states to.")] = None,
    model: Annotated[str | None, typer.Option(
        "--model", "-m", help="Shipped model name, checkpoint or .onnx; default shipped.")] = None,
    timeout: Annotated[float, typer.Option(
        help="Stop after this many idle seconds (with --mavlink: once the stream has begun; "
        "0: never, as on a vehicle whose autopilot may reboot).")]
    = 10.0,
    output: Annotated[Path | None, typer.Option(
        "-o", "--output", help="Also write the states sent (TUM, aeroio's world frame).")] =
    None,
    mavlink: Annotated[str | None, typer.Option(
        "--mavlink", help="Read the autopilot's MAVLink stream here instead (HIGHRES_IMU or "
        "SCALED_IMU; ESC_TELEMETRY_1_TO_4 or ESC_STATUS, or SERVO_OUTPUT_RAW / "
        "ACTUATOR_OUTPUT_STATUS for command models) and send ODOMETRY back: udpin:HOST:PORT, "
        "udpout:HOST:PORT, tcp:HOST:PORT or DEVICE[,BAUD].", rich_help_panel=MAVLINK)] = None,
    mavlink_out: Annotated[str | None, typer.Option(
        "--mavlink-out", help="Send the odometry to this URL instead of back to the stream.",
        rich_help_panel=MAVLINK)] = None,
    odometry_frame: Annotated[str, typer.Option(
        help=OUTPUT_DOCS["frame"], rich_help_panel=MAVLINK)] = "auto",
    vision_messages: Annotated[bool, typer.Option(
        help=OUTPUT_DOCS["vision"], rich_help_panel=MAVLINK)] = False,
    system_id: Annotated[int | None, typer.Option(
        help="The autopilot's MAVLink system id (default: the first that sends an IMU).",
        rich_help_panel=MAVLINK)] = None,
    pwm_range: PwmRangeOpt = (1000.0, 2000.0),
    backend: Annotated[str, typer.Option(
        help="onnx: onnxruntime on the model's ONNX export (made once, then cached; the "
        "fastest) or torch. An .onnx model always runs on onnxruntime.")] = "onnx",
    mag_calibration: Annotated[Path | None, typer.Option(
        "--mag-calibration", help="Magnetometer calibration to fuse the field through: the "
        "NAME.mag.json `aeroio run` writes for a log of this vehicle (default: the field as "
        "the autopilot calibrated it, scaled to unit over the start's half second).")] = None,
    filter_settings=None,
) -> None:
    """Live odometry from a flight computer: IMU and rotor packets in, poses out, as
    newline-delimited JSON over UDP (see aeroio.realtime.udp), or with --mavlink from and to an
    autopilot (docs/live.md). Starts with a static alignment on the first still second."""
    import numpy as np

    from aeroio.cli.options import host_port, require_positive
    from aeroio.realtime.odometry import Odometry
    from aeroio.realtime.udp import UdpJsonSink, UdpJsonSource, serve

    if mavlink is not None:
        if not timeout >= 0:
            raise typer.BadParameter(f"must be ≥ 0 (0: never), got {timeout}",
                                     param_hint="--timeout")
        from aeroio.cli.mavlink import live_mavlink

        if reply is not None:
            raise typer.BadParameter("is for JSON lines; with --mavlink the odometry goes back "
                                     "to the stream, or to --mavlink-out", param_hint="--reply")
        live_mavlink(mavlink, mavlink_out,
                     lambda: _backend_and_filter(model, filter_settings, backend),
                     odometry_frame, vision_messages, system_id, pwm_range, timeout, output,
                     _mag_calibration(mag_calibration))
        return
    if mavlink_out is not None:
        raise typer.BadParameter("needs --mavlink", param_hint="--mavlink-out")
    require_positive(timeout=timeout)
    cal = _mag_calibration(mag_calibration)
    host, port = host_port(listen, "--listen")
    dest = host_port(reply, "--reply") if reply else None
    src = UdpJsonSource(host, port, timeout)
    sink = UdpJsonSink(*dest) if dest else None
    net, fcfg = _backend_and_filter(model, filter_settings, backend)
    odo = Odometry(net, fcfg, init="static", mag_calibration=cal)
    typer.echo(f"listening on {src.address[0]}:{src.address[1]}")
    rows: list = []
    keep = (lambda s: rows.append(np.concatenate([[s.t], s.p, s.q]))) if output else None
    try:
        stats = serve(odo, src, sink, keep)
    finally:
        src.close()
        if sink:
            sink.close()
    typer.echo(stats.summary())
    if odo.initialised:
        h = odo.state().health
        typer.echo(f"{h.updates} network updates ({h.rejected} gated, {h.recovered} gate "
                   f"recoveries, {h.skipped} skipped), {h.imu_gaps} IMU gaps, "
                   f"{h.late_dropped} late rotor packets")
    if output is not None:
        from aeroio.cli.mavlink import save_trajectory

        save_trajectory(output, rows)
