"""The rotor-drag prior and deep ensembles, checked against closed forms."""

from dataclasses import replace

import numpy as np
import pytest
import torch

from aeroio.data.sequence import Sequence
from aeroio.errors import AeroioError
from aeroio.models import build_model
from aeroio.models.checkpoint import load_checkpoint
from aeroio.models.config import PRESET_MODELS, ModelConfig
from aeroio.models.ensemble import Ensemble
from aeroio.models.physics import DragPrior, fit_drag
from aeroio.train.ensemble import combine

C, B = np.array([2.0e-7, 1.5e-7]), np.array([0.05, -0.03])


def _drag_sequence(seed: int, n: int = 3000) -> Sequence:
    """Body velocity and rotor speeds varying slowly; horizontal specific force from the exact
    linear drag model ã = −c ω_m² v + b (the prior's own model, noise-free)."""
    rng = np.random.default_rng(seed)
    t = np.arange(n) / 100.0
    v = np.stack([3 * np.sin(0.3 * t + rng.uniform(0, 6)), 2 * np.cos(0.2 * t), 0 * t], axis=1)
    rotor = 1500 + 200 * np.sin(0.1 * t + rng.uniform(0, 6))[:, None] * np.ones((1, 4))
    w2 = np.mean(rotor**2, axis=1)
    acc = np.zeros((n, 3))
    acc[:, :2] = -C * w2[:, None] * v[:, :2] + B
    acc[:, 2] = 9.81
    q = np.tile([0, 0, 0, 1.0], (n, 1))
    return Sequence("drag", 100.0, t, acc, np.zeros((n, 3)), rotor, q, v, v, np.zeros((n, 3)),
                    True, False, True)


def test_drag_fit_recovers_the_model_and_inverts_it():
    seqs = [_drag_sequence(0), _drag_sequence(1)]
    c, b = fit_drag(seqs, k=10)
    # the causal 10-sample mean of a slowly varying product is nearly the product
    np.testing.assert_allclose(c, C, rtol=2e-3)
    np.testing.assert_allclose(b, B, atol=2e-3)
    prior = DragPrior(10, c, b)
    s = seqs[0]
    acc = torch.tensor(s.acc[None, 200:300], dtype=torch.float32)
    rot = torch.tensor(s.rotor[None, 200:300], dtype=torch.float32)
    v = prior(acc, rot)[0].numpy()
    np.testing.assert_allclose(v, s.v_b[299, :2], atol=0.02)


def test_drag_fit_refuses_flights_without_drag():
    s = _drag_sequence(0)
    still = replace(s, acc=np.tile([0.0, 0.0, 9.81], (len(s), 1)) + 0 * s.acc)
    with pytest.raises(AeroioError, match="not positive"):
        fit_drag([replace(still, v_b=s.v_b)], 10)


def test_drag_residual_model_adds_the_prior_to_x_and_y_only():
    cfg = PRESET_MODELS["aiio-drag"]
    net = build_model(cfg, drag=(C, B)).eval()
    plain = build_model(replace(cfg, physics="none")).eval()
    plain.load_state_dict({k: w for k, w in net.state_dict().items()
                           if not k.startswith("drag.")})
    g = torch.Generator().manual_seed(0)
    acc, gyr = torch.randn(3, 100, 3, generator=g), torch.randn(3, 100, 3, generator=g)
    rot = 1400 + 100 * torch.rand(3, 100, 4, generator=g)
    with torch.no_grad():
        m, s = net(acc, gyr, rot)
        m0, s0 = plain(acc, gyr, rot)
    w2 = (rot[:, -10:] ** 2).mean(dim=(1, 2))
    expect = -(acc[:, -10:, :2].mean(dim=1) - torch.tensor(B, dtype=torch.float32)) / (
        torch.tensor(C, dtype=torch.float32) * w2[:, None])
    torch.testing.assert_close(m[:, :2] - m0[:, :2], expect, rtol=1e-4, atol=1e-4)
    torch.testing.assert_close(m[:, 2], m0[:, 2])
    torch.testing.assert_close(s, s0)


@pytest.mark.parametrize("bad", [dict(kind="airio", physics="drag-residual"),
                                 dict(rotor_input="none", physics="drag-residual"),
                                 dict(dense=True, physics="drag-residual"),
                                 dict(physics="magic"), dict(members=0), dict(drag_samples=0)])
def test_model_config_rejects_nonsense(bad):
    with pytest.raises(AeroioError):
        ModelConfig(**bad)


class _Const(torch.nn.Module):
    def __init__(self, mu, logsig):
        super().__init__()
        self.cfg = ModelConfig()
        self.mu, self.logsig = torch.tensor(mu), torch.tensor(logsig)

    @property
    def offset(self):
        return 4

    def forward(self, acc, gyr, rotor, q=None):
        n = acc.shape[0]
        return self.mu.expand(n, 3), self.logsig.expand(n, 3)


def test_ensemble_moments_are_the_mixture_moments():
    mus = np.array([[1.0, 0.0, -1.0], [2.0, 0.5, -1.0], [0.0, 1.0, -4.0]])
    sig = np.array([[0.1, 0.2, 0.3], [0.2, 0.2, 0.1], [0.5, 0.1, 0.3]])
    ens = Ensemble([_Const(m.tolist(), np.log(s).tolist()) for m, s in zip(mus, sig, strict=True)])
    m, logsig = ens(torch.zeros(2, 100, 3), None, None)
    # mixture of equal-weight Gaussians: E[x] and Var[x] = E[σ²] + Var over members of μ
    np.testing.assert_allclose(m[0].numpy(), mus.mean(0), rtol=1e-6)
    var = (sig**2).mean(0) + mus.var(0)
    np.testing.assert_allclose(np.exp(2 * logsig[0].numpy()), var, rtol=1e-5)
    assert ens.offset == 4


def test_combined_checkpoint_predicts_the_mixture_of_its_members(tmp_path, checkpoints):
    a = checkpoints["aiio"]
    # a second member: the same run's weights perturbed, saved as another checkpoint
    ck = load_checkpoint(a)
    state = {k: (w + 0.01 * torch.randn_like(w) if w.is_floating_point() and "rotor" not in k
                 else w) for k, w in ck.data["model_state"].items()}
    from aeroio.models.checkpoint import save_checkpoint

    b = save_checkpoint(tmp_path / "b.pt", {**ck.data, "model_state": state})
    path = combine([a, b], tmp_path / "ens.pt")
    ens = load_checkpoint(path)
    assert ens.model_config.members == 2
    net = ens.model()
    m1, m2 = load_checkpoint(a).model(), load_checkpoint(b).model()
    g = torch.Generator().manual_seed(1)
    x = (torch.randn(4, 100, 3, generator=g), torch.randn(4, 100, 3, generator=g),
         1000 + 500 * torch.rand(4, 100, 4, generator=g))
    with torch.no_grad():
        (ma, sa), (mb, sb), (me, se) = m1(*x), m2(*x), net(*x)
    torch.testing.assert_close(me, 0.5 * (ma + mb))
    var = 0.5 * (torch.exp(2 * sa) + torch.exp(2 * sb)) + 0.25 * (ma - mb) ** 2
    torch.testing.assert_close(torch.exp(2 * se), var, rtol=1e-4, atol=1e-7)
    with pytest.raises(AeroioError, match="at least two"):
        combine([a], tmp_path / "one.pt")
    with pytest.raises(AeroioError, match="members must match"):
        combine([a, checkpoints["airio"]], tmp_path / "mixed.pt")
