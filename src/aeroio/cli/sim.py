"""``aeroio simulate``, ``aeroio simulate-dataset`` and ``aeroio fit-aero``."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from aeroio.cli.app import app
from aeroio.cli.options import FormatOpt


@app.command()
def simulate(
    output: Annotated[Path, typer.Option("-o", "--output", help="Native HDF5 file to write.")],
    platform: Annotated[str, typer.Option(help="dido, blackbird, neurobem or fpv5.")] = "fpv5",
    trajectory: Annotated[str, typer.Option(
        help="circle, eight, updown-circle, updown-eight, random or manual.")] = "random",
    level: Annotated[str | None, typer.Option(
        help="Manual speed level: low (5 m/s), medium (8), high (14).")] = None,
    max_speed: Annotated[float, typer.Option(help="Top speed of non-manual flights, m/s.")] = 3.0,
    duration: Annotated[float, typer.Option(help="Flight length, s.")] = 60.0,
    seed: Annotated[int, typer.Option(help="Seed of every random choice.")] = 0,
    imu_rate: Annotated[float, typer.Option(help="IMU output rate, Hz.")] = 200.0,
    rotor_rate: Annotated[float, typer.Option(help="Rotor telemetry rate, Hz.")] = 200.0,
    wind: Annotated[tuple[float, float, float], typer.Option(
        help="Constant wind (x y z), m/s world.")] = (0.0, 0.0, 0.0),
) -> None:
    """Simulate one flight with the paper's rotor aerodynamics and write it as a flight log."""
    from dataclasses import replace

    from aeroio.cli.options import require_positive

    require_positive(max_speed=max_speed, duration=duration, imu_rate=imu_rate,
                     rotor_rate=rotor_rate)
    from rich.progress import Progress

    from aeroio.log.native import write_native
    from aeroio.sim.simulate import SimConfig
    from aeroio.sim.simulate import simulate as run
    from aeroio.sim.trajectories import TrajectoryConfig

    cfg = SimConfig(platform=platform, trajectory=TrajectoryConfig(
        kind=trajectory, level=level, max_speed=max_speed), duration=duration, seed=seed,
        wind=wind)
    cfg = replace(cfg, imu=replace(cfg.imu, rate=imu_rate),
                  rotors=replace(cfg.rotors, rate=rotor_rate))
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
) -> None:
    """Simulate many flights over all platforms and trajectory kinds with a 70/15/15
    train/val/test split; writes manifest.json with every flight's configuration."""
    from rich.progress import Progress

    from aeroio.sim.dataset import DatasetConfig
    from aeroio.sim.dataset import simulate_dataset as run

    cfg = DatasetConfig(n_flights=n_flights, duration=duration, seed=seed)
    with Progress() as bar:
        task = bar.add_task("simulating", total=n_flights)
        m = run(cfg, output, workers=workers, progress=lambda k: bar.advance(task, k))
    counts = {s: sum(f["split"] == s for f in m["flights"]) for s in ("train", "val", "test")}
    typer.echo(f"wrote {n_flights} flights to {output} ({counts})")


@app.command("fit-aero")
def fit_aero(
    logs: Annotated[list[Path], typer.Argument(help="Logs with rotor speeds and ground truth.")],
    fmt: FormatOpt = None,
    output: Annotated[Path | None, typer.Option("-o", "--output", help="Write JSON.")] = None,
) -> None:
    """Least-squares fit of the paper's equation (2) coefficients (λ, k₁…k₆, α), with R² per
    body axis."""
    import dataclasses
    import json

    from aeroio.readers import read_log
    from aeroio.sim.fit import fit_aero as fit

    res = fit([read_log(p, fmt) for p in logs])
    c = res.coeffs
    typer.echo(f"fitted on {len(logs)} logs, {res.samples} samples at 100 Hz")
    typer.echo(f"  x: λx {c.lam_x:.4g}  k1 {c.k1:.4g}  k2 {c.k2:.4g}   R² {res.r2[0]:.3f}  "
               f"RMS {res.rmse[0]:.3f} m/s²")
    typer.echo(f"  y: λy {c.lam_y:.4g}  k3 {c.k3:.4g}  k4 {c.k4:.4g}   R² {res.r2[1]:.3f}  "
               f"RMS {res.rmse[1]:.3f} m/s²")
    typer.echo(f"  z: α  {c.alpha:.4g}  k5 {c.k5:.4g}  k6 {c.k6:.4g}   R² {res.r2[2]:.3f}  "
               f"RMS {res.rmse[2]:.3f} m/s²")
    typer.echo(f"  accelerometer offsets {res.bias.round(3).tolist()} m/s²")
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
    typer.echo(f"linear drag model: c = {drag.c.tolist()}, b = {drag.b.tolist()}")
    typer.echo(f"  test horizontal body-velocity RMSE {drag.rmse(data['test']):.3f} m/s "
               f"({len(data['test'])} held-out parts)")
    if model is not None:
        rmse = network_horizontal_rmse(Predictor.from_checkpoint(str(model)), data["test"])
        typer.echo(f"  network {model}: {rmse:.3f} m/s on the same windows")
