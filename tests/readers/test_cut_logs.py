"""Real flight-controller logs cut off as users bring them (power lost in flight, an incomplete
copy): what is intact reads the same as in the whole file and the cut is said, or the file is
refused in one line that says it was cut off."""

import numpy as np
import pandas as pd
import pytest

from aeroio.cli import main
from aeroio.errors import LogError
from aeroio.readers import read_log


def _cut(src, dst, fraction: float, extra: int = 0):
    data = src.read_bytes()
    dst.write_bytes(data[: int(len(data) * fraction) + extra])
    return dst


def _same_prefix(cut, whole, margin: float = 0.05):
    """The cut log's IMU equals the whole log's over their common span (but its last
    ``margin`` s, where a reader's filters see the end)."""
    keep = cut.imu.t < cut.imu.t[-1] - margin
    n = int(keep.sum())
    assert n > 100
    np.testing.assert_array_equal(cut.imu.t[:n], whole.imu.t[:n])
    np.testing.assert_array_equal(cut.imu.acc[:n], whole.imu.acc[:n])
    np.testing.assert_array_equal(cut.imu.gyr[:n], whole.imu.gyr[:n])


def test_a_blackbox_log_cut_mid_frame_reads_to_its_last_whole_frame(shared_data, tmp_path):
    src = shared_data / "fc" / "indiflight" / "iros2024_LOG00231.BFL"
    whole = read_log(src)
    assert not any("cut off" in c for c in whole.conversions)
    cut = read_log(_cut(src, tmp_path / "cut.BFL", 0.6, 7))  # 7 bytes into a frame
    said = " ".join(cut.conversions)
    assert "no end-of-log event: the log was cut off" in said
    assert "corrupt" not in said  # the frame cut at the end is no corrupt frame
    assert 0.4 * whole.duration < cut.duration < 0.7 * whole.duration
    _same_prefix(cut, whole)


def test_a_csv_export_cut_mid_row_drops_that_row_and_says_so(shared_data, tmp_path):
    src = shared_data / "fc" / "betaflight" / "hedlesschkn_LOG00001.01.csv"
    text = src.read_bytes()
    whole = read_log(src)
    assert text.endswith(b"\n") and not any("line break" in r for r in whole.repairs)
    # cut inside a number of a row: "…, 1.25" would read as 1.2 if the row were kept
    at = text.index(b",", int(len(text) * 0.6)) + 2
    cut = read_log(_cut(src, tmp_path / "cut.csv", at / len(text)))
    assert any("does not end with a line break: its last row" in r for r in cut.repairs)
    assert whole.imu.t.size == text.count(b"\n") - 1  # the header line, then one row a sample
    assert cut.imu.t.size == text[:at].count(b"\n") - 1  # every whole row, not the cut one
    _same_prefix(cut, whole, margin=0.0)


def test_a_cut_parquet_is_refused_saying_it_was_cut_off(shared_data, tmp_path, capsys):
    src = shared_data / "fc" / "crazyflie" / "train_square_20251017_run2.parquet"
    cut = _cut(src, tmp_path / "run.parquet", 0.6)
    with pytest.raises(LogError) as e:
        read_log(cut)
    msg = str(e.value)
    assert msg.startswith(str(cut)) and "no footer: the file is cut off" in msg
    assert main(["inspect", str(cut)]) == 2
    assert len(capsys.readouterr().err.strip().splitlines()) == 1


def test_a_ulog_cut_in_its_definitions_is_one_line_and_prints_nothing_else(
        shared_data, tmp_path, capsys):
    src = shared_data / "fc" / "px4" / "meng_fmuv4_indoor_vision_offboard.ulg"
    cut = _cut(src, tmp_path / "cut.ulg", 0.03)
    assert main(["inspect", str(cut)]) == 2
    out = capsys.readouterr()
    assert out.out == ""  # pyulog's own print is not passed on
    err = out.err.strip().splitlines()
    assert len(err) == 1 and str(cut) in err[0] and "corrupt or cut off" in err[0]


def test_a_parquet_of_other_columns_reads_through_a_mapping(tmp_path):
    t = np.arange(0, 3, 0.005)
    df = pd.DataFrame({"time_s": t, "a1": 0.1 * np.sin(t), "a2": 0.0 * t, "a3": 9.81 + 0 * t,
                       "g1": 0.01 * np.cos(t), "g2": 0.0 * t, "g3": 0.02 + 0 * t})
    df.to_parquet(tmp_path / "f.parquet")
    mapping = tmp_path / "m.toml"
    mapping.write_text('[time]\ncolumn = "time_s"\n[imu]\nacc = ["a1", "a2", "a3"]\n'
                       'gyr = ["g1", "g2", "g3"]\n')
    log = read_log(tmp_path / "f.parquet", fmt="csv", mapping=mapping)
    np.testing.assert_array_equal(log.imu.t, t)
    np.testing.assert_array_equal(log.imu.acc[:, 0], df["a1"].to_numpy())
    np.testing.assert_array_equal(log.imu.gyr[:, 2], df["g3"].to_numpy())
