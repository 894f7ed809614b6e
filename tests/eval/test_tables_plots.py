import json

import numpy as np
import pytest

from aeroio.eval import plots
from aeroio.eval.metrics import Metrics
from aeroio.eval.tables import markdown, ranks, to_csv, with_average, write_tables
from tests.conftest import analytic_log


def _m(ave, rve, ate, rte):
    return Metrics(ate=ate, rte=rte, ave=ave, rve=rve, att_deg=float("nan"))


RESULTS = {
    "circle": {"A": _m(0.1, 0.2, 1.0, 0.5), "B": _m(0.2, 0.1, 2.0, 0.4),
               "C": _m(0.3, 0.3, 0.5, 0.6)},
    "eight": {"A": _m(0.4, 0.2, 1.0, 0.9), "B": _m(0.2, 0.3, 3.0, 0.3),
              "C": _m(0.3, 0.1, 2.0, 0.2)},
}


def test_average_row_and_ranks():
    rows = with_average(RESULTS)
    assert rows["Average"]["A"]["ave"] == pytest.approx(0.25)
    assert rows["Average"]["B"]["ate"] == pytest.approx(2.5)
    rk = ranks(rows["circle"])
    assert rk[("A", "ave")] == 1 and rk[("B", "ave")] == 2 and ("C", "ave") not in rk
    assert rk[("C", "ate")] == 1 and rk[("A", "ate")] == 2


def test_markdown_has_methods_as_rows_best_bold_second_underlined():
    md = markdown(RESULTS)
    lines = [line for line in md.splitlines() if line.startswith("| ")]
    assert lines[0] == "| Sequence | Method | AVE | RVE | ATE | RTE |"
    table = {}
    seq = None
    for line in lines[1:]:
        cells = [c.strip() for c in line.strip("|").split("|")]
        seq = cells[0] or seq
        table[(seq, cells[1])] = cells[2:]
    assert len(table) == 3 * 3 and max(len(line) for line in lines) < 100
    # circle: AVE A 0.1 best, B 0.2 second, C plain; ATE C best, A second, B plain
    assert table[("circle", "A")][0] == "**0.100**"
    assert table[("circle", "B")][0] == "<u>0.200</u>" and table[("circle", "C")][0] == "0.300"
    assert table[("circle", "C")][2] == "**0.500**" and table[("circle", "A")][2] == "<u>1.000</u>"
    assert table[("eight", "C")][3] == "**0.200**" and table[("eight", "B")][3] == "<u>0.300</u>"
    assert table[("eight", "A")][3] == "0.900" and ("**Average**", "A") in table


def test_csv_and_json(tmp_path):
    rows = to_csv(RESULTS).splitlines()
    assert rows[0].startswith("sequence,method,ave,rve,ate,rte")
    assert len(rows) == 1 + 3 * 3
    files = write_tables(RESULTS, tmp_path, {"aeroio": "x"})
    data = json.loads(files["json"].read_text())
    assert data["meta"]["aeroio"] == "x" and "Average" in data["results"]


def _check_png(path, min_std=0.02):
    import matplotlib.image as mpimg

    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    img = mpimg.imread(path)
    assert img.shape[0] > 300 and img.shape[1] > 500
    assert img[..., :3].std() > min_std  # real content, not a blank canvas


def test_plots_are_valid_pngs_with_content(tmp_path):
    log = analytic_log(duration=10.0)
    gt = log.gt
    rng = np.random.default_rng(0)
    t = gt.t[::5]
    p = gt.p[::5] + rng.normal(0, 0.1, (t.size, 3))
    v = gt.v[::5] + rng.normal(0, 0.1, (t.size, 3))
    sig = np.full((t.size, 3), 0.1)
    files = [plots.trajectories({"m": (t, p)}, gt, tmp_path / "a.png", "x"),
             plots.errors({"m": (t, p)}, gt, tmp_path / "b.png", "x"),
             plots.velocity(t, v, sig, gt, tmp_path / "c.png", "x", body=False),
             plots.calibration(t, v - gt.v[::5], sig, tmp_path / "d.png", "x")]
    for f in files:
        _check_png(f)


def test_terminal_table_has_methods_as_rows_and_fits_80_columns():
    from aeroio.eval.metrics import Metrics
    from aeroio.eval.tables import terminal

    nan = float("nan")
    res = {"seq-a": {"IMU preintegration": Metrics(15.6, 8.6, 1.96, 0.96, 3.0),
                     "AI-IO Net": Metrics(0.52, 0.3, 0.243, 0.2, nan),
                     "AI-IO EKF": Metrics(0.35, 0.31, 0.282, 0.25, 3.4)},
           "short": {"AI-IO Net": Metrics(0.1, nan, 0.2, nan, nan)}}
    text = terminal(res)
    lines = text.splitlines()
    assert max(len(x) for x in lines) <= 80
    ekf = next(x for x in lines if x.startswith("AI-IO EKF"))
    assert ekf.split() == ["AI-IO", "EKF", "0.282", "0.250", "0.350*", "0.310"]
    assert "Average" in text and "shorter than the 5 s" in text
