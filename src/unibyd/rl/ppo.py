"""Dynamic PPO: the clipped surrogate with the paper's value, entropy and bound terms (paper,
"Loss Synergy and Counterbalancing"; PPO table of the appendix). Minimised per minibatch:

    L = -L_clip + c_vf L_vf - c_entropy H(pi(.|o)) + c_bound L_bound
    L_clip  = mean min(rho A, clip(rho, 1 - eps, 1 + eps) A),    rho = pi(a|o) / pi_old(a|o)
    L_vf    = mean (V(o) - R)^2  (optionally clipped around the old values, as rl_games does)
    L_bound = mean_t sum_j max(0, mu_j - mu_bound)^2 + max(0, -mu_j - mu_bound)^2

`c_entropy` comes from the curriculum each epoch. `mu_bound` is not in the paper: 1.1, rl_games's
soft bound (ManipTrans). Advantages are normalised per minibatch (a documented setting).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

import torch
from torch import Tensor, nn

from unibyd.rl.networks import ActorCritic


@dataclasses.dataclass(frozen=True)
class PPOConfig:
    """The paper's PPO settings (appendix table) and the documented additions."""

    lr: float = 5e-4
    minibatch: int = 1024
    horizon: int = 32
    epochs: int = 5
    """Optimisation passes over each rollout."""
    gamma: float = 0.99
    lam: float = 0.95
    clip: float = 0.2
    c_vf: float = 4.0
    c_bound: float = 0.1
    mu_bound: float = 1.1
    """Soft bound on the action mean (not in the paper; rl_games's value)."""
    max_grad_norm: float = 1.0
    normalise_advantages: bool = True
    clip_value: bool = True
    """Clip the value update around the old values (rl_games; off: plain MSE)."""


def bound_loss(mu: Tensor, mu_bound: float) -> Tensor:
    """`mean_t sum_j max(0, mu_j - b)^2 + max(0, -mu_j - b)^2` of action means (N, A)."""
    return ((mu - mu_bound).clamp(min=0) ** 2 + (-mu - mu_bound).clamp(min=0) ** 2).sum(-1).mean()


def clipped_surrogate(log_prob: Tensor, old_log_prob: Tensor, adv: Tensor, clip: float) -> Tensor:
    """`mean min(rho A, clip(rho, 1-eps, 1+eps) A)` (to be maximised)."""
    ratio = torch.exp(log_prob - old_log_prob)
    return torch.min(ratio * adv, ratio.clamp(1 - clip, 1 + clip) * adv).mean()


def value_loss(value: Tensor, old_value: Tensor, returns: Tensor, clip: float | None) -> Tensor:
    """`mean (V - R)^2`, or with `clip` the larger of it and the clipped-update error."""
    if clip is None:
        return ((value - returns) ** 2).mean()
    clipped = old_value + (value - old_value).clamp(-clip, clip)
    return torch.max((value - returns) ** 2, (clipped - returns) ** 2).mean()


def ppo_update(
    model: ActorCritic,
    optimiser: torch.optim.Optimizer,
    batch: dict[str, Tensor],
    cfg: PPOConfig,
    entropy_coef: float,
    generator: torch.Generator,
    reduce_grads: Callable[[nn.Module], None] | None = None,
) -> dict[str, float]:
    """`cfg.epochs` passes of minibatch updates over `batch` (flat (B, ...) tensors: obs, actions,
    log_probs, values, advantages, returns); returns mean losses and statistics. `reduce_grads`
    (data-parallel training) averages the gradients across processes before each step."""
    n = batch["obs"].shape[0]
    mb = min(cfg.minibatch, n)
    stats: dict[str, list[float]] = {k: [] for k in ("surrogate", "value", "entropy", "bound", "kl", "clip_frac")}
    for _ in range(cfg.epochs):
        order = torch.randperm(n, generator=generator)
        for start in range(0, n - mb + 1, mb):
            idx = order[start : start + mb]
            adv = batch["advantages"][idx]
            if cfg.normalise_advantages:
                adv = (adv - adv.mean()) / (adv.std() + 1e-8)
            dist, mu = model.distribution(batch["obs"][idx])
            log_prob = dist.log_prob(batch["actions"][idx]).sum(-1)
            surrogate = clipped_surrogate(log_prob, batch["log_probs"][idx], adv, cfg.clip)
            v = model.value(batch["obs"][idx])
            vf = value_loss(v, batch["values"][idx], batch["returns"][idx], cfg.clip if cfg.clip_value else None)
            entropy = dist.entropy().sum(-1).mean()
            bound = bound_loss(mu, cfg.mu_bound)
            loss = -surrogate + cfg.c_vf * vf - entropy_coef * entropy + cfg.c_bound * bound
            optimiser.zero_grad(set_to_none=True)
            loss.backward()
            if reduce_grads is not None:
                reduce_grads(model)
            nn.utils.clip_grad_norm_(model.parameters(), cfg.max_grad_norm)
            optimiser.step()
            with torch.no_grad():
                log_ratio = log_prob - batch["log_probs"][idx]
                stats["kl"].append(float(((log_ratio.exp() - 1) - log_ratio).mean()))
                stats["clip_frac"].append(float(((log_ratio.exp() - 1).abs() > cfg.clip).float().mean()))
            for k, x in (("surrogate", surrogate), ("value", vf), ("entropy", entropy), ("bound", bound)):
                stats[k].append(x.detach().item())
    return {k: sum(v) / len(v) for k, v in stats.items() if v}
