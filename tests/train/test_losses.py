"""The losses of the paper's Sec. III-B against torch.distributions (an independent form)."""

import math

import pytest
import torch

from aeroio.train.losses import gaussian_nll, huber


@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
@pytest.mark.parametrize("noisy_target", [False, True])
def test_gaussian_nll_is_twice_the_negative_log_likelihood_less_its_constant(dtype,
                                                                            noisy_target):
    """L_C = eᵀΣ⁻¹e + ln det Σ = −2 ln N(target; pred, Σ) − 3 ln 2π per window, Σ = diag(σ²) or
    diag(σ² + σ_ref²) with a noisy target; mean over the batch."""
    g = torch.Generator().manual_seed(0)
    pred, target = (torch.randn(64, 3, generator=g, dtype=dtype) for _ in range(2))
    logsig = 0.5 * torch.randn(64, 3, generator=g, dtype=dtype)
    var_ref = torch.rand(64, 3, generator=g, dtype=dtype) if noisy_target else None
    var = torch.exp(2 * logsig) + (0 if var_ref is None else var_ref)
    logp = torch.distributions.Normal(pred, var.sqrt()).log_prob(target).sum(dim=-1)
    want = (-2 * logp - 3 * math.log(2 * math.pi)).mean()
    torch.testing.assert_close(gaussian_nll(pred, logsig, target, var_ref), want)


def test_gaussian_nll_is_least_where_sigma_is_the_error():
    """For one error e per axis, the loss over log σ is stationary at σ = |e| (no target noise),
    and larger on either side."""
    e = torch.tensor([[0.3, -1.2, 2.0]], dtype=torch.float64)
    at = e.abs().log().requires_grad_(True)
    loss = gaussian_nll(e, at, torch.zeros_like(e))
    (grad,) = torch.autograd.grad(loss, at)
    torch.testing.assert_close(grad, torch.zeros_like(grad), atol=1e-12, rtol=0)
    for step in (-0.1, 0.1):
        assert gaussian_nll(e, at.detach() + step, torch.zeros_like(e)) > loss


def test_huber_is_half_the_square_inside_delta_and_linear_outside():
    e = torch.tensor([0.2, -0.4, 1.5, -3.0])
    d = 0.5
    want = torch.where(e.abs() <= d, 0.5 * e**2, d * (e.abs() - 0.5 * d)).mean()
    torch.testing.assert_close(huber(e, torch.zeros_like(e), d), want)
