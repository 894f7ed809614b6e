import numpy as np
import pandas as pd
import pytest

from aeroio.errors import LogError
from aeroio.log.checks import check_conventions
from aeroio.readers import read_log
from aeroio.readers.neurobem import CSV_COLUMNS
from tests.conftest import analytic_log

MAPPING = """
[time]
column = "stamp_ns"
scale = 1e-9
[imu]
acc = ["ax", "ay", "az"]
gyr = ["gx", "gy", "gz"]
acc_unit = "g"
gyr_unit = "deg/s"
frame = "frd"
[rotors]
speed = ["m1", "m2", "m3", "m4"]
unit = "rpm"
[gt]
p = ["px", "py", "pz"]
q = ["qw", "qx", "qy", "qz"]
q_order = "wxyz"
[platform]
name = "my quad"
mass = 0.8
"""


def _write(tmp_path, log, rotor_every=4):
    frd = np.diag([1.0, -1.0, -1.0])
    acc = log.imu.acc @ frd / 9.80665
    gyr = np.degrees(log.imu.gyr @ frd)
    df = pd.DataFrame({"stamp_ns": (log.imu.t * 1e9).round().astype(np.int64)})
    for i, a in enumerate("xyz"):
        df[f"a{a}"], df[f"g{a}"], df[f"p{a}"] = acc[:, i], gyr[:, i], log.gt.p[:, i]
    for i, a in enumerate("xyzw"):
        df[f"q{a}"] = log.gt.q[:, i]
    rpm = log.rotors.speed * 60 / (2 * np.pi)
    for j in range(4):
        col = np.full(len(df), np.nan)
        col[::rotor_every] = rpm[::rotor_every, j]
        df[f"m{j + 1}"] = col
    df.to_csv(tmp_path / "log.csv", index=False)
    (tmp_path / "map.toml").write_text(MAPPING)
    return tmp_path / "log.csv", tmp_path / "map.toml"


def test_mapped_csv_converts_units_frames_and_rates(tmp_path):
    src = analytic_log(duration=5.0)
    csv, mapping = _write(tmp_path, src)
    log = read_log(csv, mapping=mapping)
    np.testing.assert_allclose(log.imu.acc, src.imu.acc, atol=1e-9)
    np.testing.assert_allclose(log.imu.gyr, src.imu.gyr, atol=1e-9)
    np.testing.assert_allclose(log.rotors.speed, src.rotors.speed[::4], rtol=1e-12)
    assert log.rotors.t.size == src.imu.t[::4].size and log.platform.mass == 0.8
    np.testing.assert_allclose(log.gt.v, np.gradient(src.gt.p, src.gt.t, axis=0), atol=1e-9)
    assert check_conventions(log).passed


def test_mapped_csv_errors(tmp_path):
    src = analytic_log(duration=2.0)
    csv, mapping = _write(tmp_path, src)
    with pytest.raises(LogError, match="needs a column mapping"):
        read_log(csv)
    df = pd.read_csv(csv)
    df.loc[8, "m2"] = np.nan  # row 8 carries a rotor packet with one motor missing
    df.to_csv(csv, index=False)
    with pytest.raises(LogError, match=r"rotors\.speed\[8\]: row has only some"):
        read_log(csv, mapping=mapping)
    csv, mapping = _write(tmp_path, src)
    mapping.write_text(MAPPING.replace('unit = "rpm"', 'unit = "furlongs"'))
    with pytest.raises(LogError, match="unknown unit 'furlongs'"):
        read_log(csv, mapping=mapping)
    mapping.write_text("[time\n")
    with pytest.raises(LogError, match="malformed TOML"):
        read_log(csv, mapping=mapping)


def test_neurobem_csv_layout(tmp_path):
    src = analytic_log(duration=3.0, rate=400.0)
    from scipy.spatial.transform import Rotation

    v_body = Rotation.from_quat(src.gt.q).inv().apply(src.gt.v)
    cols = np.hstack([src.imu.t[:, None], src.imu.gyr, src.gt.q, src.imu.acc, v_body, src.gt.p,
                      src.rotors.speed])
    pd.DataFrame(cols, columns=CSV_COLUMNS).to_csv(tmp_path / "seg.csv", index=False)
    log = read_log(tmp_path / "seg.csv")
    assert log.source == "neurobem"
    np.testing.assert_allclose(log.gt.v, src.gt.v, atol=1e-9)


@pytest.mark.parametrize("change, match", [
    (lambda m: m.replace("[gt]\n", "[gt]\nv_frame = 1\n").replace('p = ["px", "py", "pz"]\n', ""),
     r"\[gt\]: missing key 'p'"),
    (lambda m: m.replace("[time]\ncolumn", "[clock]\ncolumn"), r"unknown section"),
    (lambda m: m.replace('speed = ["m1", "m2", "m3", "m4"]', 'speed = "m1"'),
     r"\[rotors\]: speed must be a list"),
    (lambda m: m.replace("scale = 1e-9", 'scale = "nano"'), r"\[time\]: scale must be a number"),
    (lambda m: m.replace("mass = 0.8", 'mass = "heavy"'), r"\[platform\]: mass must be a number"),
    (lambda m: m.replace('[imu]\nacc = ["ax", "ay", "az"]\n', "[imu]\n"),
     r"\[imu\]: missing key 'acc'"),
    (lambda m: "time = 3\n[imu]" + m.split("[imu]")[1], r"\[time\]: must be a table"),
])
def test_mapping_problems_are_one_line_naming_section_and_key(tmp_path, change, match):
    src = analytic_log(duration=2.0)
    csv, mapping = _write(tmp_path, src)
    mapping.write_text(change(MAPPING))
    with pytest.raises(LogError, match=match) as e:
        read_log(csv, mapping=mapping)
    assert "\n" not in str(e.value)


def test_non_numeric_cells_are_one_line_errors(tmp_path):
    src = analytic_log(duration=2.0)
    csv, mapping = _write(tmp_path, src)
    df = pd.read_csv(csv)
    df["ax"] = df["ax"].astype(object)
    df.loc[5, "ax"] = "oops"
    df.to_csv(csv, index=False)
    with pytest.raises(LogError, match=r"non-numeric value in imu\.acc"):
        read_log(csv, mapping=mapping)
    csv, mapping = _write(tmp_path, src)
    df = pd.read_csv(csv)
    df["stamp_ns"] = df["stamp_ns"].astype(object)
    df.loc[3, "stamp_ns"] = "noon"
    df.to_csv(csv, index=False)
    with pytest.raises(LogError, match="non-numeric time"):
        read_log(csv, mapping=mapping)


@pytest.mark.parametrize(("unit", "factor", "said"), [
    ("m/s^2", 1.0, "in g (set acc_unit"),  # the file holds g, the mapping says m/s²
    ("g", 1000.0, "in mg, cm/s² or raw counts"),  # the file holds mg, the mapping says g
    ("g", 1e-3, "not an accelerometer"),
])
def test_an_accelerometer_in_the_wrong_unit_is_one_line(tmp_path, unit, factor, said):
    csv, mapping = _write(tmp_path, analytic_log(duration=5.0))
    df = pd.read_csv(csv)
    for a in "xyz":
        df[f"a{a}"] *= factor
    df.to_csv(csv, index=False)
    mapping.write_text(MAPPING.replace('acc_unit = "g"', f'acc_unit = "{unit}"'))
    with pytest.raises(LogError) as e:
        read_log(csv, mapping=mapping)
    msg = str(e.value)
    assert msg.startswith(f"{csv}: imu.acc: the median |specific force| is") and said in msg
    assert "\n" not in msg


def test_run_and_predict_take_the_mapping(tmp_path, capsys):
    from aeroio.cli import main

    csv, mapping = _write(tmp_path, analytic_log(duration=8.0))
    assert main(["run", str(csv), "--mapping", str(mapping), "-o", str(tmp_path / "r")]) == 0
    assert (tmp_path / "r" / "log.tum").exists()
    assert main(["predict", str(csv), "--mapping", str(mapping), "-o", str(tmp_path / "p")]) == 0
    capsys.readouterr()
    assert main(["run", str(csv), "-o", str(tmp_path / "r2")]) == 2  # no mapping: said
    err = capsys.readouterr().err
    assert "needs a column mapping" in err and "aeroio convert LOG --mapping" in err
