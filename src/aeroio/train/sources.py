"""Data sources named in a training configuration: files, folders or globs of flight logs, read
and split as training cuts them (the reading is here, above the data layer, which does no I/O)."""

from __future__ import annotations

import glob
import os
from dataclasses import dataclass
from pathlib import Path

from aeroio.data.sequence import Sequence, from_log
from aeroio.data.splits import SPLITS, split_in_time
from aeroio.errors import AeroioError
from aeroio.log.resample import ImuResampling
from aeroio.log.types import reference_kind

GPS_READER = {"px4": "px4-gps", "ardupilot": "ardupilot-gps"}
"""A flight-controller log's reader against its GPS receiver."""


@dataclass(frozen=True)
class Source:
    """Logs to read. ``path`` may be a glob (relative paths are taken from the config file's
    folder); ``split`` puts every sequence of the source into train, val or test instead of
    splitting each sequence in time."""

    path: str
    format: str | None = None
    """Reader (default: detected)."""
    split: str | None = None
    """train, val or test; None: time fractions within each sequence."""
    seconds: float | None = None
    """Use only the first this many seconds of each log (few-data experiments; None: all)."""
    parts: tuple[str, ...] | None = None
    """When split in time (``split`` None): only these parts of each log, e.g. ["train"] for
    few-data training beside a source giving ["val", "test"] of every flight (None: all)."""
    share: float | None = None
    """Fraction (0…1] of each epoch's training windows drawn from this source's training
    parts, with replacement when it has fewer: fine-tuning on a few real flights beside
    simulated ones that keep the envelope the real ones lack (e.g. 0.5). Sources without a share
    split what is left in proportion to their windows; None: every training window alike."""

    def __post_init__(self) -> None:
        if self.split is not None and self.split not in SPLITS:
            raise AeroioError(f"data source {self.path!r}: unknown split {self.split!r} "
                              "(train, val or test)")
        if self.parts is not None:
            object.__setattr__(self, "parts", tuple(self.parts))
            bad = [p for p in self.parts if p not in SPLITS]
            if bad or not self.parts or self.split is not None:
                raise AeroioError(f"data source {self.path!r}: parts must be a non-empty list "
                                  "of train, val and test, and needs split unset")
        if self.share is not None and (isinstance(self.share, bool)
                                       or not isinstance(self.share, int | float)
                                       or not 0 < self.share <= 1
                                       or self.split not in (None, "train")
                                       or "train" not in (self.parts or ("train",))):
            raise AeroioError(f"data source {self.path!r}: share must be a number in (0, 1] on "
                              f"a source of training data, got {self.share!r}")
        if self.seconds is not None and not (isinstance(self.seconds, int | float)
                                             and not isinstance(self.seconds, bool)
                                             and self.seconds > 0):
            raise AeroioError(f"data source {self.path!r}: seconds must be a number > 0, got "
                              f"{self.seconds!r}")

    def read(self, path: Path, reference: str = "mocap"):
        """The ``FlightLog`` at ``path`` (one of :func:`expand`'s), cut to ``seconds``, whose
        reference is ``reference`` (a ReferenceSource value): a flight-controller log is read
        against its GPS receiver for ``gps-receiver``; a log whose reference is another is an
        error, never a silent substitute."""
        from aeroio.readers import detect_format, read_log

        fmt = self.format
        if reference == "gps-receiver" and fmt is None:
            fmt = detect_format(path)
            fmt = GPS_READER.get(fmt, fmt)
        log = read_log(path, fmt)
        has = reference_kind(log.source)
        want = "mocap" if reference == "gps-grade" else reference
        if has != want:
            hint = {"fc-estimate": "set [data.reference] source = \"fc-estimate\" (or "
                    "\"gps-receiver\" to train on its GPS receiver)",
                    "gps-receiver": "set [data.reference] source = \"gps-receiver\"",
                    "mocap": "its reference is motion capture or a simulator's truth: set "
                    "[data.reference] source = \"mocap\""}[has]
            raise AeroioError(f"{path}: the training reference is {reference} but this log's "
                              f"is {has} ({log.source} reader): {hint}")
        if self.seconds is not None:
            log = log.crop(log.t0, log.t0 + self.seconds)
        return log

    def keeps(self, part: str) -> bool:
        """Whether the time part ``part`` of this source's logs is used."""
        return self.parts is None or part in self.parts


def expand(source: Source, root: Path | None = None) -> list[Path]:
    """Paths matched by ``source.path`` (sorted), relative to ``root``. The joined pattern is
    normalised first: a checkpoint's recorded root (``runs``) need not exist for
    ``runs/../../shared/…`` to name ``../shared/…``."""
    pattern = source.path
    if root is not None and not Path(pattern).is_absolute():
        pattern = os.path.normpath(root / pattern)
    paths = sorted(Path(p) for p in glob.glob(pattern))
    if not paths:
        raise AeroioError(f"data source {source.path!r} matches no file")
    return [p for p in paths if not p.name.endswith((".json", ".toml", ".txt"))]


def split_logs(sources: tuple[Source, ...], fractions: tuple[float, float, float], rate: float,
               root: Path | None = None, splits: tuple[str, ...] = ("train", "val", "test"),
               reference: str = "mocap") -> dict[str, list]:
    """The flight logs (``FlightLog``) of each of ``splits``, as training cuts them: whole logs
    of the sources assigned to a split, and of the other sources the time part that
    :func:`~aeroio.data.splits.split_by_fraction` gives that split on the ``rate`` Hz grid.
    Each file is read once."""
    splits = tuple(dict.fromkeys(splits))  # each once
    for split in splits:
        if split not in SPLITS:
            raise AeroioError(f"unknown split {split!r} ({', '.join(SPLITS)})")
    out: dict[str, list] = {split: [] for split in splits}
    for src in sources:
        if src.split is not None and src.split not in out:
            continue
        for p in expand(src, root):
            log = src.read(p, reference)
            if src.split is not None:
                out[src.split].append(log)
                continue
            mine = tuple(s for s in splits if src.keeps(s))
            for split, part in split_in_time(log, fractions, rate, mine).items():
                out[split].append(part)
    return out


def load(source: Source, rate: float, root: Path | None = None, reference: str = "mocap",
         imu: ImuResampling = ImuResampling.sample, rotor_delay: float = 0.0) -> list[Sequence]:
    """Read and resample every log of ``source`` (whose reference must be ``reference``), the
    IMU as ``imu`` says, the rotor telemetry ``rotor_delay`` s earlier than stamped."""
    return [from_log(source.read(p, reference), rate, imu=imu, rotor_delay=rotor_delay)
            for p in expand(source, root)]
