"""Reading the TOML and JSON files users write or bring (filter configs, ablations, platforms,
calibrations): one place for the one-line errors of a missing, undecodable or malformed file;
and writing a file in place of another without ever leaving it half-written."""

from __future__ import annotations

import contextlib
import json
import tomllib
from collections.abc import Iterator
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


@contextlib.contextmanager
def replacing(path: str | Path) -> Iterator[Path]:
    """A temporary name beside ``path`` for the block to write; moved onto ``path`` when the
    block ends (so an existing file is never left half-written), removed when it fails. A
    ``path`` that is a folder is one :class:`AeroioError` line, before anything is written."""
    path = Path(path)
    if path.is_dir():
        raise AeroioError(f"{path}: is a folder, not a file name")
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    try:
        yield tmp
        tmp.replace(path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
