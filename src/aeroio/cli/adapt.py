"""``aeroio adapt``: a model for the user's own vehicle from its flight logs."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from aeroio.cli.app import app
from aeroio.cli.options import FormatOpt
from aeroio.eval.adapt import AdaptConfig
from aeroio.log.resample import ImuResampling

_D = AdaptConfig()


@app.command()
def adapt(
    logs: Annotated[list[Path], typer.Argument(help="Flight logs of one vehicle.")],
    output: Annotated[Path, typer.Option("-o", "--output", help="Folder to write.")],
    name: Annotated[str, typer.Option(help="Model name: writes DIR/NAME.pt and "
                                      "DIR/NAME.json.")] = _D.name,
    epochs: Annotated[int, typer.Option(help="Fine-tuning epochs.")] = _D.epochs,
    held_back: Annotated[float, typer.Option(
        help="Fraction at the end of every log held back to choose the epoch and tune the "
        "filter.")] = _D.held_back,
    lr: Annotated[float, typer.Option(help="Adam learning rate.")] = _D.lr,
    seed: Annotated[int, typer.Option(help="Seed of the fine-tuning.")] = _D.seed,
    start: Annotated[str | None, typer.Option(
        help="Model to fine-tune (a shipped name or a checkpoint file); default: chosen from "
        "the logs (stated).")] = _D.start,
    simulate: Annotated[bool, typer.Option(
        help="Pretrain the start on simulated flights of the platform fitted to the logs' "
        "training parts first (a vehicle unlike any pretrained one; needs rotor speeds).")] =
    _D.simulate,
    sim_flights: Annotated[int, typer.Option(
        help="Simulated 60 s flights with --simulate.")] = _D.sim.flights,
    sim_epochs: Annotated[int, typer.Option(
        help="Pretraining epochs on them.")] = _D.sim.epochs,
    imu_resampling: Annotated[ImuResampling | None, typer.Option(
        help="How the IMU reaches the network's grid: sample (interpolated) or mean (over "
        "each grid interval: rotor vibration does not alias into the band); default: the "
        "start model's own.")] = _D.imu_resampling,
    rotor_delay: Annotated[float | None, typer.Option(
        help="s: how much later the logs stamp rotor telemetry than the IMU it goes with "
        "(aeroio fit-platform identifies it); default: the start model's own.")] =
    _D.rotor_delay,
    final_fit: Annotated[bool, typer.Option(
        help="Then train on the whole of every log, held-back part included, for the epochs "
        "chosen on it, and ship that (the filter settings stay the ones chosen on the "
        "held-back part).")] = _D.final_fit,
    fmt: FormatOpt = None,
) -> None:
    """From your vehicle's logs to a model for it: picks each log's best reference (motion
    capture > GPS receiver > the FC's estimate) and the pretrained model to start from,
    fine-tunes it, tunes the filter on a held-back part, trains again on all of it for the
    epochs chosen there and writes OUTPUT/NAME.pt (+ .json):
    ``aeroio run LOG -m OUTPUT/NAME.pt``."""
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn

    from aeroio.eval.adapt import adapt as run
    from aeroio.eval.adapt_sim import SimPretrain

    cfg = AdaptConfig(name=name, epochs=epochs, held_back=held_back, lr=lr, seed=seed,
                      start=start, simulate=simulate, imu_resampling=imu_resampling,
                      rotor_delay=rotor_delay, final_fit=final_fit,
                      sim=SimPretrain(flights=sim_flights, epochs=sim_epochs))
    with Progress(TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(),
                  transient=True) as bar:
        task = bar.add_task("reading", total=None)

        def tick(desc: str, done: int, total: int, run_done: int, run_total: int) -> None:
            bar.update(task, description=desc, completed=run_done, total=run_total)

        ckpt = run(logs, output, cfg, fmt, say=lambda s: bar.console.print(s, markup=False,
                                                                           highlight=False),
                   progress=tick)
    typer.echo(f"wrote {ckpt} and {ckpt.with_suffix('.json')}: aeroio run LOG -m {ckpt}")
