"""Result tables: what is written reads back to the same float64, the awkward values included."""

import numpy as np
import pytest

from aeroio.tables import write_csv, write_tum


def test_every_value_reads_back_to_the_same_float(tmp_path):
    rng = np.random.default_rng(0)
    cols = rng.normal(size=(500, 6)) * np.logspace(-12, 6, 6)
    cols[:, 0] = 1_700_000_000.0 + np.cumsum(rng.uniform(1e-4, 1e-2, 500))  # epoch stamps
    cols[:5, 3] = [np.nan, np.inf, -np.inf, -0.0, 5e-324]
    path = write_csv(tmp_path / "a.csv", cols, "t,a,b,c,d,e")
    lines = path.read_text().splitlines()
    assert lines[0] == "t,a,b,c,d,e" and len(lines) == 501
    back = np.loadtxt(path, delimiter=",", skiprows=1)
    np.testing.assert_array_equal(back, cols)  # NaN where NaN
    assert np.signbit(back[3, 3])
    assert write_csv(tmp_path / "e.csv", np.zeros((0, 3)), "t,x,y").read_text() == "t,x,y\n"
    with pytest.raises(ValueError, match="not"):
        write_csv(tmp_path / "v.csv", np.zeros(3), "t")


def test_tum_rows_are_t_x_y_z_qx_qy_qz_qw(tmp_path):
    t = np.array([0.0, 0.005, 1e9 + 0.1])
    p = np.arange(9.0).reshape(3, 3) / 7
    q = np.tile([0.0, 0.0, np.sin(0.3), np.cos(0.3)], (3, 1))
    path = write_tum(tmp_path / "a.tum", t, p, q)
    assert path.read_text().splitlines()[0] == "# t x y z qx qy qz qw"
    assert len(path.read_text().splitlines()[1].split(" ")) == 8
    np.testing.assert_array_equal(np.loadtxt(path), np.column_stack([t, p, q]))
