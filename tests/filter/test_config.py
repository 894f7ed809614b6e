"""The filter configuration's derived values against independent computations."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.stats import chi2

from aeroio.filter.config import FilterConfig
from aeroio.filter.kinds import DIM, Kind
from aeroio.filter.settings import filter_config
from aeroio.models.shipped import available, shipped_checkpoint


def _shipped_gate_probs() -> list[float]:
    return sorted({filter_config(shipped_checkpoint(name)).gate_prob for name in available()})


@pytest.mark.parametrize("p", [0.5, 0.9, 0.99, 0.999, 0.99999, *_shipped_gate_probs()])
def test_gates_are_the_chi2_quantiles_of_each_kinds_dimension(p):
    cfg = FilterConfig(gate_prob=p)
    want = np.array([chi2.ppf(p, m) for m in DIM])
    np.testing.assert_allclose(cfg.gates, want, rtol=1e-12)
    assert cfg.gate == pytest.approx(chi2.ppf(p, 3), rel=1e-12)  # the body velocity's
    assert cfg.gates[Kind.HEIGHT] == pytest.approx(chi2.ppf(p, 1), rel=1e-12)


def test_no_gate_is_zero_for_every_kind():
    assert not np.any(FilterConfig(gate_prob=0).gates)
