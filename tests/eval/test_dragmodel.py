import re

import numpy as np
import pytest

from aeroio.data.sequence import Sequence
from aeroio.eval.dragmodel import LinearDragModel


def _seq(seed, c=(1.2e-7, 1.4e-7), b=(0.1, -0.2)):
    rng = np.random.default_rng(seed)
    n = 3000
    t = np.arange(n) / 100.0
    v = np.stack([np.sin(0.3 * t + seed), np.cos(0.2 * t), 0 * t], axis=1) * 2
    w = 1500 + 100 * np.sin(0.5 * t)[:, None] * np.ones((1, 4)) + rng.normal(0, 1, (n, 4))
    w2 = np.mean(w**2, axis=1)
    acc = np.zeros((n, 3))
    acc[:, 0] = -c[0] * w2 * v[:, 0] + b[0]
    acc[:, 1] = -c[1] * w2 * v[:, 1] + b[1]
    acc[:, 2] = 9.81
    q = np.tile([0, 0, 0, 1.0], (n, 1))
    return Sequence("s", 100.0, t, acc, np.zeros((n, 3)), w, q, v, v, np.zeros((n, 3)), True,
                    False, True)


def test_fit_recovers_coefficients_and_inverts_exactly():
    m = LinearDragModel.fit([_seq(0), _seq(1)], cutoff=5.0)
    np.testing.assert_allclose(m.c, [1.2e-7, 1.4e-7], rtol=2e-3)
    np.testing.assert_allclose(m.b, [0.1, -0.2], atol=2e-3)
    assert m.rmse([_seq(2)]) < 0.02


def test_rmse_counts_both_horizontal_axes():
    m = LinearDragModel(np.array([1.2e-7, 1.4e-7]), np.array([0.1, -0.2]), 5.0)
    s = _seq(3)
    base = m.rmse([s])
    shifted = LinearDragModel(m.c, m.b + [0.0, 1e-7 * 1500**2 * 0.5], 5.0)
    assert shifted.rmse([s]) > base + 0.3
    assert base == pytest.approx(0.0, abs=0.02)


class _Oracle:
    """A 'network' that returns the true body velocity plus a known offset."""

    window, rate = 100, 100.0

    def __init__(self, offset):
        self.offset = np.asarray(offset, float)

    def predict(self, seq):
        from aeroio.data.windows import WindowConfig, WindowSet
        from aeroio.models.inference import Predictions

        ends = WindowSet([seq], WindowConfig()).ends
        m = seq.v_b[ends] + self.offset
        return Predictions(seq.t[ends], m, np.ones_like(m), "v_b", 0.99)


def test_network_velocity_rmse_against_a_known_offset():
    from aeroio.eval.dragmodel import network_horizontal_rmse
    from aeroio.models.inference import velocity_rmse

    seqs = [_seq(0), _seq(1).slice(0, 50)]  # the second is shorter than a window: skipped
    assert velocity_rmse(_Oracle([0.3, 0.4, 1.2]), seqs) == pytest.approx(1.3)
    assert network_horizontal_rmse(_Oracle([0.3, 0.4, 1.2]), seqs) == pytest.approx(0.5)


def test_drag_baseline_cli(tmp_path, sim_files, checkpoints, capsys):
    from aeroio.cli import main

    cfg = tmp_path / "c.toml"
    cfg.write_text(f'[[data.sources]]\npath = "{sim_files}/*.h5"\n')
    assert main(["drag-baseline", str(cfg), "-m", str(checkpoints["aiio"])]) == 0
    out = capsys.readouterr().out
    assert "linear drag model a = −c·mean(ω²)·v + b" in out and "on the same windows" in out
    assert "s/rad²" in out and "m/s²" in out  # coefficients with units, 4 digits, not 17
    assert not re.search(r"\d\.\d{6,}", out)
