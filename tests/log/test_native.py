import h5py
import numpy as np
import pytest

from aeroio.errors import LogError
from aeroio.log.native import is_native, read_native, write_native


def test_round_trip_is_lossless(tmp_path, circle_log):
    log = circle_log.replace(conversions=("a → b",), repairs=("fixed x",), rotor_time_offset=0.003)
    path = write_native(log, tmp_path / "f.h5")
    assert is_native(path)
    back = read_native(path)
    for name, s in log.streams().items():
        b = back.streams()[name]
        for k in ("t", *s.fields()):
            np.testing.assert_array_equal(getattr(b, k), getattr(s, k))
    assert back.conversions == log.conversions and back.repairs == log.repairs
    assert back.platform == log.platform and back.rotor_time_offset == 0.003
    assert back.rotors.collective == log.rotors.collective and back.origin == str(path)


def test_truncated_file_gives_one_line_error(tmp_path, circle_log):
    path = write_native(circle_log, tmp_path / "f.h5")
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 3])
    with pytest.raises(LogError) as e:
        read_native(path)
    assert str(e.value).startswith(str(path)) and "\n" not in str(e.value)


def test_not_hdf5_and_foreign_and_wrong_version(tmp_path, circle_log):
    p = tmp_path / "t.h5"
    p.write_text("hello")
    with pytest.raises(LogError, match="not a readable HDF5"):
        read_native(p)
    with h5py.File(tmp_path / "o.h5", "w") as f:
        f["x"] = 1
    with pytest.raises(LogError, match="not an aeroio flight log"):
        read_native(tmp_path / "o.h5")
    path = write_native(circle_log, tmp_path / "v.h5")
    with h5py.File(path, "a") as f:
        f.attrs["schema_version"] = 99
    with pytest.raises(LogError, match="schema version 99"):
        read_native(path)
    with h5py.File(path, "a") as f:
        f.attrs["schema_version"] = 1
        del f["imu/gyr"]
    with pytest.raises(LogError, match="imu: missing dataset 'gyr'"):
        read_native(path)


def test_write_never_leaves_partial_file(tmp_path, circle_log):
    path = write_native(circle_log, tmp_path / "f.h5")
    assert not (tmp_path / "f.h5.tmp").exists() and path.stat().st_size > 0


def test_native_files_obey_the_gap_policy(tmp_path, circle_log, capsys):
    """A native file with 2 s cut out of every stream is refused like any other reader's input,
    by `aeroio inspect` too (exit 2), and a looser policy lets it through."""
    from aeroio.cli import main
    from aeroio.log.clean import GapPolicy
    from aeroio.log.types import GroundTruth, Imu
    from aeroio.readers import read_log

    log = circle_log

    def cut(t):
        return (t < 5.0) | (t > 7.0)

    k, g = cut(log.imu.t), cut(log.gt.t)
    holed = log.replace(imu=Imu(log.imu.t[k], log.imu.acc[k], log.imu.gyr[k]),
                        gt=GroundTruth(log.gt.t[g], log.gt.p[g], log.gt.q[g], log.gt.v[g]))
    path = write_native(holed, tmp_path / "holed.h5")
    with pytest.raises(LogError, match=r"imu\.t\[\d+\]: gap of 20\d\d\.\d ms"):
        read_log(path)
    assert main(["inspect", str(path)]) == 2
    assert "exceeds" in capsys.readouterr().err
    loose = read_log(path, policy=GapPolicy(imu=3.0, gt=3.0))
    assert loose.imu.t.size == k.sum()
