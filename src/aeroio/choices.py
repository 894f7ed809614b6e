"""Options with a fixed set of values, as string enums parsed once at the boundary (a config
file, a command-line option or a caller's plain string): compare them like strings, store and
print them as their value."""

from __future__ import annotations

from enum import Enum, StrEnum
from typing import Any, TypeVar

from aeroio.errors import AeroioError

E = TypeVar("E", bound=StrEnum)


def parse_choice(kind: type[E], value: Any, what: str) -> E:
    """``value`` as a member of ``kind``, or one :class:`AeroioError` line naming ``what`` and
    the allowed values."""
    try:
        return kind(value)
    except (ValueError, TypeError):
        raise AeroioError(f"{what} {value!r} is not one of "
                          f"{', '.join(m.value for m in kind)}") from None


def plain(x: Any) -> Any:
    """``x`` (nested dicts, lists, tuples) with every enum member replaced by its value: what
    configurations are saved as (checkpoints are read with ``weights_only``, which refuses
    other classes)."""
    if isinstance(x, Enum):
        return x.value
    if isinstance(x, dict):
        return {k: plain(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return type(x)(plain(v) for v in x)
    return x
