"""``aeroio demo``: the built-in default job, runnable on a fresh machine with no data: simulate
a held-out aggressive flight, run AI-IO with the EKF and the baselines on it, print the metrics
table and write plots and a report."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from aeroio.cli.app import app

DEMO_SEED = 2026
"""Seed of the held-out demo flight (the shipped models' training flights use other seeds)."""


@app.command()
def demo(
    output: Annotated[Path, typer.Option("-o", "--output", help="Folder for the results.")] =
    Path("out/demo"),
    duration: Annotated[float, typer.Option(help="Length of the demo flight, s.")] = 60.0,
    platform: Annotated[str, typer.Option(help="Simulated platform preset.")] = "fpv5",
) -> None:
    """Simulate a held-out aggressive FPV flight (manual, high speed, fixed seed) and compare
    IMU preintegration, the shipped AI-IO network alone and with the EKF (and the shipped
    AirIO-/IMO-style baselines): table, plots, report."""
    from rich.progress import Progress

    from aeroio.eval.methods import methods_for
    from aeroio.eval.report import evaluate
    from aeroio.eval.tables import terminal
    from aeroio.log.native import write_native
    from aeroio.models.shipped import available, shipped_checkpoint
    from aeroio.sim.simulate import SimConfig, simulate
    from aeroio.sim.trajectories import TrajectoryConfig

    cfg = SimConfig(platform=platform, duration=duration, seed=DEMO_SEED,
                    trajectory=TrajectoryConfig(kind="manual", level="high"))
    log, _ = simulate(cfg)
    output.mkdir(parents=True, exist_ok=True)
    path = write_native(log, output / "flight.h5")
    (output / "flight.config.json").write_text(cfg.to_json())
    labels = {"aiio-sim": "AI-IO", "airio-sim": "AirIO-style", "imo-sim": "IMO-style"}
    ckpts = {label: str(shipped_checkpoint(name)) for name, label in labels.items()
             if name in available()}
    methods = methods_for(ckpts)
    with Progress(transient=True) as bar:
        task = bar.add_task("running", total=len(methods))
        results = evaluate([(log.name, log)], methods, output,
                           progress=lambda d: bar.update(task, description=d, advance=1))
    typer.echo(f"held-out flight: {log.name}, {log.duration:.0f} s, top speed "
               f"{float((log.require_gt().v ** 2).sum(axis=1).max()) ** 0.5:.1f} m/s ({path})")
    typer.echo(terminal(results))
    typer.echo(f"report: {output / 'report.html'} (and report.md, results.csv, plots)")
