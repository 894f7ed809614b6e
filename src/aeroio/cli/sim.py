"""``aeroio simulate``, ``aeroio simulate-dataset`` and ``aeroio fit-aero``."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Annotated

import typer

from aeroio.cli.app import app
from aeroio.cli.options import FormatOpt, MappingOpt


def _sensors_help() -> str:
    """The help of ``--sensors``, from the defaults of :class:`~aeroio.sim.aiding.AidingConfig`
    (one definition of each level)."""
    from aeroio.sim.aiding import AidingConfig

    a = AidingConfig()
    field = math.sqrt(sum(x * x for x in a.field))
    hard = math.sqrt(sum(x * x for x in a.hard_iron))
    return (f"Also simulate a magnetometer ({field:.0f} µT field, {hard:.1f} µT of hard iron and "
            f"{100 * a.soft_iron:g} % soft iron left by the autopilot's calibration, a "
            f"{a.motor_field:g} µT motor field at hover, {a.disturbance:g} µT disturbances about "
            f"every {1 / a.disturbance_rate:.0f} s, {a.mag_noise:g} µT noise, {a.mag_rate:g} Hz), "
            f"a barometer ({a.baro_drift:g} m/√s drift, {a.baro_noise:g} m noise, "
            f"{a.baro_rate:g} Hz) and a GPS ({a.gps_rate:g} Hz, {a.gps_latency:g} s latency, "
            f"{a.gps_pos_noise:g} m horizontal and {2 * a.gps_pos_noise:g} m vertical noise, a "
            f"{a.gps_bias:g} m bias, {a.gps_vel_noise:g} m/s velocity noise); docs/sensors.md.")


_SENSORS_HELP = _sensors_help()


@app.command()
def simulate(
    output: Annotated[Path, typer.Option("-o", "--output", help="Native HDF5 file to write.")],
    platform: Annotated[str, typer.Option(
        help="dido, blackbird, neurobem, fpv5 or a platform file (aeroio fit-platform): its "
        "IMU, rotor and ground-truth models replace --imu-rate/--rotor-rate.")] = "fpv5",
    trajectory: Annotated[str, typer.Option(
        help="circle, eight, updown-circle, updown-eight, random or manual.")] = "random",
    level: Annotated[str | None, typer.Option(
        help="Manual speed level: low (5 m/s), medium (8), high (14).")] = None,
    max_speed: Annotated[float, typer.Option(help="Top speed of non-manual flights, m/s.")] = 3.0,
    duration: Annotated[float, typer.Option(help="Flight length, s.")] = 60.0,
    seed: Annotated[int, typer.Option(help="Seed of every random choice.")] = 0,
    imu_rate: Annotated[float, typer.Option(help="IMU output rate, Hz.")] = 200.0,
    rotor_rate: Annotated[float, typer.Option(help="Rotor telemetry rate, Hz.")] = 200.0,
    rotor_command: Annotated[bool, typer.Option(
        help="Log motor commands (fractions of full, 0..1) instead of rotor speeds, as logs "
        "without ESC telemetry have.")] = False,
    wind: Annotated[tuple[float, float, float], typer.Option(
        help="Constant wind (x y z), m/s world.")] = (0.0, 0.0, 0.0),
    sensors: Annotated[bool, typer.Option(
        "--sensors/--no-sensors", help=_SENSORS_HELP)] = True,
) -> None:
    """Simulate one flight with the paper's rotor aerodynamics and write it as a flight log."""
    from dataclasses import replace

    from aeroio.cli.options import require_positive

    require_positive(max_speed=max_speed, duration=duration, imu_rate=imu_rate,
                     rotor_rate=rotor_rate)
    from rich.progress import Progress

    from aeroio.log.native import write_native
    from aeroio.sim.aiding import AidingConfig
    from aeroio.sim.simulate import SimConfig, with_platform
    from aeroio.sim.simulate import simulate as run
    from aeroio.sim.trajectories import TrajectoryConfig

    cfg = SimConfig(platform=platform, trajectory=TrajectoryConfig(
        kind=trajectory, level=level, max_speed=max_speed), duration=duration, seed=seed,
        wind=wind, sensors=AidingConfig(enabled=sensors))
    cfg = replace(cfg, imu=replace(cfg.imu, rate=imu_rate),
                  rotors=replace(cfg.rotors, rate=rotor_rate))
    cfg = with_platform(cfg)
    if rotor_command:  # after the platform file's rotor model, which it modifies
        cfg = replace(cfg, rotors=replace(cfg.rotors, command=True))
    with Progress(transient=True) as bar:
        bar.add_task(f"simulating {duration:.0f} s", total=None)
        log, _ = run(cfg)
    write_native(log, output)
    typer.echo(f"wrote {output}: {log.name}, {log.duration:.1f} s")


@app.command("simulate-dataset")
def simulate_dataset(
    output: Annotated[Path, typer.Option("-o", "--output", help="Folder to write.")],
    n_flights: Annotated[int, typer.Option(help="Number of flights.", min=1)] = 24,
    duration: Annotated[float, typer.Option(help="Length of each flight, s.")] = 60.0,
    seed: Annotated[int, typer.Option(help="Master seed.")] = 0,
    workers: Annotated[int, typer.Option(help="Parallel processes.", min=1)] = 2,
    platform: Annotated[list[str] | None, typer.Option(
        help="Preset or platform file to draw from, repeatable (default: every preset).")] =
    None,
    rotor_command: Annotated[bool, typer.Option(
        help="Log motor commands (fractions of full, 0..1) instead of rotor speeds, as logs "
        "without ESC telemetry have.")] = False,
    trajectory: Annotated[list[str] | None, typer.Option(
        help="Trajectory kind to cycle through, repeatable: circle, eight, updown-circle, "
        "updown-eight, random, manual-low, manual-medium, manual-high (default: all).")] = None,
    vertical: Annotated[float, typer.Option(
        help="Vertical amplitude of up-down patterns and random waypoints as a fraction of "
        "their size (0: 0.5 m); at 0.5 fast climbs and dives tilt the thrust past 90°.")] = 0.0,
    max_accel: Annotated[float | None, typer.Option(
        help="Acceleration cap of position-mode flights, m/s² (default: a platform file's own "
        "envelope; none for presets).")] = None,
) -> None:
    """Simulate many flights over all platforms and trajectory kinds with a 70/15/15
    train/val/test split; writes manifest.json with every flight's configuration."""
    from dataclasses import replace

    from rich.progress import Progress

    from aeroio.sim.dataset import DatasetConfig
    from aeroio.sim.dataset import simulate_dataset as run

    cfg = DatasetConfig(n_flights=n_flights, duration=duration, seed=seed,
                        rotor_command=rotor_command, vertical=vertical, max_accel=max_accel)
    if trajectory:
        cfg = replace(cfg, trajectories=tuple(trajectory))
    if platform:
        from aeroio.sim.platform import load_platform

        for p in platform:
            load_platform(p)  # an unknown preset or a broken file before any work
        cfg = replace(cfg, platforms=tuple(platform))
    with Progress() as bar:
        task = bar.add_task("simulating", total=n_flights)
        m = run(cfg, output, workers=workers, progress=lambda k: bar.advance(task, k))
    counts = {s: sum(f["split"] == s for f in m["flights"]) for s in ("train", "val", "test")}
    typer.echo(f"wrote {n_flights} flights to {output} ({counts})")


@app.command("fit-aero")
def fit_aero(
    logs: Annotated[list[Path], typer.Argument(help="Logs with rotor speeds and ground truth.")],
    fmt: FormatOpt = None,
    mapping: MappingOpt = None,
    output: Annotated[Path | None, typer.Option("-o", "--output", help="Write JSON.")] = None,
) -> None:
    """Least-squares fit of the paper's equation (2) coefficients (λ, k₁…k₆, α), with R² per
    body axis."""
    import dataclasses
    import json

    from aeroio.readers import read_log
    from aeroio.sim.fit import fit_aero as fit

    res = fit([read_log(p, fmt, mapping=mapping) for p in logs])
    c = res.coeffs
    typer.echo(f"fitted on {len(logs)} logs, {res.samples} samples at 100 Hz; equation (2) per "
               "body axis, a = −λ·mean(ω²)·v − k·v − k'·v|v| + b (z: + 4α·mean(ω²))")
    typer.echo(f"  {'axis':<5}{'rotor term':>22}{'k (1/s)':>12}{'k′ (1/m)':>12}{'b (m/s²)':>11}"
               f"{'R²':>8}{'RMS (m/s²)':>12}")
    rows = (("x", "λx", c.lam_x, "s/rad²", c.k1, c.k2), ("y", "λy", c.lam_y, "s/rad²", c.k3, c.k4),
            ("z", "α", c.alpha, "m/rad²", c.k5, c.k6))
    bound = False
    for j, (axis, sym, rot, unit, k, kq) in enumerate(rows):
        cells = [("0*" if b else f"{x:.4g}") for x, b in zip((rot, k, kq), res.at_bound[j],
                                                             strict=True)]
        bound |= any(x.endswith("*") for x in cells)
        typer.echo(f"  {axis:<5}{sym + ' ' + cells[0] + ' ' + unit:>22}{cells[1]:>12}"
                   f"{cells[2]:>12}{res.bias[j]:>+11.3f}{res.r2[j]:>8.3f}{res.rmse[j]:>12.3f}")
    if bound:
        typer.echo("  * 0: held at its bound (coefficients are fitted ≥ 0); these flights do not "
                   "support that drag term")
    if output:
        output.write_text(json.dumps({"coeffs": dataclasses.asdict(c), "r2": res.r2.tolist(),
                                      "rmse": res.rmse.tolist(), "bias": res.bias.tolist(),
                                      "logs": [str(p) for p in logs]}, indent=1))


@app.command("drag-baseline")
def drag_baseline(
    config: Annotated[Path, typer.Argument(help="Training config naming the data and split.")],
    model: Annotated[Path | None, typer.Option(
        "--model", "-m", help="Also score this checkpoint on the same test windows.")] = None,
) -> None:
    """Fit the two-coefficient linear rotor-drag model (eq. 2) on the config's training split
    and report horizontal body-velocity RMSE on its test split (and the network's, with
    --model)."""
    from aeroio.eval.dragmodel import LinearDragModel, network_horizontal_rmse
    from aeroio.models.inference import Predictor
    from aeroio.train.config import TrainConfig
    from aeroio.train.loop import prepare_data

    data = prepare_data(TrainConfig.load(config))
    drag = LinearDragModel.fit(data["train"])
    typer.echo("linear drag model a = −c·mean(ω²)·v + b per horizontal body axis: "
               f"c = ({drag.c[0]:.4g}, {drag.c[1]:.4g}) s/rad², b = ({drag.b[0]:+.3f}, "
               f"{drag.b[1]:+.3f}) m/s²")
    typer.echo(f"  test horizontal body-velocity RMSE {drag.rmse(data['test']):.3f} m/s "
               f"({len(data['test'])} held-out parts)")
    if model is not None:
        rmse = network_horizontal_rmse(Predictor.from_checkpoint(str(model)), data["test"])
        typer.echo(f"  network {model}: {rmse:.3f} m/s on the same windows")


@app.command("fit-platform")
def fit_platform_cmd(
    logs: Annotated[list[Path], typer.Argument(help="Logs with rotor speeds and ground truth.")],
    output: Annotated[Path, typer.Option("-o", "--output", help="Platform file (TOML).")] =
    Path("platform.toml"),
    base: Annotated[str, typer.Option(
        help="Preset for what logs cannot identify (mass, inertia, arm, motor).")] = "fpv5",
    fmt: FormatOpt = None,
    mapping: MappingOpt = None,
    check: Annotated[bool, typer.Option(
        "--check/--no-check", help="Simulate the fitted platform and compare its IMU spectrum "
        "with the logs' (plot beside the output).")] = True,
    first: Annotated[float, typer.Option(
        min=0.01, max=1.0,
        help="Use only this first fraction of each log (its training part when the data "
        "are split in time, e.g. 0.7 for DIDO's 70/15/15).")] = 1.0,
    beyond: Annotated[float | None, typer.Option(
        min=1.0, help="Simulated flights reach this times the logs' top speed and acceleration "
        "(default: the platform model's randomise.beyond; e.g. 2.8 to pretrain for flight "
        "far faster than the logs).")] = None,
) -> None:
    """Identify from real logs what the simulator needs to imitate the vehicle — equation (2)
    aerodynamics, rotor-speed range, IMU rate, noise, vibration and biases, rotor telemetry,
    ground-truth rate and noise — and write it as a platform file for `simulate --platform`."""
    from aeroio.geometry import RPM_TO_RAD_S
    from aeroio.readers import read_log
    from aeroio.sim.identify import HEADING_LOCK, save_fitted_platform
    from aeroio.sim.params import get_preset

    get_preset(base)
    flights = [read_log(p, fmt, mapping=mapping) for p in logs]
    if first < 1.0:
        flights = [g.crop(g.t0, g.t0 + first * g.duration) for g in flights]
    m = save_fitted_platform(flights, base, output, beyond)
    routes = m.randomise.routes
    a, i, r, f = m.aero, m.imu, m.rotors, m.fit
    part = "" if first == 1.0 else f" (the first {100 * first:.0f} % of each)"
    logs_n = f"{len(flights)} log{'s' if len(flights) != 1 else ''}"
    typer.echo(f"fitted on {logs_n}{part}, {m.fit['seconds']:.0f} s (base preset "
               f"{base}); wrote {output}")
    typer.echo(f"  aerodynamics  α {a.alpha:.4g} m/rad² (hover {f['hover_speed_rad_s']:.0f} "
               f"rad/s), R² x {f['aero_r2'][0]:.2f} y {f['aero_r2'][1]:.2f} z "
               f"{f['aero_r2'][2]:.2f} (fit-aero prints every coefficient)")
    typer.echo(f"  rotor speed   {m.omega_min:.0f} .. {m.omega_max:.0f} rad/s")
    typer.echo(f"  IMU           {i.rate:g} Hz; accelerometer {i.acc_noise:.3g} m/s²/√Hz + "
               f"vibration {i.acc_vibration:.3g} m/s² at hover (R² {f['acc_noise_r2']:.2f}); "
               f"gyroscope {i.gyr_noise:.3g} rad/s/√Hz + {i.gyr_vibration:.3g} rad/s "
               f"(R² {f['gyr_noise_r2']:.2f})")
    if "acc_spectrum_holdout_db" in f:
        x, y, z = f["acc_spectrum_holdout_db"]
        typer.echo(f"  IMU spectrum  each log held back in turn, against the noise model of "
                   f"the others: mean |difference| 6–40 Hz x {x:.1f} y {y:.1f} z {z:.1f} dB")
    o, c = i.acc_offset, m.force_offset
    typer.echo(f"  offsets       eq. (2) + force offset ({c[0]:+.3f}, {c[1]:+.3f}, {c[2]:+.3f}) "
               f"m/s² (the thrust map's constant); accelerometer against the motion "
               f"({o[0]:+.3f}, {o[1]:+.3f}, {o[2]:+.3f}) m/s²")
    typer.echo(f"  IMU biases    turn-on σ accelerometer {i.acc_bias0:.3g} m/s², gyroscope "
               f"{i.gyr_bias0:.3g} rad/s; random walk {i.acc_bias_rw:.3g} m/s³/√Hz, "
               f"{i.gyr_bias_rw:.3g} rad/s²/√Hz (Allan variance; see not identified)")
    step = r.erpm_step / r.pole_pairs * RPM_TO_RAD_S
    per_log = ", ".join(f["rotor_latency_ms"])
    typer.echo(f"  rotor packets {r.rate:g} Hz, step {step:.3g} rad/s, "
               f"{100 * r.drop_prob:.1f} % dropped, latency {1e3 * r.latency:+.1f} ms against "
               f"the IMU (median; per log {per_log} ms), columns in the simulator's rotors "
               f"{list(r.order)} (per log {', '.join(f['rotor_order'])})")
    typer.echo(f"  ground truth  {m.gt.rate:g} Hz, position noise {m.gt.pos_noise * 1e3:.2f} mm")
    d = m.randomise
    typer.echo(f"  envelope      top speed {d.speed_max:.2f} m/s, acceleration "
               f"{d.accel_max:.2f} m/s² (data sets fly 1–{d.top_speed:.1f} m/s within "
               f"{d.top_accel:.1f} m/s²); "
               f"randomised per flight: drag ×e^(±{d.drag:g}), α ×e^(±{d.alpha:g}), offset "
               f"±{d.acc_offset:g} m/s², force offset ±{d.force_offset:g} m/s², IMU noise "
               f"×e^(±{d.noise:g}), rotor latency "
               f"±{1e3 * d.latency:g} ms (set in [randomise] of the file; 0: off)")
    lock = f.get("heading_lock_r", 0.0)
    typer.echo("  heading       " + (
        f"locked {d.heading_offset:.0f}° right of the velocity (R {lock:.2f}): position-mode "
        "simulated flights turn with their velocity" if d.heading_offset is not None else
        f"free (R {lock:.2f} < {HEADING_LOCK} for a locked heading): simulated headings "
        "wander"))
    typer.echo(f"  routes        the paths of the {logs_n} → {routes}: {100 * d.replay:.0f} % "
               "of the flights of a data set fly pieces of them (replay in [randomise])")
    typer.echo(f"  not identified: {f['not_identified']}")
    if check:
        from aeroio.eval.plots import spectra
        from aeroio.sim.identify import spectrum_match
        from aeroio.sim.simulate import SimConfig, simulate, with_platform

        duration = min(120.0, max(10.0, max(g.duration for g in flights)))
        sim, _ = simulate(with_platform(SimConfig(platform=str(output), duration=duration)))
        freq, p_real, p_sim, db = spectrum_match(flights, sim)
        plot = spectra(freq, {"logs": p_real, "fitted platform, simulated": p_sim},
                       output.with_suffix(".spectrum.png"),
                       "accelerometer above 5 Hz (noise and vibration)")
        typer.echo(f"  IMU spectrum  simulated vs logs, mean |difference| over 6–40 Hz "
                   f"{db:.1f} dB ({plot})")
