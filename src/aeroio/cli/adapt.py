"""``aeroio adapt``: a model for the user's own vehicle from its flight logs."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from aeroio.cli.app import app
from aeroio.cli.options import FormatOpt, field_docs
from aeroio.eval.adapt import AdaptConfig
from aeroio.eval.adapt_sim import SimPretrain
from aeroio.log.resample import ImuResampling

_D = AdaptConfig()
_H = field_docs(AdaptConfig)
_S = {k: f"With --simulate: {v[0].lower()}{v[1:]}" for k, v in field_docs(SimPretrain).items()}


@app.command()
def adapt(
    logs: Annotated[list[Path], typer.Argument(help="Flight logs of one vehicle.")],
    output: Annotated[Path, typer.Option("-o", "--output", help="Folder to write.")],
    name: Annotated[str, typer.Option(help=_H["name"])] = _D.name,
    epochs: Annotated[int, typer.Option(help=_H["epochs"])] = _D.epochs,
    held_back: Annotated[float, typer.Option(help=_H["held_back"])] = _D.held_back,
    lr: Annotated[float, typer.Option(help=_H["lr"])] = _D.lr,
    seed: Annotated[int, typer.Option(help=_H["seed"])] = _D.seed,
    start: Annotated[str | None, typer.Option(help=_H["start"])] = _D.start,
    simulate: Annotated[bool, typer.Option(help=_H["simulate"])] = _D.simulate,
    sim_flights: Annotated[int, typer.Option(help=_S["flights"])] = _D.sim.flights,
    sim_epochs: Annotated[int, typer.Option(help=_S["epochs"])] = _D.sim.epochs,
    imu_resampling: Annotated[ImuResampling | None, typer.Option(
        help=_H["imu_resampling"])] = _D.imu_resampling,
    rotor_delay: Annotated[float | None, typer.Option(help=_H["rotor_delay"])] =
    _D.rotor_delay,
    final_fit: Annotated[bool, typer.Option(help=_H["final_fit"])] = _D.final_fit,
    fmt: FormatOpt = None,
) -> None:
    """From your vehicle's logs to a model for it: picks each log's best reference (motion
    capture > GPS receiver > the FC's estimate) and the pretrained model to start from,
    fine-tunes it, tunes the filter on a held-back part, trains again on all of it for the
    epochs chosen there and writes OUTPUT/NAME.pt (+ .json):
    ``aeroio run LOG -m OUTPUT/NAME.pt``."""
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn

    from aeroio.eval.adapt import adapt as run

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
