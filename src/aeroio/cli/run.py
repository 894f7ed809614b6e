"""``aeroio run``: EKF odometry over a log with a learned (or ground-truth-noisy) velocity."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from aeroio.cli.app import app
from aeroio.cli.options import FormatOpt, ShippedModelOpt


@app.command("run")
def run_cmd(
    log: Annotated[Path, typer.Argument(help="Flight log.")],
    model: ShippedModelOpt = None,
    output: Annotated[Path, typer.Option("-o", "--output", help="Folder to write.")] =
    Path("out/run"),
    fmt: FormatOpt = None,
    velocity_source: Annotated[str, typer.Option(help="network or gt-noisy.")] = "network",
    init: Annotated[str, typer.Option(help="gt, static or given.")] = "gt",
    gt_sigma: Annotated[float, typer.Option(help="gt-noisy noise, m/s.")] = 0.1,
    seed: Annotated[int, typer.Option(help="Seed of the gt-noisy noise.")] = 0,
    update_rate: Annotated[float, typer.Option(help="Velocity updates per second.")] = 20.0,
    meas_scale: Annotated[float, typer.Option(help="Scale of the network's Σ.")] = 1.0,
    gate_prob: Annotated[float, typer.Option(help="χ² gate quantile (0: off).")] = 0.999,
    acc_noise: Annotated[float, typer.Option(help="m/s²/√Hz.")] = 0.03,
    gyr_noise: Annotated[float, typer.Option(help="rad/s/√Hz.")] = 2e-3,
) -> None:
    """EKF odometry over a log: writes the trajectory (TUM: t x y z qx qy qz qw), velocities,
    biases, covariance diagonals and update records; prints ATE/AVE when the log has ground
    truth."""
    from aeroio.eval.metrics import compute
    from aeroio.filter.ekf import FilterConfig
    from aeroio.filter.pipeline import OdometryOptions, run_odometry
    from aeroio.models.inference import Predictor
    from aeroio.readers import read_log

    flight = read_log(log, fmt)
    cfg = FilterConfig(update_rate=update_rate, meas_scale=meas_scale, gate_prob=gate_prob,
                       acc_noise=acc_noise, gyr_noise=gyr_noise)
    opts = OdometryOptions(init=init, source=velocity_source, gt_sigma=gt_sigma, seed=seed)
    predictor = None
    if velocity_source == "network":
        from aeroio.models.shipped import shipped_checkpoint

        predictor = Predictor.from_checkpoint(str(model or shipped_checkpoint()))
    res, meas = run_odometry(flight, opts, cfg, predictor)
    files = res.write(output, flight.name)
    typer.echo(f"{flight.name}: {res.t[-1] - res.t[0]:.1f} s, {res.n_accepted} updates "
               f"({meas.source}), {res.n_rejected} rejected by the χ² gate")
    if flight.gt is not None:
        align = "none" if init == "gt" else "yaw"  # heading is unobservable without GT
        m = compute(res.t, res.p, res.v, flight.gt, res.q, align=align)
        if align != "none":
            typer.echo("  (metrics after yaw + translation alignment: the run did not start "
                       "from ground truth)")
        typer.echo(f"  ATE {m.ate:.3f} m  RTE {m.rte:.3f} m  AVE {m.ave:.3f} m/s  "
                   f"RVE {m.rve:.3f} m/s  attitude {m.att_deg:.2f}°")
    typer.echo(f"  wrote {files['trajectory']} and {len(files) - 1} more files in {output}")
