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


@pytest.mark.parametrize("kind", ["collective", "command"])
def test_what_the_rotor_columns_hold_reads_back(tmp_path, circle_log, kind):
    """Not only the default: a collective speed, or motor commands (fractions 0..1, not rad/s),
    stay what they are through the native format (a command log read back as speeds would feed
    0..1 rad/s to a speed network)."""
    from aeroio.log.types import Rotors

    r = circle_log.rotors
    speed = r.speed / r.speed.max() if kind == "command" else r.speed
    log = circle_log.replace(rotors=Rotors(r.t, speed, **{kind: True}))
    back = read_native(write_native(log, tmp_path / "f.h5")).rotors
    assert (back.collective, back.command) == (kind == "collective", kind == "command")
    np.testing.assert_array_equal(back.speed, speed)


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


_CORRUPT = ["platform_not_json", "platform_list", "drop_rotor_time_offset", "bytes_imu_t",
            "rotor_3_columns", "drop_gt_q", "nan_lever_arm", "R_body_imu_shape", "drop_name",
            "repairs_not_list", "string_acc"]


@pytest.mark.parametrize("kind", _CORRUPT)
def test_corrupted_native_metadata_and_datasets_give_one_line(tmp_path, circle_log, kind):
    """Every corruption of a native file's attributes or datasets is one LogError line naming
    the file and the attribute or dataset — never another exception."""
    from aeroio.log.types import Platform

    log = circle_log.replace(platform=Platform("quad", 1.0, 4))
    path = write_native(log, tmp_path / "f.h5")
    with h5py.File(path, "a") as f:
        a = f.attrs
        if kind == "platform_not_json":
            a["platform"] = "{mass: heavy"
        elif kind == "platform_list":
            a["platform"] = "[1, 2]"
        elif kind == "drop_rotor_time_offset":
            del a["rotor_time_offset"]
        elif kind == "bytes_imu_t":
            del f["imu/t"]
            f["imu/t"] = np.array([b"t%d" % i for i in range(log.imu.t.size)])
        elif kind == "rotor_3_columns":
            speed = f["rotors/speed"][()]
            del f["rotors/speed"]
            f["rotors/speed"] = speed[:, :3]
        elif kind == "drop_gt_q":
            del f["gt/q"]
        elif kind == "nan_lever_arm":
            a["lever_arm"] = np.array([0.0, np.nan, 0.0])
        elif kind == "R_body_imu_shape":
            a["R_body_imu"] = np.eye(2)
        elif kind == "drop_name":
            del a["name"]
        elif kind == "repairs_not_list":
            a["repairs"] = '"fixed"'
        elif kind == "string_acc":
            del f["imu/acc"]
            f["imu/acc"] = np.array([[b"a", b"b", b"c"]] * log.imu.t.size)
    with pytest.raises(LogError) as e:
        read_native(path)
    msg = str(e.value)
    assert "\n" not in msg and msg.startswith(str(path)), msg
