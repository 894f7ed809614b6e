"""Data sources: globs, splits, and the first-N-seconds cut of few-data experiments."""

import pytest

from aeroio.data.sources import Source, load, split_logs
from aeroio.errors import AeroioError


def test_seconds_keeps_the_first_part_of_each_log(sim_files):
    full = load(Source(f"{sim_files}/*.h5"), 100.0)
    short = load(Source(f"{sim_files}/*.h5", seconds=3.0), 100.0)
    assert len(short) == len(full) == 2
    for a, b in zip(full, short, strict=True):
        assert b.t[0] == pytest.approx(a.t[0], abs=0.011)
        assert b.t[-1] - b.t[0] == pytest.approx(3.0, abs=0.02)
    parts = split_logs((Source(f"{sim_files}/f0.h5", seconds=4.0, split="train"),), (1, 0, 0),
                       100.0)
    assert parts["train"][0].duration == pytest.approx(4.0, abs=0.02)


@pytest.mark.parametrize("bad", [0, -1.0, True, "60"])
def test_seconds_must_be_positive(bad):
    with pytest.raises(AeroioError, match="seconds must be a number > 0"):
        Source("x", seconds=bad)


def test_unknown_split_is_refused():
    with pytest.raises(AeroioError, match="unknown split 'tset'"):
        Source("x", split="tset")
