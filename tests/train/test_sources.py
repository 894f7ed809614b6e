"""Training data sources: globs, splits, and the first-N-seconds cut of few-data experiments."""

import pytest

from aeroio.errors import AeroioError
from aeroio.train.sources import Source, load, split_logs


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


def test_parts_keep_only_the_named_time_parts(sim_files):
    frac = (0.5, 0.25, 0.25)
    both = split_logs((Source(f"{sim_files}/f0.h5", parts=("train",)),
                       Source(f"{sim_files}/*.h5", parts=["val", "test"])), frac, 100.0)
    full = split_logs((Source(f"{sim_files}/*.h5"),), frac, 100.0)
    assert [g.name for g in both["train"]] == [full["train"][0].name]
    assert [g.duration for g in both["val"]] == [g.duration for g in full["val"]]
    assert len(both["test"]) == 2


@pytest.mark.parametrize("kw", [{"parts": ["tset"]}, {"parts": []},
                                {"parts": ["train"], "split": "val"}])
def test_bad_parts_are_refused(kw):
    with pytest.raises(AeroioError, match="parts must be a non-empty list"):
        Source("x", **kw)


def test_training_data_keep_only_the_named_parts(sim_files):
    from aeroio.train.config import TrainConfig
    from aeroio.train.loop import prepare_data

    src = [{"path": f"{sim_files}/f0.h5", "parts": ["train"]},
           {"path": f"{sim_files}/*.h5", "parts": ["val", "test"]}]
    seqs = prepare_data(TrainConfig.from_dict({"data": {"sources": src}}))
    assert len(seqs["train"]) == 1 and len(seqs["val"]) == len(seqs["test"]) == 2


def test_reference_sources_are_named_for_what_they_are():
    from aeroio.data.reference import ReferenceConfig

    with pytest.warns(UserWarning, match="'flight-controller' is now called 'fc-estimate'"):
        assert ReferenceConfig(source="flight-controller").source == "fc-estimate"
    with pytest.warns(UserWarning, match="now called 'gps-receiver'"):
        assert ReferenceConfig(source="gps").source == "gps-receiver"
    with pytest.warns(UserWarning, match="now called 'gps-grade'"):
        assert ReferenceConfig(source="gps", degrade={"rate": 5.0}).source == "gps-grade"
    with pytest.raises(AeroioError, match=r"gps-grade and \[data\.reference\.degrade\] go"):
        ReferenceConfig(source="gps-grade")


def test_a_log_whose_reference_differs_from_the_configured_one_is_an_error(shared_data,
                                                                          sim_files):
    """Never a silent substitute: the FC's estimate is not motion capture, and a GPS receiver
    reference reads the flight-controller log against its receiver."""
    f = shared_data / "fc" / "px4" / "fsyr_cubeorange_octo_gps_log61.ulg"
    with pytest.raises(AeroioError, match="reference is mocap but this log's is fc-estimate"):
        Source(str(f)).read(f)
    assert Source(str(f)).read(f, "gps-receiver").source == "px4-gps"
    assert Source(str(f)).read(f, "fc-estimate").source == "px4"
    sim = sim_files / "f0.h5"
    with pytest.raises(AeroioError, match="is gps-receiver but this log's is mocap"):
        Source(str(sim)).read(sim, "gps-receiver")
