"""PPO pieces against hand-computed values: GAE with terminations and time-outs, the clipped
surrogate, the clipped value loss, the bound loss, the early-stopping slopes."""

from __future__ import annotations

import math

import pytest
import torch
from torch.distributions import Normal

from unibyd.rl.early_stop import EarlyStopConfig, should_stop, slope
from unibyd.rl.ppo import behaviour_cloning_loss, bound_loss, clipped_surrogate, value_loss
from unibyd.rl.storage import gae


def test_gae_by_hand() -> None:
    # one env, three steps; the episode terminates at t = 1, a new one starts at t = 2
    r = torch.tensor([[1.0], [2.0], [3.0]])
    v = torch.tensor([[0.5], [1.0], [2.0]])
    term = torch.tensor([[False], [True], [False]])
    last = torch.tensor([4.0])
    g, lam = 0.9, 0.8
    adv, ret = gae(r, v, term, term, last, g, lam)
    d2 = 3 + g * 4 - 2  # bootstraps from the value after the horizon
    d1 = 2 - 1.0  # terminal: no future
    d0 = 1 + g * 1.0 - 0.5
    assert adv[:, 0].tolist() == pytest.approx([d0 + g * lam * d1, d1, d2])
    assert ret[:, 0].tolist() == pytest.approx([d0 + g * lam * d1 + 0.5, d1 + 1.0, d2 + 2.0])


def test_gae_cuts_the_trace_at_a_time_out_but_keeps_the_bootstrapped_reward() -> None:
    r = torch.tensor([[1.0], [5.0]])  # step 0 timed out; its reward holds gamma V(final_obs) already
    v = torch.tensor([[0.0], [0.0]])
    term = torch.tensor([[False], [False]])
    done = torch.tensor([[True], [False]])
    adv, _ = gae(r, v, term, done, torch.tensor([0.0]), 0.99, 0.95)
    assert adv[0, 0] == pytest.approx(1.0 + 0.99 * 0.0)  # next value is the new episode's V = 0; no trace
    assert adv[1, 0] == pytest.approx(5.0)


def test_clipped_surrogate_by_hand() -> None:
    old = torch.zeros(3)
    new = torch.log(torch.tensor([1.5, 0.5, 1.1]))
    adv = torch.tensor([1.0, -1.0, 2.0])
    # min(1.5, 1.2) = 1.2; min(-0.5, -0.8) = -0.8; min(2.2, 2.2) = 2.2
    assert float(clipped_surrogate(new, old, adv, 0.2)) == pytest.approx((1.2 - 0.8 + 2.2) / 3)


def test_a_huge_ratio_keeps_the_gradient_finite() -> None:
    log_prob = torch.tensor([500.0, 0.0], requires_grad=True)
    loss = clipped_surrogate(log_prob, torch.zeros(2), torch.tensor([1.0, 1.0]), 0.2)
    loss.backward()
    assert log_prob.grad is not None
    assert torch.isfinite(loss) and torch.isfinite(log_prob.grad).all()


def test_value_loss_clipped_and_plain() -> None:
    v, old, ret = torch.tensor([1.0]), torch.tensor([0.0]), torch.tensor([2.0])
    assert float(value_loss(v, old, ret, None)) == 1.0
    assert float(value_loss(v, old, ret, 0.2)) == pytest.approx(max(1.0, (0.2 - 2.0) ** 2))


def test_gaussian_kl_by_hand() -> None:
    from unibyd.rl.ppo import gaussian_kl

    mu0, mu1 = torch.zeros(1, 2), torch.tensor([[1.0, 0.0]])
    ls0, ls1 = torch.zeros(1, 2), torch.tensor([[0.0, math.log(2.0)]])
    # dim 0: (1 + 1) / 2 - 0.5 = 0.5; dim 1: log 2 + 1 / 8 - 0.5
    assert float(gaussian_kl(mu0, ls0, mu1, ls1)) == pytest.approx(0.5 + math.log(2) + 0.125 - 0.5)


def test_bound_loss_only_beyond_the_bound() -> None:
    mu = torch.tensor([[0.5, 1.3, -1.6], [1.0, 0.0, -1.1]])
    assert float(bound_loss(mu, 1.1)) == pytest.approx(((0.2**2 + 0.5**2) + 0.0) / 2)


def test_slope_and_early_stop() -> None:
    assert slope([1.0, 3.0, 5.0]) == pytest.approx(2.0)
    flat = [1.0] * 200
    assert should_stop(flat, 200)
    assert not should_stop(flat, 149)  # not before delta_early
    rising = [0.001 * e for e in range(200)]
    assert not should_stop(rising, 200)  # 1e-3 per epoch > 1e-4
    late_rise = [1.0] * 190 + [1.0 + 0.01 * k for k in range(10)]
    assert not should_stop(late_rise, 200)  # the 8-epoch window still rises
    assert not should_stop(flat, 200, EarlyStopConfig(enabled=False))
    falling = [1.0 - 0.001 * e for e in range(200)]  # the reward falls while the curriculum anneals
    assert not should_stop(falling, 200)
    assert should_stop(falling, 200, EarlyStopConfig(two_sided=False))  # the paper read literally
    assert math.isclose(slope([2.0]), 0.0)


def test_behaviour_cloning_losses_by_hand() -> None:
    mu = torch.tensor([[0.0, 1.0], [0.5, 0.0]])
    std = torch.tensor([0.1, 0.5])
    expert = torch.tensor([[0.1, 0.0], [0.3, 9.0]])
    mask = torch.tensor([[1.0, 1.0], [1.0, 0.0]])  # the second row's second dimension is padding
    dist = Normal(mu, std.expand_as(mu))
    half_log_2pi = 0.5 * math.log(2 * math.pi)
    nll = [
        (0.1**2 / (2 * 0.01) + math.log(0.1) + half_log_2pi) + (1.0 / (2 * 0.25) + math.log(0.5) + half_log_2pi),
        0.2**2 / (2 * 0.01) + math.log(0.1) + half_log_2pi,
    ]
    assert float(behaviour_cloning_loss(dist, expert, mask, "nll")) == pytest.approx(sum(nll) / 2, rel=1e-6)
    assert float(behaviour_cloning_loss(dist, expert, mask, "mse")) == pytest.approx((0.01 + 1.0 + 0.04) / 2, rel=1e-6)
