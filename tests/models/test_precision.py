"""bf16 inference: close to fp32, float32 outputs, and fp32 where the CPU has no bf16 units."""

import numpy as np
import pytest

from aeroio.data.sequence import from_log
from aeroio.models import inference
from aeroio.models.inference import Predictor
from aeroio.models.precision import Precision
from aeroio.models.shipped import shipped_checkpoint
from aeroio.sim.simulate import SimConfig, simulate


@pytest.fixture(scope="module")
def seq():
    return from_log(simulate(SimConfig(duration=6.0, seed=8))[0])


def test_bf16_is_close_to_fp32_and_its_outputs_are_float32(seq, monkeypatch):
    # the numbers, not the speed: a CPU without bf16 units runs the same bf16 arithmetic
    # emulated, so the check runs everywhere
    monkeypatch.setattr(inference, "bf16_supported", lambda device="cpu": True)
    ck = str(shipped_checkpoint())
    a = Predictor.from_checkpoint(ck).predict(seq, stride=5)
    b = Predictor.from_checkpoint(ck, precision=Precision.bf16).predict(seq, stride=5)
    assert 0 < np.abs(a.mean - b.mean).max() < 0.05  # it ran in bf16, and close
    assert np.abs(np.log(a.sigma / b.sigma)).max() < 0.05
    # the heads ran in float32: a bf16 number has its 16 low float32 bits zero
    low = b.mean.astype(np.float32).view(np.uint32) & 0xFFFF
    assert np.count_nonzero(low) > 0.9 * low.size


def test_without_bf16_units_bf16_runs_as_fp32_and_says_so(seq, monkeypatch):
    monkeypatch.setattr(inference, "bf16_supported", lambda device="cpu": False)
    ck = str(shipped_checkpoint())
    p = Predictor.from_checkpoint(ck, precision=Precision.bf16)
    assert p.precision == Precision.fp32
    np.testing.assert_array_equal(p.predict(seq).mean, Predictor.from_checkpoint(ck)
                                  .predict(seq).mean)
