from dataclasses import replace

import numpy as np
import pytest
import torch

from aeroio.models import build_model
from aeroio.models.baselines import quat_to_matrix
from aeroio.models.config import PRESET_MODELS, ModelConfig


def _inputs(B, L):
    g = torch.Generator().manual_seed(0)
    q = torch.nn.functional.normalize(torch.randn(B, L, 4, generator=g), dim=-1)
    return (torch.randn(B, L, 3, generator=g), torch.randn(B, L, 3, generator=g),
            1000 + 500 * torch.rand(B, L, 4, generator=g), q)


def test_reference_parameter_count():
    net = build_model(ModelConfig())
    assert sum(p.numel() for p in net.parameters() if p.requires_grad) == 70_102


@pytest.mark.parametrize("name", list(PRESET_MODELS))
def test_shapes(name):
    cfg = PRESET_MODELS[name]
    net = build_model(cfg)
    v, s = net(*_inputs(5, cfg.window))
    if cfg.dense:
        assert v.shape == (5, cfg.window - net.offset, 3) == s.shape
    else:
        assert v.shape == (5, 3) == s.shape
    assert torch.all(s >= cfg.logsig_min)


@pytest.mark.parametrize("mode", ["train", "eval"])
def test_forward_changes_no_buffer(mode):
    net = build_model(ModelConfig(), torch.full((4,), 2e6), torch.full((4,), 3e5))
    getattr(net, mode)()
    before = {k: v.clone() for k, v in net.state_dict().items()}
    with torch.no_grad():
        for _ in range(3):
            net(*_inputs(4, 100))
    after = net.state_dict()
    assert all(torch.equal(before[k], after[k]) for k in before)
    assert torch.equal(net.rotor_norm.mean, torch.full((4,), 2e6))


def test_eval_is_deterministic_and_train_uses_dropout():
    net = build_model(ModelConfig())
    x = _inputs(8, 100)
    net.eval()
    with torch.no_grad():
        assert torch.equal(net(*x)[0], net(*x)[0])
    net.train()
    with torch.no_grad():
        assert not torch.equal(net(*x)[0], net(*x)[0])


def test_rotor_input_matters_only_when_used():
    acc, gyr, rot, q = _inputs(3, 100)
    with torch.no_grad():
        for name, used in (("aiio", True), ("aiio-norotor", False)):
            net = build_model(PRESET_MODELS[name], torch.full((4,), 1.6e6),
                              torch.full((4,), 5e5)).eval()
            changed = not torch.allclose(net(acc, gyr, rot, q)[0], net(acc, gyr, rot * 1.3, q)[0])
            assert changed == used


def test_quat_to_matrix_matches_scipy():
    from scipy.spatial.transform import Rotation

    r = Rotation.random(10, random_state=3)
    got = quat_to_matrix(torch.tensor(r.as_quat(), dtype=torch.float64))
    torch.testing.assert_close(got, torch.tensor(r.as_matrix()), atol=1e-12, rtol=0)


def test_last_token_shortcut_equals_full_computation():
    """Online models compute only the last token in the final layer: same numbers as running
    the whole stack and taking the last token."""
    net = build_model(ModelConfig()).eval()
    acc, gyr, rot, q = _inputs(6, 100)
    with torch.no_grad():
        v_fast, s_fast = net(acc, gyr, rot, q)
        tokens = net.pe(net.embed([acc, gyr, net.rotor_norm(rot)]))
        full = net.backbone(tokens, last_only=False)[:, -1]
    torch.testing.assert_close(v_fast, net.head_v(full), atol=1e-5, rtol=1e-5)
    torch.testing.assert_close(s_fast, net.head_sigma(full).clamp_min(-4.6), atol=1e-5, rtol=1e-5)


@pytest.mark.parametrize("field,value", [("window", 100_000), ("branch_channels", 10**6),
                                         ("members", 1000), ("ff", 10**7)])
def test_model_sizes_are_bounded_before_anything_is_allocated(field, value):
    from aeroio.errors import AeroioError
    from aeroio.models.config import LIMITS, ModelConfig

    want = rf"model {field} must be an integer in 1\.\.{LIMITS[field]}"
    with pytest.raises(AeroioError, match=want):
        ModelConfig(**{field: value})


@pytest.mark.parametrize("value,want", [(-0.01, "rotor_delay must be a number of seconds"),
                                        (float("nan"), "rotor_delay must be a number"),
                                        (0.6, r"in 0\.\.0\.5"), ("48ms", "got '48ms'"),
                                        (True, "rotor_delay must be")])
def test_a_rotor_delay_outside_0_to_half_a_second_is_refused(value, want):
    from aeroio.errors import AeroioError
    from aeroio.models.config import ModelConfig

    with pytest.raises(AeroioError, match=want):
        ModelConfig(rotor_delay=value)
    assert ModelConfig(rotor_delay=0.048).rotor_delay == 0.048


def test_a_rotor_delay_needs_a_model_with_rotor_input():
    from aeroio.errors import AeroioError
    from aeroio.models.config import PRESET_MODELS

    with pytest.raises(AeroioError, match="rotor_delay needs a model with rotor input"):
        replace(PRESET_MODELS["aiio-norotor"], rotor_delay=0.05)


@pytest.mark.parametrize("collective", [False, True])
def test_rotor_normalisation_uses_the_frozen_statistics_not_the_windows(collective):
    """(ω² − frozen mean) / frozen std, computed in numpy: a window whose own mean differs from
    the training mean (constant here, and one per motor) keeps that offset."""
    from aeroio.models.aiio import RotorNorm

    mean, std = np.array([1.0e6, 1.2e6, 1.4e6, 1.6e6]), np.array([2.0e5, 3.0e5, 4.0e5, 5.0e5])
    norm = RotorNorm(4, collective, torch.tensor(mean), torch.tensor(std))
    w = np.tile([900.0, 1000.0, 1100.0, 1300.0], (2, 50, 1))  # (B, L, n) rad/s
    w[1] *= 1.1
    got = norm(torch.tensor(w, dtype=torch.float32)).numpy()
    w2 = w**2
    want = ((w2.mean(axis=-1, keepdims=True) - mean.mean()) / std.mean() if collective
            else (w2 - mean) / std)
    np.testing.assert_allclose(got, want, rtol=1e-5, atol=1e-5)
    assert np.abs(got).max() > 0.1  # a per-window re-centring would give zeros here
