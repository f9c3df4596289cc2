"""ManipTrans's second-stage policy: a frozen hand-only imitator plus a learned residual."""

from __future__ import annotations

import dataclasses

import torch

from unibyd.mdp.observations import ObsConfig, ObsLayout
from unibyd.rl.networks import ActorCritic, NetworkConfig, ResidualActorCritic
from unibyd.rl.ppo import PPOConfig, ppo_update

LAYOUT = ObsLayout.of(ObsConfig())
NET = NetworkConfig(actor=(32,), critic=(32,))


def _models() -> tuple[ActorCritic, ResidualActorCritic]:
    torch.manual_seed(0)
    base = ActorCritic(LAYOUT.size, 56, LAYOUT.norm_mask, NET)
    last = base.actor[-1]
    assert isinstance(last, torch.nn.Linear)
    with torch.no_grad():
        last.weight.mul_(100.0)  # a base whose output is not ~0, so the sums below say something
    base.normaliser.update(torch.randn(256, LAYOUT.size) * 0.5)
    return base, ResidualActorCritic(base, LAYOUT.hand_columns(), LAYOUT.size, 56, LAYOUT.norm_mask, NET)


def test_the_mean_is_the_base_on_hand_columns_plus_the_residual() -> None:
    base, model = _models()
    obs = torch.randn(8, LAYOUT.size)
    hand = LAYOUT.hand_columns()
    assert 0 < int(hand.sum()) < LAYOUT.size and not bool(hand[LAYOUT.parts["object"]].any())
    masked = torch.where(hand, obs, torch.zeros_like(obs))
    with torch.no_grad():
        want = base.mean(masked) + model.actor(model.normaliser(obs))
        assert torch.allclose(model.mean(obs), want)
        # the base never sees the object: changing only object columns moves only the residual
        other = obs.clone()
        other[:, ~hand] += 5.0
        assert torch.allclose(base.mean(torch.where(hand, other, torch.zeros_like(other))), base.mean(masked))
        # the residual starts small: the policy is the imitator at first
        residual = (model.mean(obs) - base.mean(masked)).abs().max()
        assert residual < 0.1 * base.mean(masked).abs().max()


def test_updates_move_the_residual_only() -> None:
    base, model = _models()
    frozen = {k: v.clone() for k, v in base.state_dict().items()}
    b = 64
    g = torch.Generator().manual_seed(1)
    mu = model.mean(torch.zeros(1, LAYOUT.size)).detach().expand(b, -1)
    batch = {"obs": torch.randn(b, LAYOUT.size, generator=g), "actions": mu + 0.1 * torch.randn(b, 56, generator=g),
             "mu": mu, "log_std": torch.full((b, 56), -1.0), "log_probs": torch.zeros(b), "values": torch.zeros(b),
             "advantages": torch.randn(b, generator=g), "returns": torch.randn(b, generator=g)}  # fmt: skip
    opt = torch.optim.Adam(model.parameters(), lr=1e-3)
    last = model.actor[-1]
    assert isinstance(last, torch.nn.Linear)
    before = last.weight.detach().clone()
    ppo_update(model, opt, batch, dataclasses.replace(PPOConfig(), minibatch=32, epochs=2), 0.0, g)
    assert all(torch.equal(frozen[k], v) for k, v in base.state_dict().items())
    assert not torch.equal(before, last.weight.detach())
