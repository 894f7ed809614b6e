"""``aeroio run`` (EKF odometry over a log) and ``aeroio tune`` (the model's filter settings)."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from aeroio.cli.app import app
from aeroio.cli.options import (
    FormatOpt,
    MappingOpt,
    MaxImuGapOpt,
    SessionOpt,
    ShippedModelOpt,
    filter_options,
    read_input,
    recommended_model,
    say_if_compiling,
)
from aeroio.filter.config import InitMode, VelocitySource
from aeroio.models.precision import Precision

GATED_WARN = 0.05
"""`aeroio run` warns when more than this fraction of the updates was gated."""


@app.command("run")
@filter_options
def run_cmd(
    log: Annotated[Path, typer.Argument(help="Flight log.")],
    model: Annotated[str | None, typer.Option(
        "--model", "-m", help="Shipped model name (`aeroio models`) or checkpoint (.pt); "
        "default: the one `aeroio inspect` recommends for the log (said).")] = None,
    output: Annotated[Path, typer.Option("-o", "--output", help="Folder to write.")] =
    Path("out/run"),
    fmt: FormatOpt = None,
    mapping: MappingOpt = None,
    max_imu_gap: MaxImuGapOpt = None,
    session: SessionOpt = None,
    velocity_source: Annotated[VelocitySource, typer.Option(
        help="What updates the filter.")] = VelocitySource.network,
    init: Annotated[InitMode | None, typer.Option(
        help="How the filter starts (default: gt when the log has a reference, else static).")
    ] = None,
    start_position: Annotated[tuple[float, float, float] | None, typer.Option(
        help="Start position X Y Z, m world (--init static/given).")] = None,
    start_velocity: Annotated[tuple[float, float, float] | None, typer.Option(
        help="Start velocity X Y Z, m/s world (--init given).")] = None,
    start_yaw: Annotated[float | None, typer.Option(
        help="Start heading, degrees about world z (--init static/given).")] = None,
    gt_sigma: Annotated[float, typer.Option(help="gt-noisy noise, m/s.")] = 0.1,
    seed: Annotated[int, typer.Option(help="Seed of the gt-noisy noise.")] = 0,
    mcap: Annotated[bool, typer.Option(
        "--mcap", help="Also write the estimate and the input streams as a ROS 2 bag (MCAP) "
        "for Foxglove/RViz: OUTPUT/NAME-mcap/.")] = False,
    gps_outage: Annotated[str | None, typer.Option(
        metavar="T0[:T1]", help="Fuse GPS until T0 s (the log's clock, as the output "
        "timestamps), then run on without it — until T1 if given (GPS resumes), else to the end; "
        "the metrics then also give the error against time since the outage began.")] = None,
    precision: Annotated[Precision, typer.Option(
        help="The network's arithmetic: fp32, or bf16 where the CPU has bf16 units (about "
        "1.3× faster; it moves AVE by up to 1.5 % and ATE by up to 6 % on the shared logs, "
        "docs/results.md); fp32 on CPUs without them.")] = Precision.fp32,
    filter_settings=None,
) -> None:
    """EKF odometry over a log: writes the trajectory (TUM: t x y z qx qy qz qw), velocities,
    biases, covariance diagonals and update records; prints ATE/AVE when the log has ground
    truth. The filter uses the model's tuned settings (``aeroio tune``); options override them."""
    from aeroio.cli.options import parse_outage
    from aeroio.models.inference import Predictor
    from aeroio.models.shipped import resolve

    opts = dict(source=velocity_source, gt_sigma=gt_sigma, seed=seed,
                start_position=start_position, start_velocity=start_velocity,
                start_yaw=start_yaw, gps_outage=parse_outage(gps_outage))
    flights = read_input(log, fmt, max_imu_gap, session, parts=True, mapping=mapping)
    if model is None and velocity_source == "network":
        model = recommended_model(flights[0])
    elif model is not None and velocity_source == "network":
        from aeroio.models.recommend import other_vehicle
        from aeroio.models.shipped import available

        warning = other_vehicle(flights[0], model, available())
        if warning:
            typer.echo(f"note: {warning}")
    ckpt = resolve(model) if velocity_source == "network" else None
    cfg = filter_settings(ckpt)
    if len(flights) > 1:
        typer.echo(f"{log}: IMU gaps split the log into {len(flights)} parts; each is run on its "
                   f"own and written as {', '.join(f.name for f in flights)}")
    predictor = (Predictor.from_checkpoint(str(ckpt), precision=precision)
                 if ckpt is not None else None)
    if predictor is not None and precision != predictor.precision:
        typer.echo(f"  ({precision.value} asked, but this CPU has no {precision.value} units: "
                   f"the network runs in {predictor.precision.value})")
    for flight in flights:
        _run_one(flight, predictor, cfg, init, opts, output, mcap)


def _run_one(flight, predictor, cfg, init, opts: dict, output: Path, mcap: bool) -> None:
    """``aeroio run`` over one log (or one part of a split log)."""
    from aeroio.errors import AeroioError
    from aeroio.eval.metrics import compute
    from aeroio.filter.pipeline import OdometryOptions, run_odometry
    from aeroio.log.types import reference_kind

    if init is None:
        init = InitMode.gt if flight.gt is not None else InitMode.static
        if flight.gt is None:
            from aeroio.filter.init import static_start

            try:
                static_start(flight)
                typer.echo("  (no reference in the log: starting static — gravity alignment "
                           "and gyro bias from the first second, heading 0)")
            except AeroioError as e:
                init = InitMode.given
                why = str(e).split(": ", 1)[-1].split(";")[0]
                typer.echo(f"  (no reference in the log and {why}: "
                           "starting at rest, attitude from gravity over the first 50 ms, "
                           "heading 0 — an approximate start)")
        elif reference_kind(flight.source) != "mocap":
            typer.echo("  (starting from the flight controller's attitude estimate: the log has "
                       "no attitude truth)")
    odo = OdometryOptions(init=init, **opts)
    if (predictor is not None and predictor.cfg.uses_rotors and flight.rotors is not None
            and flight.rotors.collective and predictor.trained_collective is False):
        typer.echo("  warning: this model was trained on per-motor rotor speeds and the log has "
                   "only a collective one (equal columns): expect poor velocity; a model "
                   "trained on collective data fits better (`aeroio models`)", err=True)
    res, meas = run_odometry(flight, odo, cfg, predictor)
    files = res.write(output, flight.name)
    if flight.mag is not None and {"mag-field", "mag-heading"} & set(res.sensor_counts()):
        from aeroio.filter.sensors.mag import calibrate  # the fit the run fused, for `live`

        files["mag_calibration"] = calibrate(flight).save(output / f"{flight.name}.mag.json")
    if mcap:
        from aeroio.eval.mcap import write_mcap

        files["mcap"] = write_mcap(output / f"{flight.name}-mcap", flight, res)
    typer.echo(f"{flight.name}: {res.t[-1] - res.t[0]:.1f} s, {res.n_accepted} updates "
               f"({meas.source}), {res.n_rejected} rejected by the χ² gate, "
               f"{res.n_recovered} gate recoveries")
    if "at rest" in res.init.how:
        typer.echo(f"  (start: {res.init.how})")
    for line in sensor_lines(flight, res, cfg, odo.gps_outage):
        typer.echo(line)
    if res.gated_fraction > GATED_WARN:
        typer.echo(f"  warning: {100 * res.gated_fraction:.0f} % of the updates were rejected "
                   "by the χ² gate: the network disagrees with the filter (a model trained on "
                   "another platform or speed range?); `aeroio models` lists the shipped models",
                   err=True)
    if flight.gt is not None:
        align = "none" if init == "gt" else "yaw"  # heading is unobservable without GT
        try:
            m = compute(res.t, res.p, res.v, flight.gt, res.q, align=align)
        except AeroioError as e:
            raise AeroioError(f"{flight.origin}: {e}") from None
        if align != "none":
            typer.echo("  (metrics after yaw + translation alignment: the run did not start "
                       "from ground truth)")
        typer.echo(f"  ATE {m.ate:.3f} m  RTE {m.rte:.3f} m  AVE {m.ave:.3f} m/s  "
                   f"RVE {m.rve:.3f} m/s  attitude {m.att_deg:.2f}°")
        if odo.gps_outage is not None:
            from aeroio.eval.outage import outage_errors, outage_lines

            for line in outage_lines(outage_errors(res, flight, odo.gps_outage)):
                typer.echo(line)
    typer.echo(f"  wrote {files['trajectory']} and {len(files) - 1} more files in {output}")
    if mcap:
        typer.echo(f"  MCAP for Foxglove/RViz: {files['mcap']}")


def sensor_lines(flight, res, cfg, outage) -> list[str]:
    """What ``aeroio run`` says of the aiding sensors: each stream the log has, whether it was
    fused (``--no-gps`` and the like turn one off) and what became of its updates."""
    counts = res.sensor_counts()
    out = []
    for name, what, flag, kinds in (("gps", "GPS", cfg.gps, ("gps-position", "gps-velocity")),
                                    ("baro", "barometer", cfg.baro, ("baro",)),
                                    ("mag", "magnetometer", cfg.mag,
                                     ("mag-heading", "mag-field"))):
        if getattr(flight, name) is None:
            continue
        if not flag:
            out.append(f"  {what}: in the log, not fused (--no-{name})")
            continue
        if name == "gps" and not res.init.north:
            out.append("  GPS: in the log, not fused: the start's heading is not north (no "
                       "magnetometer and no reference; give --start-yaw)")
            continue
        used = [f"{k} {counts[k][0]} applied, {counts[k][1]} gated" for k in kinds if k in counts]
        note = ""
        if name == "gps" and outage is not None:
            note = f"; outage from {outage[0]:.2f} s" + (
                f" to {outage[1]:.2f} s" if outage[1] < float("inf") else " to the end")
        out.append(f"  {what}: " + ("; ".join(used) if used else "no updates in the run") + note)
    out += [f"  {n}" for n in res.notes]
    if cfg.standstill and "zero-velocity" in counts:
        n, g = counts["zero-velocity"]
        out.append(f"  standstill: {n} still windows applied, {g} gated")
    return out


@app.command()
def tune(
    model: ShippedModelOpt = None,
    sweeps: Annotated[int, typer.Option(help="Coordinate-descent passes.")] = 2,
    split: Annotated[str, typer.Option(help="Split to choose on: val (or train).")] = "val",
    choose_with: Annotated[list[str] | None, typer.Option(
        help="Choose on this model's split instead (name or .pt): one of the same recipe "
        "trained without it, for a model trained on its val split (train --final-fit). "
        "Repeat it for several (the folds of a cross-validation): their splits together, "
        "each log predicted by its own model.")] = None,
    dry_run: Annotated[bool, typer.Option(
        "--dry-run", help="Print the choice without storing it.")] = False,
) -> None:
    """Choose the model's filter settings on its validation split — σ calibration, IMU bias
    prior, noise model — and store them beside the checkpoint (``X.json`` for ``X.pt``), where
    ``aeroio run`` and ``aeroio evaluate`` find them. Needs the model's training data."""
    from aeroio.eval.tune import TuneConfig, check_stand_in
    from aeroio.models.shipped import resolve

    tcfg = TuneConfig(sweeps=sweeps, split=split)
    ckpt = resolve(model)
    say_if_compiling()
    on = [resolve(m) for m in choose_with or ()]
    for m in on:
        check_stand_in(ckpt, m)  # before the long part
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn

    from aeroio.eval.tune import tune as run
    from aeroio.filter.settings import save_settings

    with Progress(TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(),
                  transient=True) as bar:
        task = bar.add_task("predicting", total=None)
        cfg, report = run(ckpt, tcfg, lambda d, i, n: bar.update(task, description=d,
                                                                 completed=i, total=n),
                          choose_with=on or None)
    mean = report["mean"]
    who = " + ".join("/".join(m.parts[-2:]) for m in on) if on else ckpt.name
    typer.echo(f"{who} on {split} ({len(report['logs'])} logs): EKF AVE {mean['ave']:.3f} "
               f"m/s ATE {mean['ate']:.3f} m; network with ground-truth attitude AVE "
               f"{mean['ave_net']:.3f} ATE {mean['ate_net']:.3f}; objective "
               f"{report['objective']:.3f} (< 1: the filter adds to the network)")
    s = report["sigma_scale"]
    typer.echo(f"  σ calibration (actual/predicted error, body x y z): {s[0]:.2f} {s[1]:.2f} "
               f"{s[2]:.2f}; IMU bias prior {'used' if report['imu_prior_used'] else 'not used'}")
    typer.echo(f"  acc_noise {cfg.acc_noise:g} m/s²/√Hz, gyr_noise {cfg.gyr_noise:g} rad/s/√Hz, "
               f"meas_scale {cfg.meas_scale:g}, acc_bias_rw {cfg.acc_bias_rw:g}, gyr_bias_rw "
               f"{cfg.gyr_bias_rw:g}, sigma_bg0 {cfg.sigma_bg0:g}")
    if not dry_run:
        typer.echo(f"  stored in {save_settings(ckpt, cfg, report)}")
