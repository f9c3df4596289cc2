"""Log-probabilities of the executed (clipped) action: formula, normalisation, the saturated
gradient that vanishes, and an unbiased policy gradient."""

from __future__ import annotations

import math

import torch
from torch.distributions import Normal

from unibyd.rl.networks import ActorCritic, NetworkConfig, clipped_log_prob


def _phi(z: float) -> float:
    return 0.5 * (1 + math.erf(z / math.sqrt(2)))


def test_formula_at_and_beyond_the_bounds() -> None:
    """Beyond +1: log Phi((mu - 1) / sigma); beyond -1: log Phi((-1 - mu) / sigma); inside: the density."""
    dist = Normal(torch.tensor([0.5, 0.5, 0.5]), torch.tensor([0.2, 0.2, 0.2]))
    lp = clipped_log_prob(dist, torch.tensor([1.3, -1.2, 0.1]))
    assert math.isclose(float(lp[0]), math.log(_phi(-2.5)), rel_tol=1e-5)
    assert math.isclose(float(lp[1]), math.log(_phi(-7.5)), rel_tol=1e-4)
    inside = -0.5 * (0.4 / 0.2) ** 2 - math.log(0.2 * math.sqrt(2 * math.pi))
    assert math.isclose(float(lp[2]), inside, rel_tol=1e-6)


def test_the_clipped_distribution_sums_to_one() -> None:
    """Density over (-1, 1) plus the two point masses = 1."""
    mu, sigma = torch.tensor(0.7, dtype=torch.float64), torch.tensor(0.4, dtype=torch.float64)
    dist = Normal(mu, sigma)
    x = torch.linspace(-1 + 1e-12, 1 - 1e-12, 200001, dtype=torch.float64)
    inside = torch.trapezoid(clipped_log_prob(dist, x).exp(), x)
    masses = clipped_log_prob(dist, torch.tensor([1.0, -1.0], dtype=torch.float64)).exp().sum()
    assert math.isclose(float(inside + masses), 1.0, abs_tol=1e-6)


def test_a_saturated_mean_gets_no_gradient() -> None:
    """mu = 5, sigma = 0.05: every sample is clipped to +1, so the executed action does not depend on
    mu and its log-probability's gradient vanishes; the plain density's is (a - mu) / sigma^2 ~ 1e2."""
    mu = torch.tensor([5.0], requires_grad=True)
    dist = Normal(mu, torch.tensor([0.05]))
    a = dist.sample((64,)).detach()
    (g_clip,) = torch.autograd.grad(clipped_log_prob(dist, a).sum(), mu)
    (g_plain,) = torch.autograd.grad(dist.log_prob(a).sum(), mu)
    assert abs(float(g_clip)) < 1e-6 < 1.0 < abs(float(g_plain))


def test_the_policy_gradient_is_unbiased() -> None:
    """E[R(clip a) d/dmu log p] equals d/dmu E[R(clip a)] for R(x) = x, the latter by a central
    difference of E[clip a] computed by quadrature."""
    torch.manual_seed(0)
    mu0, sigma = 0.8, 0.5

    def expected(m: float) -> float:
        x = torch.linspace(m - 8 * sigma, m + 8 * sigma, 400001, dtype=torch.float64)
        pdf = torch.exp(-0.5 * ((x - m) / sigma) ** 2) / (sigma * math.sqrt(2 * math.pi))
        return float(torch.trapezoid(x.clamp(-1, 1) * pdf, x))

    truth = (expected(mu0 + 1e-4) - expected(mu0 - 1e-4)) / 2e-4
    mu = torch.tensor(mu0, dtype=torch.float64, requires_grad=True)
    dist = Normal(mu, torch.tensor(sigma, dtype=torch.float64))
    a = dist.sample((400000,))
    reward = a.clamp(-1, 1)
    (g,) = torch.autograd.grad((reward * clipped_log_prob(dist, a)).mean(), mu)
    assert math.isclose(float(g), truth, rel_tol=0.02)


def test_the_model_uses_it_by_default_and_the_density_on_request() -> None:
    obs = torch.zeros(4, 3)
    mask = torch.ones(3, dtype=torch.bool)
    a = torch.tensor([[1.5, 0.0], [-2.0, 0.5], [0.2, 1.0], [0.0, -1.0]])
    for clipped in (True, False):
        model = ActorCritic(3, 2, mask, NetworkConfig(actor=(8,), critic=(8,), clipped_log_prob=clipped))
        dist, _ = model.distribution(obs)
        want = clipped_log_prob(dist, a) if clipped else dist.log_prob(a)
        torch.testing.assert_close(model.log_prob(dist, a), want)
