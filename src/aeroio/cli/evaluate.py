"""``aeroio evaluate`` and ``aeroio ablate``."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from aeroio.cli.app import app
from aeroio.cli.options import FormatOpt, MappingOpt, filter_options


def parse_labelled(items: list[str]) -> list[tuple[str | None, str]]:
    """``[LABEL=]PATH`` items → (label or None, path)."""
    out: list[tuple[str | None, str]] = []
    for it in items:
        label, sep, path = it.partition("=")
        out.append((label, path) if sep and label and not Path(it).exists() else (None, it))
    return out


@app.command()
@filter_options
def evaluate(
    logs: Annotated[list[str], typer.Argument(
        help="Logs with ground truth, each [ROW=]PATH; logs sharing a ROW form one table row.")],
    model: Annotated[list[str] | None, typer.Option(
        "--model", "-m", help="LABEL=CHECKPOINT, repeatable: adds 'LABEL Net' (and 'LABEL EKF' "
        "for body-velocity models).")] = None,
    output: Annotated[Path, typer.Option("-o", "--output", help="Folder to write.")] =
    Path("out/evaluate"),
    fmt: FormatOpt = None,
    mapping: MappingOpt = None,
    plots: Annotated[bool, typer.Option("--plots/--no-plots", help="Write the figures.")] = True,
    no_preintegration: Annotated[bool, typer.Option(
        "--no-preintegration", help="Leave out IMU preintegration.")] = False,
    min_duration: Annotated[float, typer.Option(
        help="Skip (and say so) logs shorter than this after --part, s.")] = 2.0,
    part: Annotated[tuple[float, float] | None, typer.Option(
        help="Evaluate only this fraction of each log, e.g. 0.85 1.0 (the test part of a "
        "70/15/15 split).")] = None,
    aiding: Annotated[bool, typer.Option(
        "--aiding", help="Fuse the logs' GPS, barometer and magnetometer into every EKF (by "
        "default the methods compare as inertial odometry).")] = False,
    gps_outage: Annotated[str | None, typer.Option(
        metavar="T0[:T1]", help="With --aiding implied: GPS until T0 s, none until T1 (or the "
        "end); writes outage.txt, the error against time since the outage began.")] = None,
    filter_settings=None,
) -> None:
    """Compare methods over sequences: a table in the layout of the paper's Tables I/II
    (Markdown, CSV, JSON), plots and report.md / report.html. Each EKF uses its model's tuned
    settings (``aeroio tune``); filter options override them."""
    from rich.progress import Progress

    from aeroio.eval.methods import methods_for
    from aeroio.eval.report import evaluate as run
    from aeroio.models.shipped import resolve

    if part is not None and not (0.0 <= part[0] < part[1] <= 1.0):
        raise typer.BadParameter(f"{part[0]} {part[1]}: need 0 ≤ start < end ≤ 1",
                                 param_hint="--part")
    from aeroio.readers import read_log

    ckpts = {}
    for label, path in parse_labelled(model or []):
        ck = resolve(path)
        if label is None:
            label = path if ck.parent.name == "weights" else (ck.parent.name or ck.stem)
        ckpts[label] = str(ck)

    from aeroio.cli.options import parse_outage

    outage = parse_outage(gps_outage)
    methods = methods_for(ckpts, filter_settings, aiding, outage)
    if no_preintegration:
        methods = methods[1:]
    flights = []
    for row, path in parse_labelled(logs):
        flight = read_log(path, fmt, mapping=mapping)
        if part is not None:
            a, b = part
            flight = flight.crop(flight.t0 + a * flight.duration, flight.t0 + b * flight.duration)
        if flight.duration < min_duration:
            typer.echo(f"skipped {flight.name}: {flight.duration:.1f} s < {min_duration} s")
            continue
        flights.append((row or flight.name, flight))
    with Progress(transient=True) as bar:
        task = bar.add_task("evaluating", total=len(flights) * len(methods))

        def tick(desc: str) -> None:
            bar.update(task, description=desc, advance=1)

        results = run(flights, methods, output, with_plots=plots, progress=tick)
    from aeroio.eval.tables import terminal

    typer.echo(terminal(results))
    if outage is not None:
        f = output / "outage.txt"
        typer.echo(f.read_text().rstrip() if f.exists() else
                   "--gps-outage: no EKF method ran (give --model)")
    typer.echo(f"wrote {output}/results.md, results.csv, results.json, report.md, report.html")


@app.command()
def ablate(
    config: Annotated[Path, typer.Argument(help="Ablation config (TOML).")],
    output: Annotated[Path, typer.Option("-o", "--output", help="Folder to write.")] =
    Path("runs/ablation"),
) -> None:
    """Train the paper's ablation variants (transformer vs TCN, CNN vs none, with vs without
    rotor speed, online vs offline) over repeated seeds; report mean ± std and the relative
    improvement, and a fine-tuning vs from-scratch curve when ``finetune_from`` is set."""
    from rich.progress import Progress

    from aeroio.eval.ablation import AblationConfig, ablation_markdown, run_ablation

    cfg = AblationConfig.load(config)
    with Progress(transient=True) as bar:
        task = bar.add_task("ablation", total=None)
        summary = run_ablation(cfg, output, lambda d: bar.update(task, description=d))
    typer.echo(ablation_markdown(summary))
    typer.echo(f"wrote {output}/ablation.md and ablation.json")
