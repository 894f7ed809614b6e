"""Filter settings belong to the model: the noise model, σ calibration and IMU priors that
``aeroio tune`` chose for a checkpoint on its validation split, stored beside it.

A checkpoint ``X.pt`` keeps them in ``X.json`` under ``"filter"`` (for a shipped model that is
its training record ``NAME.json``); ``"tune"`` holds what the choice was based on. ``aeroio run``
and ``aeroio evaluate`` start from these settings; options given on the command line override
single fields."""

from __future__ import annotations

import json
from dataclasses import asdict, replace
from pathlib import Path
from typing import Any

from aeroio.errors import AeroioError
from aeroio.files import replacing
from aeroio.filter.ekf import FilterConfig


def settings_path(checkpoint: str | Path) -> Path:
    """Where the settings of ``checkpoint`` live: ``X.json`` beside ``X.pt``."""
    return Path(checkpoint).with_suffix(".json")


def load_settings(checkpoint: str | Path | None) -> FilterConfig | None:
    """The tuned filter settings of ``checkpoint`` (None when it has none)."""
    if checkpoint is None:
        return None
    p = settings_path(checkpoint)
    if not p.exists():
        return None
    try:
        d = json.loads(p.read_text())
    except (OSError, json.JSONDecodeError) as e:
        raise AeroioError(f"{p}: unreadable model record: {e}") from None
    f = d.get("filter") if isinstance(d, dict) else None
    if f is None:
        return None
    if not isinstance(f, dict):
        raise AeroioError(f"{p}: 'filter' must be a table of filter options")
    try:
        return FilterConfig.from_dict(f)
    except (AeroioError, TypeError) as e:
        raise AeroioError(f"{p}: {e}") from None


def save_settings(checkpoint: str | Path, cfg: FilterConfig, report: dict) -> Path:
    """Store ``cfg`` and the tuning ``report`` in the checkpoint's record (other keys kept)."""
    p = settings_path(checkpoint)
    d = json.loads(p.read_text()) if p.exists() else {}
    d["filter"] = asdict(cfg)
    d["tune"] = report
    with replacing(p) as tmp:
        tmp.write_text(json.dumps(d, indent=1))
    return p


def filter_config(checkpoint: str | Path | None, **overrides: object) -> FilterConfig:
    """The checkpoint's tuned settings (FilterConfig defaults when it has none) with the
    ``overrides`` that are not None applied."""
    base = load_settings(checkpoint) or FilterConfig()
    changes: dict[str, Any] = {k: v for k, v in overrides.items() if v is not None}
    return replace(base, **changes) if changes else base
