"""The Typer application and the registration of every sub-command module."""

from __future__ import annotations

import importlib

import typer

app = typer.Typer(
    name="aeroio", no_args_is_help=True, add_completion=False, pretty_exceptions_enable=False,
    help="Learned aerodynamics-inspired inertial odometry for quadrotors.",
)

# Importing the modules registers their commands on `app`, in data-flow order (the order of
# `aeroio --help`); they import heavy code lazily.
for _module in ("logs", "sim", "train", "adapt", "run", "evaluate", "live", "demo"):
    importlib.import_module(f"aeroio.cli.{_module}")
