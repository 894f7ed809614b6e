"""Command-line options shared by several commands."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

FormatOpt = Annotated[str | None, typer.Option(
    "--format", "-f", help="Reader to use (default: detected from the file).")]
ShippedModelOpt = Annotated[Path | None, typer.Option(
    "--model", "-m", help="Checkpoint (.pt); default: the shipped aiio-sim.")]
