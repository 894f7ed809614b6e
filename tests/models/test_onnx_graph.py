"""The compact ONNX graph against the torch network it is written from."""

import numpy as np
import onnxruntime as ort
import pytest
import torch

from aeroio.models import build_model
from aeroio.models import onnx_graph as graph
from aeroio.models.config import ModelConfig
from aeroio.models.ensemble import Ensemble

CONFIGS = {
    "default": ModelConfig(),
    "collective": ModelConfig(rotor_input="collective"),
    "no rotors": ModelConfig(rotor_input="none"),
    "one layer": ModelConfig(n_layers=1),
    "three layers, 4 heads, window 50, kernel 3": ModelConfig(n_layers=3, n_heads=4, window=50,
                                                              kernel=3, ff=64),
    "6 motors": ModelConfig(n_motors=6, branch_channels=8),
}


def _net(cfg: ModelConfig, seed: int):
    """A randomly initialised network with rotor statistics of real magnitude (ω² ~ 1e6)."""
    torch.manual_seed(seed)
    n = 1 if cfg.rotor_input == "collective" else cfg.n_motors
    mean = 1.5e6 + 1e5 * torch.rand(n)
    std = 3e5 + 1e5 * torch.rand(n)
    return build_model(cfg, mean, std).eval()


def _windows(cfg: ModelConfig, batch: int, seed: int = 0) -> list[np.ndarray]:
    rng = np.random.default_rng(seed)
    L = cfg.window
    q = rng.normal(size=(batch, L, 4))
    q /= np.linalg.norm(q, axis=-1, keepdims=True)
    x = [rng.normal(size=(batch, L, 3)) * 3, rng.normal(size=(batch, L, 3)),
         1200 + 400 * rng.random((batch, L, cfg.n_motors)), q]
    return [a.astype(np.float32) for a in x]


def _run(model, x: list[np.ndarray]) -> list[np.ndarray]:
    s = ort.InferenceSession(model.SerializeToString(), providers=["CPUExecutionProvider"])
    return s.run(None, dict(zip(("acc", "gyr", "rotor", "q"), x, strict=True)))


@pytest.mark.parametrize("name", list(CONFIGS))
@pytest.mark.parametrize("batch", [1, 5])
def test_compact_graph_equals_the_network(name, batch):
    cfg = CONFIGS[name]
    net = _net(cfg, seed=batch)
    x = _windows(cfg, batch)
    with torch.inference_mode():
        m1, s1 = (t.numpy() for t in net(*(torch.from_numpy(a) for a in x)))
    m2, s2 = _run(graph.build(net, cfg.n_motors), x)
    assert m2.shape == s2.shape == (batch, 3)
    assert np.abs(m1).max() > 0.05  # a network whose outputs carry something to compare
    np.testing.assert_allclose(m2, m1, atol=1e-5, rtol=1e-5)
    np.testing.assert_allclose(s2, s1, atol=1e-5, rtol=1e-5)


def test_compact_graph_of_an_ensemble_combines_as_the_ensemble():
    cfg = ModelConfig(window=50)
    ens = Ensemble([_net(cfg, seed=s) for s in (1, 2, 3)]).eval()
    x = _windows(cfg, 4)
    with torch.inference_mode():
        m1, s1 = (t.numpy() for t in ens(*(torch.from_numpy(a) for a in x)))
    m2, s2 = _run(graph.build(ens, cfg.n_motors), x)
    np.testing.assert_allclose(m2, m1, atol=1e-5, rtol=1e-5)
    np.testing.assert_allclose(s2, s1, atol=1e-4)  # log of a difference of squares


def test_compact_graph_has_no_per_head_layout_nodes():
    model = graph.build(_net(ModelConfig(), 0), 4)
    ops = [n.op_type for n in model.graph.node]
    assert ops.count("Transpose") == 2 and ops.count("Conv") == 1  # around one Conv
    assert ops.count("Attention") == 2 and "Reshape" not in ops and "Softmax" not in ops
    assert len(ops) < 50  # torch's exporter writes about 100 for this network
    assert [i.name for i in model.graph.input] == ["acc", "gyr", "rotor", "q"]


@pytest.mark.parametrize("cfg", [ModelConfig(physics="drag-residual"), ModelConfig(dense=True),
                                 ModelConfig(backbone="tcn"), ModelConfig(embedding="linear"),
                                 ModelConfig(kind="airio", backbone="gru", rotor_input="none")])
def test_other_networks_are_not_written_compactly(cfg):
    assert not graph.supported(cfg)
    with pytest.raises(ValueError, match="AI-IO transformers"):
        graph.build(build_model(cfg).eval(), cfg.n_motors)
