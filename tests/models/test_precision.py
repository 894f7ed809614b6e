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


def test_bf16_keeps_the_convolutions_and_heads_in_float32(seq, monkeypatch):
    """The products of the transformer run in bf16, the per-modality convolutions and the
    heads in float32 (in bf16 the convolutions bias the velocity by a few mm/s, which the
    filter integrates: docs/results.md)."""
    import torch

    monkeypatch.setattr(inference, "bf16_supported", lambda device="cpu": True)
    p = Predictor.from_checkpoint(str(shipped_checkpoint()), precision=Precision.bf16)
    seen: dict[str, set] = {"conv": set(), "linear": set()}

    def hook(kind):
        return lambda mod, inp, out: seen[kind].add(out.dtype)

    for mod in p.net.modules():
        if isinstance(mod, torch.nn.Conv1d):
            mod.register_forward_hook(hook("conv"))
        elif isinstance(mod, torch.nn.Linear):
            mod.register_forward_hook(hook("linear"))
    p.predict(seq, stride=50)
    assert seen["conv"] == {torch.float32}
    assert seen["linear"] == {torch.float32, torch.bfloat16}  # heads float32, the rest bf16


def test_without_bf16_units_bf16_runs_as_fp32_and_says_so(seq, monkeypatch):
    monkeypatch.setattr(inference, "bf16_supported", lambda device="cpu": False)
    ck = str(shipped_checkpoint())
    p = Predictor.from_checkpoint(ck, precision=Precision.bf16)
    assert p.precision == Precision.fp32
    np.testing.assert_array_equal(p.predict(seq).mean, Predictor.from_checkpoint(ck)
                                  .predict(seq).mean)
