"""``aeroio inspect`` and ``aeroio convert``: look at a flight log, write the native format."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from aeroio.cli.app import app
from aeroio.cli.options import FormatOpt, MappingOpt, MaxImuGapOpt, SessionOpt, read_input

RotorGapOpt = Annotated[float | None, typer.Option(
    "--max-rotor-gap", help="Longest rotor-telemetry gap bridged by interpolation, s "
    "(default 0.25).")]


REFERENCE = {
    "px4": "the flight controller's fused estimate (not motion capture: expect metres of "
           "error in it)",
    "ardupilot": "the flight controller's fused estimate (not motion capture)",
    "px4-gps": "the GPS receiver's velocity (attitude and position from the FC's estimate)",
    "ardupilot-gps": "the GPS receiver's velocity (attitude and position from the FC's "
                     "estimate)",
    "blackbox": "motion capture relayed by the flight controller",
    "crazyflie": "motion-capture position, onboard attitude",
    "dido": "motion capture", "blackbird": "motion capture", "neurobem": "motion capture",
    "sim": "the simulator's truth",
}
"""What each reader's reference is, in words (inspect's ``reference`` line)."""

SLOW_ROTOR_HZ = 20.0
"""Hz: rotor telemetry slower than this is flagged (the network sees a 1 s window)."""


def load(path: Path, fmt: str | None, mapping: Path | None, imu_gap: float | None,
         rotor_gap: float | None, session: int | None = None):
    from aeroio.log.clean import GapPolicy

    policy = None
    if rotor_gap is not None:
        if not rotor_gap > 0:
            from aeroio.errors import AeroioError

            raise AeroioError(f"--max-rotor-gap must be > 0 s, got {rotor_gap}")
        policy = GapPolicy(rotors=rotor_gap)
    return read_input(path, fmt, imu_gap, session, mapping=mapping, policy=policy)


def latency_line(log) -> str:
    """inspect's line on how late the rotor input is against the IMU: the lag at which the
    thrust explains the accelerometer best (:func:`aeroio.sim.identify_sensors.latency_of`),
    and the model option that takes it out."""
    from aeroio.sim.identify_sensors import LAGS, LATENCY_MIN_S, LATENCY_STEP_S, telemetry_latency

    what, lags = ("motor commands", "lag") if log.rotors.command else ("rotor telemetry", "lags")
    head = "  rotor latency   "
    if log.duration < LATENCY_MIN_S:
        return f"{head}not measured (the log is under {LATENCY_MIN_S:.0f} s)"
    lag, _ = telemetry_latency([log])
    if lag is None:
        return (f"{head}not resolved (the residual of the thrust's fit to the accelerometer is "
                f"flat over {LAGS[0] * 1e3:.0f}..{LAGS[-1] * 1e3:.0f} ms: thrust too steady, or "
                "rotor data too coarse)")
    ms = f"{head}{abs(lag) * 1e3:.1f} ms: "
    if lag < 0:
        return (f"{ms}the IMU lags the {what} (thrust fit; an IMU filter's delay, which "
                "rotor_delay cannot take out)")
    if lag < LATENCY_STEP_S:
        return (f"{ms}the {what} {lags} the IMU (thrust fit), under one 100 Hz grid step: "
                "nothing to take out")
    d = round(lag, 3)
    return (f"{ms}the {what} {lags} the IMU (thrust fit); a model trained with rotor_delay = {d:g} "
            f"s takes it out (aeroio adapt --rotor-delay {d:g}; keep it where the held-back "
            "error drops)")


def summary(log) -> list[str]:
    """Lines describing a log: span, rates, speeds, rotor range, checks, gaps, repairs."""
    import numpy as np

    from aeroio.geometry import median_rate
    from aeroio.log.checks import check_conventions, flight_intervals
    from aeroio.models.recommend import recommend, rotors_usable
    from aeroio.models.shipped import available

    lines = [f"{log.name}  (source {log.source}, platform {log.platform.name}"
             + (f", {log.platform.mass} kg" if log.platform.mass else "") + ")",
             f"  common span     {log.duration:.2f} s  [{log.t0:.3f}, {log.t1:.3f}]"]
    streams = log.streams()
    for name in ("imu", "rotors", "gt"):
        if name not in streams:
            lines.append(f"  {name:<6} absent" + ("  (IMU-only models only)" if name == "rotors"
                                                  else "  (no metrics, no training)"))
            continue
        s = streams[name]
        dt = np.diff(s.t)
        lines.append(f"  {name:<6} rate     {1 / np.median(dt):7.1f} Hz  ({s.t.size} samples, "
                     f"longest gap {dt.max() * 1e3:.1f} ms)")
    sensors = log.sensors()
    for name, what in (("mag", "magnetometer"), ("baro", "barometer"), ("gps", "GPS")):
        if name not in sensors:
            lines.append(f"  {name:<6} absent  (no {what} updates)")
            continue
        s = sensors[name]
        dt = np.diff(s.t)
        lines.append(f"  {name:<6} rate     {1 / np.median(dt):7.1f} Hz  ({s.t.size} samples, "
                     f"{s.t[0]:.2f}..{s.t[-1]:.2f} s; fused by `aeroio run` unless --no-{name})")
    if log.gt is not None:
        lines.append(f"  reference       {REFERENCE.get(log.source, 'as the log maps it')}")
    how, spans = flight_intervals(log)
    shown = ", ".join(f"{a:.1f}..{b:.1f} s" for a, b in spans[:6]) + (
        f" (+{len(spans) - 6} more)" if len(spans) > 6 else "")
    lines.append(f"  in flight       {shown or 'never'}  ({how})")
    if log.rotors is not None and not rotors_usable(log):
        lines.append("  warning         rotor telemetry never turns (stationary or not "
                     "recorded): not usable as rotor input")
    if log.gt is not None:
        speed = np.linalg.norm(log.gt.v, axis=1)
        lines.append(f"  speed           {speed.min():.2f} .. {speed.max():.2f} m/s")
    if log.rotors is not None and log.rotors.command:
        r = log.rotors.speed
        lines.append(f"  motor command   {r.min():.2f} .. {r.max():.2f} of full, "
                     f"{log.rotors.n_motors} motors (no rotor speeds: the commands are the "
                     "rotor input)")
    elif log.rotors is not None:
        r = log.rotors.speed
        kind = " (collective: equal per-motor equivalent)" if log.rotors.collective else ""
        lines.append(f"  rotor speed     {r.min():.0f} .. {r.max():.0f} rad/s, "
                     f"{log.rotors.n_motors} motors{kind}")
        rate = median_rate(log.rotors.t)
        if rate < SLOW_ROTOR_HZ:
            lines.append(f"  warning         rotor telemetry at {rate:.1f} Hz is too slow for the "
                         f"network's rotor input (≥ {SLOW_ROTOR_HZ:.0f} Hz; log it faster: "
                         "docs/formats.md)")
    if log.rotors is not None and log.gt is not None and rotors_usable(log):
        lines.append(latency_line(log))
    rep = check_conventions(log)
    f = rep.hover_force
    lines.append(f"  hover force     ({f[0]:+.2f}, {f[1]:+.2f}, {f[2]:+.2f}) m/s² body over "
                 f"{rep.hover_samples} samples")
    if rep.accel_correlation is not None:
        c = rep.accel_correlation
        lines.append(f"  GT/IMU accel    correlation x {c[0]:.3f}  y {c[1]:.3f}  z {c[2]:.3f}"
                     + ("" if rep.min_correlation is not None else
                        "  (informational: the reference is the FC's estimate)"
                        if rep.rate_correlation is None else
                        "  (informational: a slow reference; judged on the attitude rate)"))
    if rep.rate_correlation is not None:
        r = rep.rate_correlation
        lines.append(f"  GT rate/gyro    correlation x {r[0]:.3f}  y {r[1]:.3f}  z {r[2]:.3f}")
    lines.append("  checks          " + ("pass" if rep.passed else "FAIL"))
    lines += [f"    - {p}" for p in rep.problems()]
    lines += [f"  conversion      {c if len(c) < 160 else c[:157] + '...'}"
              for c in log.conversions]
    lines += [f"  repair          {r}" for r in log.repairs] or ["  repairs         none"]
    rec = recommend(log, available())
    lines.append(f"recommended model: {rec.model}  ({rec.why})")
    return lines


@app.command()
def inspect(
    log: Annotated[Path, typer.Argument(help="Flight log (file or folder).")],
    fmt: FormatOpt = None, mapping: MappingOpt = None, max_imu_gap: MaxImuGapOpt = None,
    max_rotor_gap: RotorGapOpt = None, session: SessionOpt = None,
) -> None:
    """Print duration, rates, speed and rotor-speed ranges, the convention checks, gaps and
    repairs of a flight log. Exits 1 when a convention check fails."""
    lines = summary(load(log, fmt, mapping, max_imu_gap, max_rotor_gap, session))
    typer.echo("\n".join(lines))
    if "  checks          FAIL" in lines:
        raise typer.Exit(1)


@app.command()
def convert(
    log: Annotated[Path, typer.Argument(help="Flight log (file or folder).")],
    output: Annotated[Path, typer.Option("-o", "--output", help="Native HDF5 file to write (a "
                                         "folder: NAME.h5 in it).")],
    fmt: FormatOpt = None, mapping: MappingOpt = None, max_imu_gap: MaxImuGapOpt = None,
    max_rotor_gap: RotorGapOpt = None, session: SessionOpt = None,
) -> None:
    """Convert any supported log to aeroio's native HDF5 format."""
    from aeroio.log.native import write_native

    flight = load(log, fmt, mapping, max_imu_gap, max_rotor_gap, session)
    if output.is_dir():
        output = output / f"{flight.name}.h5"
    if output.resolve() == log.resolve():
        from aeroio.errors import LogError

        raise LogError("output would overwrite the input", file=str(output))
    write_native(flight, output)
    typer.echo(f"wrote {output} ({flight.duration:.1f} s, {flight.source})")
