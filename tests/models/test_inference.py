"""The offline predictor against the network run on each window by hand."""

import numpy as np
import pytest
import torch

from aeroio.models import build_model
from aeroio.models.config import PRESET_MODELS
from aeroio.models.inference import Predictor


@pytest.mark.parametrize("name", ["aiio", "aiio-offline"])
@pytest.mark.parametrize("batch", [None, 3])
def test_each_prediction_is_the_networks_online_output_for_its_own_window(sim_sequences, name,
                                                                          batch):
    """At every window end the predictor gives the network's output on the window that ends
    there: the last token's for a dense (offline-mode) network, whatever the batching."""
    cfg = PRESET_MODELS[name]
    torch.manual_seed(0)
    net = build_model(cfg, torch.full((4,), 2e6), torch.full((4,), 4e5)).eval()
    seq = sim_sequences[0]
    pred = Predictor(net, cfg).predict(seq, stride=37, batch=batch)
    L = cfg.window
    ends = np.arange(L - 1, len(seq), 37)
    np.testing.assert_allclose(pred.t, seq.t[ends])
    for i in (0, 5, ends.size - 1):
        e = ends[i]
        x = [torch.from_numpy(np.ascontiguousarray(a[e - L + 1:e + 1], dtype=np.float32))[None]
             for a in (seq.acc, seq.gyr, seq.rotor, seq.q)]
        with torch.no_grad():
            m, s = net(*x)
        if cfg.dense:
            m, s = m[:, -1], s[:, -1]
        np.testing.assert_allclose(pred.mean[i], m[0].numpy(), rtol=1e-4, atol=1e-5)
        np.testing.assert_allclose(pred.sigma[i], np.exp(s[0].numpy()), rtol=1e-4)


@pytest.mark.parametrize("name, want", [("aiio", "onnx"), ("aiio-collective", "onnx"),
                                        ("aiio-drag", "torch"), ("aiio-offline", "torch"),
                                        ("airio", "torch"), ("imo", "torch")])
def test_onnxruntime_runs_the_ai_io_transformers_offline_and_torch_the_rest(sim_sequences, name,
                                                                          want):
    from aeroio.errors import AeroioError
    from aeroio.models.precision import Runtime

    cfg = PRESET_MODELS[name]
    torch.manual_seed(1)
    net = build_model(cfg, torch.full((4,), 2e6), torch.full((4,), 4e5)).eval()
    auto, plain = Predictor(net, cfg), Predictor(net, cfg, runtime=Runtime.torch)
    assert auto.runtime == want and plain.runtime == "torch"
    seq = sim_sequences[0]
    a, b = auto.predict(seq, stride=10), plain.predict(seq, stride=10)
    np.testing.assert_allclose(a.mean, b.mean, atol=1e-5, rtol=1e-5)
    np.testing.assert_allclose(a.sigma, b.sigma, rtol=1e-5)
    if want == "torch":
        with pytest.raises(AeroioError, match="onnxruntime runs AI-IO transformers"):
            Predictor(net, cfg, runtime=Runtime.onnx)
