"""The Typer application and the registration of every sub-command module."""

from __future__ import annotations

import typer

app = typer.Typer(
    name="aeroio", no_args_is_help=True, add_completion=False, pretty_exceptions_enable=False,
    help="Learned aerodynamics-inspired inertial odometry for quadrotors.",
)

# Importing the modules registers their commands on `app`; they import heavy code lazily.
from aeroio.cli import demo as _demo  # noqa: E402,F401
from aeroio.cli import evaluate as _evaluate  # noqa: E402,F401
from aeroio.cli import live as _live  # noqa: E402,F401
from aeroio.cli import logs as _logs  # noqa: E402,F401
from aeroio.cli import run as _run  # noqa: E402,F401
from aeroio.cli import sim as _sim  # noqa: E402,F401
from aeroio.cli import train as _train  # noqa: E402,F401
