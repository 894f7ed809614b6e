"""Training data sources: globs, splits, and the first-N-seconds cut of few-data experiments."""

import numpy as np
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


@pytest.mark.parametrize("kw", [{"share": 0}, {"share": 1.5}, {"share": True},
                                {"share": "0.5"}, {"share": 0.5, "split": "val"}])
def test_bad_shares_are_refused(kw):
    with pytest.raises(AeroioError, match="share must be a number in"):
        Source("x", **kw)


def test_shares_summing_past_one_are_refused():
    from aeroio.train.config import TrainConfig

    with pytest.raises(AeroioError, match=r"shares sum to 1\.2"):
        TrainConfig.from_dict({"data": {"sources": [{"path": "a", "share": 0.6},
                                                    {"path": "b", "share": 0.6}]}})


def _trainer(tmp_path, sources, max_windows=4000):
    from aeroio.train.config import TrainConfig
    from aeroio.train.loop import Trainer, prepare_data

    cfg = TrainConfig.from_dict({"data": {"sources": sources}, "epochs": 1,
                                 "max_windows_per_epoch": max_windows, "threads": 1})
    return Trainer(cfg, tmp_path, data=prepare_data(cfg))


def test_an_epoch_draws_each_source_by_its_share(tmp_path, sim_files):
    """f0's training part (70 % of an 8 s flight) is a quarter of an epoch's windows beside f1's
    training part and all of f0 + f1 again; the rest is drawn alike over the others' windows."""
    t = _trainer(tmp_path, [{"path": f"{sim_files}/f0.h5", "parts": ["train"], "share": 0.25},
                            {"path": f"{sim_files}/*.h5", "split": "train"},
                            {"path": f"{sim_files}/f1.h5", "parts": ["val"]}])
    w = t.train_w
    first = w.seq_id == 0  # the shared source's sequence comes first
    assert t.window_p[first].sum() == pytest.approx(0.25)
    np.testing.assert_allclose(t.window_p[first], 0.25 / first.sum())
    np.testing.assert_allclose(t.window_p[~first], 0.75 / (~first).sum())
    order = t.order(1)
    assert order.size == 4000
    assert np.mean(first[order]) == pytest.approx(0.25, abs=0.03)  # 4σ of a binomial draw
    assert not np.array_equal(order, t.order(2))


def test_without_shares_an_epoch_is_a_permutation(tmp_path, sim_files):
    t = _trainer(tmp_path, [{"path": f"{sim_files}/*.h5"}], max_windows=None)
    assert t.window_p is None
    np.testing.assert_array_equal(np.sort(t.order(1)), np.arange(len(t.train_w)))


def test_shares_that_leave_nothing_for_the_other_sources_are_refused(tmp_path, sim_files):
    with pytest.raises(AeroioError, match="leave nothing for the sources without a share"):
        _trainer(tmp_path, [{"path": f"{sim_files}/f0.h5", "share": 1.0},
                            {"path": f"{sim_files}/f1.h5"}])


def test_a_share_on_a_source_without_training_data_is_refused():
    with pytest.raises(AeroioError, match="share must be a number in"):
        Source("x", parts=["val", "test"], share=0.5)


def test_shares_hold_when_the_reference_is_conditioned(sim_files):
    """A GPS-grade reference cuts and conditions each log before it is windowed; the share is
    still spread over the shared source's training parts by length."""
    from aeroio.train.config import TrainConfig
    from aeroio.train.loop import prepare_data

    cfg = TrainConfig.from_dict({"data": {
        "sources": [{"path": f"{sim_files}/f0.h5", "share": 0.4},
                    {"path": f"{sim_files}/f1.h5"}],
        "reference": {"source": "gps-grade", "degrade": {"seed": 4}}}})
    seqs = prepare_data(cfg)
    shares = {s.name: s.share for s in seqs["train"]}  # f0 flies the random route, f1 a circle
    assert shares == {"sim-fpv5-random-s200[train]": pytest.approx(0.4),
                      "sim-fpv5-circle-s201[train]": None}
    assert all(s.share is None for s in seqs["val"] + seqs["test"])


def test_a_share_on_a_source_left_without_training_parts_is_refused(sim_files):
    from aeroio.train.config import TrainConfig
    from aeroio.train.loop import prepare_data

    cfg = TrainConfig.from_dict({"data": {"fractions": [0.0, 0.5, 0.5], "sources": [
        {"path": f"{sim_files}/f0.h5", "share": 0.5}, {"path": f"{sim_files}/f1.h5"}]}})
    with pytest.raises(AeroioError, match="has a share but no training data"):
        prepare_data(cfg)


@pytest.mark.parametrize("reference", [{}, {"source": "gps-grade", "degrade": {"seed": 4}}])
def test_training_data_take_the_models_rotor_delay(sim_files, reference):
    """Every part of every split carries the model's rotor delay, with the reference as it is
    and conditioned: its rotor values are the telemetry stamped that much later."""
    from aeroio.readers import read_log
    from aeroio.train.config import TrainConfig
    from aeroio.train.loop import prepare_data

    cfg = TrainConfig.from_dict({"model": {"rotor_delay": 0.05},
                                 "data": {"sources": [{"path": f"{sim_files}/f0.h5"}],
                                          "reference": reference}})
    seqs = prepare_data(cfg)
    log = read_log(f"{sim_files}/f0.h5")
    for split in ("train", "val", "test"):
        (s,) = seqs[split]
        assert s.rotor_delay == 0.05
        want = np.interp(s.t + 0.05, log.rotors.t, log.rotors.speed[:, 0])
        np.testing.assert_allclose(s.rotor[:, 0], want, rtol=1e-9)


def test_a_source_is_found_through_a_recorded_root_that_does_not_exist(tmp_path):
    """A checkpoint records its data's root as it was (``runs``); on a fresh clone that folder
    is absent, and ``runs/../data/x*`` must still name ``data/x*``."""
    from aeroio.train.sources import expand

    (tmp_path / "data").mkdir()
    for name in ("x1.h5", "x2.h5", "x.json"):
        (tmp_path / "data" / name).write_bytes(b"")
    got = expand(Source(path="../data/x*"), tmp_path / "runs")
    assert [p.name for p in got] == ["x1.h5", "x2.h5"]
    with pytest.raises(AeroioError, match="matches no file"):
        expand(Source(path="../data/y*"), tmp_path / "runs")
