"""``aeroio demo``: the built-in default job, runnable on a fresh machine with no data."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from aeroio.cli.app import app

DEMO_SEED = 2026
"""Seed of the held-out demo flight (no training flight uses it)."""


@app.command()
def demo(
    output: Annotated[Path, typer.Option("-o", "--output", help="Folder for the results.")] =
    Path("out/demo"),
    duration: Annotated[float, typer.Option(help="Length of the demo flight, s.")] = 60.0,
) -> None:
    """Simulate a held-out aggressive 5-inch FPV flight (manual, high speed, fixed seed), write it
    as a flight log and inspect it."""
    from aeroio.cli.logs import summary
    from aeroio.log.native import write_native
    from aeroio.sim.simulate import SimConfig, simulate
    from aeroio.sim.trajectories import TrajectoryConfig

    cfg = SimConfig(platform="fpv5", trajectory=TrajectoryConfig(kind="manual", level="high"),
                    duration=duration, seed=DEMO_SEED)
    log, _ = simulate(cfg)
    output.mkdir(parents=True, exist_ok=True)
    path = write_native(log, output / "flight.h5")
    (output / "flight.config.json").write_text(cfg.to_json())
    typer.echo("\n".join(summary(log)))
    typer.echo(f"wrote {path}")
