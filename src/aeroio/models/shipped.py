"""Checkpoints shipped inside the package (trained by aeroio; see docs/models.md for how each
was made and ``models/*.json`` for its record; :mod:`aeroio.train.ship` puts them there)."""

from __future__ import annotations

import hashlib
import json
from importlib import resources
from pathlib import Path

from aeroio.errors import AeroioError

DEFAULT = "aiio-sim"
"""The default shipped model: AI-IO pretrained on simulated flights of every platform preset."""


def weights_dir() -> Path:
    """The folder of the shipped checkpoints and their records."""
    return Path(str(resources.files("aeroio.models") / "weights"))


def available() -> list[str]:
    """Names of the shipped checkpoints."""
    d = weights_dir()
    return sorted(p.stem for p in d.glob("*.pt")) if d.is_dir() else []


def shipped_checkpoint(name: str = DEFAULT) -> Path:
    """Path of a shipped checkpoint."""
    p = weights_dir() / f"{name}.pt"
    if not p.exists():
        raise AeroioError(f"no shipped model {name!r} (available: "
                          f"{', '.join(available()) or 'none'})")
    return p


def resolve(model: str | Path | None) -> Path:
    """A checkpoint path from what a user typed: a shipped model's name (``aiio-dido``), a
    checkpoint file, or None for the default shipped model. Checked before torch is imported."""
    if model is None:
        return shipped_checkpoint()
    p = Path(model)
    if p.is_file():
        return p
    if str(model) in available():
        return shipped_checkpoint(str(model))
    if p.exists():
        raise AeroioError(f"{p}: is not a checkpoint file")
    raise AeroioError(f"{model}: no such checkpoint file or shipped model (shipped: "
                      f"{', '.join(available()) or 'none'}; `aeroio models` lists them)")


def record(name: str = DEFAULT) -> dict:
    """How a shipped checkpoint was trained (data, seed, epochs, validation figures)."""
    p = weights_dir() / f"{name}.json"
    if not p.exists():
        raise AeroioError(f"no training record for shipped model {name!r}")
    return json.loads(p.read_text())


def sha256(path: str | Path) -> str:
    """Hex SHA-256 of a file's bytes (an export names the checkpoint it holds by it)."""
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def export_beside(checkpoint: str | Path) -> Path | None:
    """The ONNX export shipped beside the shipped checkpoint of this name (``weights/NAME.onnx``,
    made by ``python -m aeroio.realtime.export NAME``), if there is one; whether it holds this
    checkpoint's weights is :func:`holds`."""
    path = weights_dir() / f"{Path(checkpoint).stem}.onnx"
    return path if path.is_file() else None


def holds(metadata: dict[str, str], checkpoint: str | Path) -> bool:
    """Whether an export's metadata names exactly this checkpoint's weights."""
    return metadata.get("aeroio_checkpoint_sha256") == sha256(checkpoint)
