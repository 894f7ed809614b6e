"""Checkpoints shipped inside the package (trained by aeroio; see docs/models.md for how each
was made and ``models/*.json`` for its record)."""

from __future__ import annotations

import json
from importlib import resources
from pathlib import Path

from aeroio.errors import AeroioError

DEFAULT = "aiio-sim"
"""The default shipped model: AI-IO pretrained on simulated flights of every platform preset."""


def _dir() -> Path:
    return Path(str(resources.files("aeroio.models") / "weights"))


def available() -> list[str]:
    """Names of the shipped checkpoints."""
    d = _dir()
    return sorted(p.stem for p in d.glob("*.pt")) if d.is_dir() else []


def shipped_checkpoint(name: str = DEFAULT) -> Path:
    """Path of a shipped checkpoint."""
    p = _dir() / f"{name}.pt"
    if not p.exists():
        raise AeroioError(f"no shipped model {name!r} (available: "
                          f"{', '.join(available()) or 'none'})")
    return p


def record(name: str = DEFAULT) -> dict:
    """How a shipped checkpoint was trained (data, seed, epochs, validation figures)."""
    p = _dir() / f"{name}.json"
    if not p.exists():
        raise AeroioError(f"no training record for shipped model {name!r}")
    return json.loads(p.read_text())
