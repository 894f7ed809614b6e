"""Command-line options shared by several commands."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

FormatOpt = Annotated[str | None, typer.Option(
    "--format", "-f", help="Reader to use (default: detected from the file).")]
ShippedModelOpt = Annotated[str | None, typer.Option(
    "--model", "-m", help="Shipped model name (`aeroio models`) or checkpoint (.pt); default: "
    "the shipped aiio-sim.")]


class FilterOpts:
    """Filter options shared by ``run`` and ``evaluate``: None leaves the model's tuned setting
    (or the FilterConfig default)."""

    config = Annotated[Path | None, typer.Option(
        "--filter-config", help="TOML file of FilterConfig fields (over the model's settings).")]
    update_rate = Annotated[float | None, typer.Option(help="Velocity updates per second, Hz.")]
    meas_scale = Annotated[float | None, typer.Option(help="Scale of the network's Σ.")]
    gate_prob = Annotated[float | None, typer.Option(help="χ² gate quantile (0: off).")]
    acc_noise = Annotated[float | None, typer.Option(
        help="Accelerometer noise density, m/s²/√Hz.")]
    gyr_noise = Annotated[float | None, typer.Option(help="Gyroscope noise density, rad/s/√Hz.")]


def filter_overrides(checkpoint, config_file: Path | None, **options):
    """The filter settings of ``checkpoint`` (tuned, else defaults), then the fields of
    ``config_file``, then the ``options`` that were given."""
    import tomllib
    from dataclasses import asdict, replace

    from aeroio.errors import AeroioError
    from aeroio.filter.ekf import FilterConfig
    from aeroio.filter.settings import filter_config

    cfg = filter_config(checkpoint)
    if config_file is not None:
        try:
            d = tomllib.loads(Path(config_file).read_text())
        except FileNotFoundError:
            raise AeroioError(f"{config_file}: filter config not found") from None
        except (tomllib.TOMLDecodeError, UnicodeDecodeError) as e:
            raise AeroioError(f"{config_file}: malformed filter config: {e}") from None
        try:
            cfg = FilterConfig.from_dict({**asdict(cfg), **d})
        except (AeroioError, TypeError) as e:
            raise AeroioError(f"{config_file}: {e}") from None
    changes = {k: v for k, v in options.items() if v is not None}
    return replace(cfg, **changes) if changes else cfg


def require_positive(**values: float) -> None:
    """Each ``--name value`` must be a finite number > 0 (a usage error, exit 2, otherwise)."""
    import math

    for name, v in values.items():
        if not (math.isfinite(v) and v > 0):
            raise typer.BadParameter(f"must be > 0, got {v}",
                                     param_hint=f"--{name.replace('_', '-')}")


def host_port(value: str, option: str) -> tuple[str, int]:
    """``HOST:PORT`` → (host, port), or a usage error naming ``option``."""
    host, sep, port = value.rpartition(":")
    if not sep or not host or not port.isdigit() or not 0 <= int(port) <= 65535:
        raise typer.BadParameter(f"{value!r} is not HOST:PORT (e.g. 127.0.0.1:9870)",
                                 param_hint=option)
    return host, int(port)
