"""Reading the TOML and JSON files users write or bring (filter configs, ablations, platforms,
calibrations): one place for the one-line errors of a missing, undecodable or malformed file."""

from __future__ import annotations

import json
import tomllib
from pathlib import Path

from aeroio.errors import AeroioError


def read_toml(path: str | Path, what: str) -> dict:
    """The table in the TOML file ``path``; an :class:`AeroioError` naming the file and ``what``
    it should be ("filter config", "platform file", …) when it is missing or malformed."""
    path = Path(path)
    try:
        return tomllib.loads(path.read_text())
    except FileNotFoundError:
        raise AeroioError(f"{path}: {what} not found") from None
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as e:
        raise AeroioError(f"{path}: malformed {what}: {e}") from None


def read_json(path: str | Path, what: str):
    """The value in the JSON file ``path``; errors as :func:`read_toml`'s."""
    path = Path(path)
    try:
        return json.loads(path.read_text())
    except FileNotFoundError:
        raise AeroioError(f"{path}: {what} not found") from None
    except (json.JSONDecodeError, UnicodeDecodeError) as e:
        raise AeroioError(f"{path}: malformed {what}: {e}") from None
