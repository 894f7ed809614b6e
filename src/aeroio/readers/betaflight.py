"""Betaflight blackbox logs exported as CSV (``blackbox_decode`` or Blackbox Explorer), read
through a built-in column mapping (:mod:`aeroio.readers.csvmap`).

Publisher conventions → aeroio: ``time (us)`` µs (→ s); ``gyroADC[0..2]`` deg/s and
``accSmooth[0..2]`` raw counts (``acc_1G`` counts per g) in Betaflight's sensor frame, x forward,
y left, z up (already FLU); ``eRPM[0..3]`` electrical RPM / 100 (mechanical RPM = eRPM /
(poles / 2); rad/s = × 2π/60). Blackbox Explorer writes the log header as ``"key","value"`` rows
before the column names: ``motor_poles`` and ``acc_1G`` are taken from them when present, else the
defaults below (say so in the conversions). A blackbox has no velocity reference: such logs run
(``--init static``) but train only against a reference from elsewhere.
"""

from __future__ import annotations

import csv
from pathlib import Path

from aeroio.errors import LogError
from aeroio.log.clean import GapPolicy
from aeroio.log.types import FlightLog
from aeroio.readers.csvmap import read_csv_mapped

DEFAULT_POLES = 14
"""Motor poles of a typical 5-inch motor (12N14P)."""
DEFAULT_ACC_1G = 2048
"""Accelerometer counts per g at ±16 g (MPU6000, ICM426xx, BMI270 in Betaflight)."""
HEADER_SCAN = 400
"""Lines searched for the column-name row."""


def is_betaflight_csv(path: Path) -> bool:
    """Whether the CSV at ``path`` looks like a blackbox export (its column row has gyroADC and
    eRPM columns within the first :data:`HEADER_SCAN` lines)."""
    return _header(path)[0] is not None


def _header(path: Path) -> tuple[int | None, dict[str, str]]:
    """Index of the column-name row (None when absent) and the ``"key","value"`` rows above it."""
    meta: dict[str, str] = {}
    with path.open(newline="", errors="replace") as f:
        for i, row in enumerate(csv.reader(f)):
            if i >= HEADER_SCAN:
                break
            cells = [c.strip() for c in row]
            if "gyroADC[0]" in cells and "time (us)" in cells:
                return i, meta
            if len(cells) == 2:
                meta[cells[0]] = cells[1]
    return None, meta


def mapping(poles: float, acc_1g: float, n_motors: int = 4) -> dict:
    """The column mapping of a blackbox CSV export."""
    return {
        "time": {"column": "time (us)", "scale": 1e-6},
        "imu": {"acc": [f"accSmooth[{i}]" for i in range(3)],
                "gyr": [f"gyroADC[{i}]" for i in range(3)], "acc_unit": "counts",
                "acc_1g": acc_1g, "gyr_unit": "deg/s", "frame": "flu"},
        "rotors": {"speed": [f"eRPM[{i}]" for i in range(n_motors)], "unit": "erpm100",
                   "poles": poles},
        "platform": {"name": "Betaflight"},
    }


def _number(meta: dict[str, str], key: str, default: float, file: str) -> tuple[float, str]:
    if key not in meta:
        return default, f"{key} not in the log's header: assumed {default:g}"
    try:
        x = float(meta[key].split(",")[0])
    except ValueError:
        raise LogError(f"header value {key} = {meta[key]!r} is not a number", file=file) \
            from None
    if not x > 0:
        raise LogError(f"header value {key} = {meta[key]!r} must be > 0", file=file)
    return x, f"{key} = {x:g} from the log's header"


def read_betaflight(path: str | Path, policy: GapPolicy | None = None) -> FlightLog:
    """Read a Betaflight blackbox CSV export (see the module docstring)."""
    path = Path(path)
    file = str(path)
    if not path.exists():
        raise LogError("file not found", file=file)
    row, meta = _header(path)
    if row is None:
        raise LogError("no blackbox column row (time (us), gyroADC[0], …) in the first "
                       f"{HEADER_SCAN} lines", file=file)
    with path.open(newline="", errors="replace") as f:
        for i, r in enumerate(csv.reader(f)):
            if i == row:
                cols = [c.strip() for c in r]
                break
    n = sum(1 for c in cols if c.startswith("eRPM["))
    if n == 0:
        raise LogError("no eRPM columns (enable bidirectional DShot and the blackbox's RPM "
                       "field)", file=file)
    poles, said_p = _number(meta, "motor_poles", DEFAULT_POLES, file)
    acc_1g, said_a = _number(meta, "acc_1G", DEFAULT_ACC_1G, file)
    log = read_csv_mapped(path, mapping(poles, acc_1g, n), policy, skiprows=row,
                          source="betaflight")
    return log.replace(conversions=(*log.conversions, said_p, said_a,
                                    "eRPM/100 × 100 / (poles/2) × 2π/60 → rad/s"))
