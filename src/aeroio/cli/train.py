"""``aeroio train`` and ``aeroio predict``."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any

import typer

from aeroio.cli.app import app
from aeroio.cli.options import FormatOpt, MappingOpt, ShippedModelOpt


@app.command()
def train(
    config: Annotated[Path, typer.Argument(help="Training config (TOML or JSON).")],
    output: Annotated[Path, typer.Option("-o", "--output", help="Run folder.")] = Path("runs/run"),
    resume: Annotated[bool, typer.Option(
        help="Continue from OUTPUT/last.pt (with --epochs: extend the run).")] = False,
    init_from: Annotated[Path | None, typer.Option(
        help="Start from this checkpoint's weights (fine-tuning).")] = None,
    device: Annotated[str | None, typer.Option(help="auto, cpu or cuda.")] = None,
    epochs: Annotated[int | None, typer.Option(help="Override the number of epochs.")] = None,
    max_windows: Annotated[int | None, typer.Option(
        help="Training windows per epoch (random subset).")] = None,
    seed: Annotated[int | None, typer.Option(
        help="Override the seed (ensemble members differ only by it).")] = None,
    final_fit: Annotated[bool, typer.Option(
        "--final-fit", help="Train on the val split too and keep the final epoch (the recipe's "
        "choices made before, on val or by cross-validation).")] = False,
) -> None:
    """Train a velocity network. Under ``torchrun --nproc_per_node N -m aeroio train ...`` it
    trains with DistributedDataParallel."""
    from dataclasses import replace

    from rich.progress import (
        BarColumn,
        MofNCompleteColumn,
        Progress,
        TextColumn,
        TimeElapsedColumn,
        TimeRemainingColumn,
    )

    from aeroio.train.config import TrainConfig
    from aeroio.train.loop import train as run

    cfg = TrainConfig.load(config)
    changes: dict[str, Any] = {k: v for k, v in (
        ("device", device), ("epochs", epochs), ("max_windows_per_epoch", max_windows),
        ("seed", seed), ("final_fit", final_fit or None)) if v is not None}
    cfg = replace(cfg, **changes)
    with Progress(TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(),
                  TimeElapsedColumn(), TextColumn("ETA"), TimeRemainingColumn(),
                  transient=True) as bar:
        task = bar.add_task("loading data", total=None)
        whole = bar.add_task("run", total=None)

        def tick(desc: str, done: int, total: int, run_done: int, run_total: int) -> None:
            bar.update(task, description=desc, completed=done, total=total)
            bar.update(whole, description="whole run", completed=run_done, total=run_total)

        res = run(cfg, output, resume=resume, init_from=init_from, progress=tick)
    on = "train" if cfg.final_fit else "val"
    for row in res.history[-3:]:
        typer.echo(f"epoch {row['epoch']:3d} {row['loss_kind']:5s} loss {row['train_loss']:.4f}"
                   f"  {on} RMSE {row['val_rmse']:.3f} m/s")
    if cfg.final_fit:
        typer.echo(f"final fit: the epoch-{res.best_epoch} weights kept "
                   f"(no val split left); checkpoints in {output}")
    else:
        typer.echo(f"best val RMSE {res.best_val_rmse:.3f} m/s at epoch {res.best_epoch}; "
                   f"checkpoints in {output}")


@app.command()
def ensemble(
    checkpoints: Annotated[list[Path], typer.Argument(
        help="Member checkpoints: one configuration and data set, different seeds.")],
    output: Annotated[Path, typer.Option("-o", "--output", help="Ensemble checkpoint.")] =
    Path("runs/ensemble.pt"),
) -> None:
    """Combine trained networks into a deep ensemble: mean of the members' velocities, variance
    = members' predicted variance + their spread. Every command that takes a checkpoint takes
    it."""
    from aeroio.train.ensemble import combine

    typer.echo(f"wrote {combine(checkpoints, output)} ({len(checkpoints)} members)")


@app.command()
def predict(
    log: Annotated[Path, typer.Argument(help="Flight log.")],
    model: ShippedModelOpt = None,
    output: Annotated[Path, typer.Option("-o", "--output", help="Folder to write.")] =
    Path("out/predict"),
    fmt: FormatOpt = None,
    mapping: MappingOpt = None,
) -> None:
    """Write the network's per-sample body velocity and σ (online windows, stride 1) as CSV."""
    import numpy as np

    from aeroio.models.shipped import resolve

    ckpt = resolve(model)
    from aeroio.models.inference import Predictor
    from aeroio.readers import read_log
    from aeroio.tables import write_csv

    pred = Predictor.from_checkpoint(str(ckpt))
    flight = read_log(log, fmt, mapping=mapping)
    seq = pred.sequence(flight)
    p = pred.predict(seq)
    output.mkdir(parents=True, exist_ok=True)
    name = str(p.target)  # v_b or dp_w
    path = output / f"{flight.name}.{name}.csv"
    header = ("t," + ",".join(f"{name}_{a}" for a in "xyz") + ","
              + ",".join(f"sigma_{a}" for a in "xyz"))
    write_csv(path, np.column_stack([p.t, p.mean, p.sigma]), header)
    typer.echo(f"wrote {path} ({p.t.size} predictions)")


def _trained_against(record: dict) -> str:
    from aeroio.data.reference import ReferenceConfig, describe

    if "trained_against" in record:
        return record["trained_against"]
    ref = record.get("data", {}).get("reference")  # records older than the field
    return describe(ReferenceConfig(**ref) if ref else ReferenceConfig())


@app.command("models")
def models_cmd() -> None:
    """The shipped models: what each was trained on, its validation figures and whether its
    filter settings are tuned. Any command taking ``-m`` accepts these names."""
    from aeroio.models.shipped import DEFAULT, available, record

    for name in available():
        try:
            r = record(name)
        except Exception:  # a model without a record is still listed
            r = {}
        m = r.get("model", {})
        rmse = r.get("val_velocity_rmse")
        tuned = r.get("tune", {}).get("mean")
        data = (" motor commands" if r.get("rotor_command") else
                " (trained on collective data: equal columns)" if r.get("rotor_collective")
                and m.get("rotor_input") == "per-motor" else "")
        line = (f"{name}{' (default)' if name == DEFAULT else ''}: {m.get('kind', '?')}, rotor "
                f"input {m.get('rotor_input', '?')}{data}"
                + (f", physics {m['physics']}" if m.get("physics", "none") != "none" else "")
                + (f", ensemble of {m['members']}" if m.get("members", 1) > 1 else ""))
        typer.echo(line)
        if r.get("note"):
            typer.echo(f"    {r['note']}")
        typer.echo(f"    trained against {_trained_against(r)}")
        figs = []
        if rmse is not None:
            figs.append(f"val network RMSE {rmse:.3f} m/s")
        if r.get("test_velocity_rmse") is not None:
            figs.append(f"test {r['test_velocity_rmse']:.3f} m/s")
        if r.get("recipe", {}).get("final_fit"):
            figs.append("a final fit on train and val")
        by = r.get("tune", {}).get("chosen_with")
        if tuned and by:
            by = [by] if isinstance(by, str) else by
            who = " + ".join("/".join(Path(b).parts[-2:]) for b in by)
            its = "its" if len(by) == 1 else "their"
            figs.append(f"filter chosen with {who} ({its} val EKF AVE {tuned['ave']:.3f} m/s ATE "
                        f"{tuned['ate']:.3f} m)")
        elif tuned:
            figs.append(f"val EKF AVE {tuned['ave']:.3f} m/s ATE {tuned['ate']:.3f} m")
        figs.append("filter tuned" if "filter" in r else "default filter settings")
        typer.echo("    " + "; ".join(figs))
