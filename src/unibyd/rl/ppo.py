"""Dynamic PPO: the clipped surrogate with the paper's value, entropy and bound terms (paper,
"Loss Synergy and Counterbalancing"; PPO table of the appendix). Minimised per minibatch:

    L = -L_clip + c_vf L_vf - c_entropy H(pi(.|o)) + c_bound L_bound
    L_clip  = mean min(rho A, clip(rho, 1 - eps, 1 + eps) A),    rho = pi(a|o) / pi_old(a|o)
    L_vf    = mean (V(o) - R)^2  (optionally clipped around the old values, as rl_games does)
    L_bound = mean_t sum_j max(0, mu_j - mu_bound)^2 + max(0, -mu_j - mu_bound)^2

`c_entropy` comes from the curriculum each epoch. Log-probabilities, entropy and KL count only the
action dimensions that drive an actuator (`mask`): the padding of the unified action space would
otherwise move the ratio and the KL without changing anything in the simulation. `mu_bound` is not
in the paper: 1.1, rl_games's soft bound (ManipTrans). Documented additions: advantages normalised
per minibatch, values normalised by running return statistics (`L_vf` in those units), the
KL-adaptive learning rate, the behaviour-cloning term `c_bc beta L_bc` while the shadow engine acts
(`PPOConfig.c_bc`), and a minibatch whose loss or gradient is not finite is skipped and counted
(`nonfinite`) instead of poisoning the model.
"""

from __future__ import annotations

import dataclasses
from typing import Literal

import torch
from torch import Tensor, nn
from torch.distributions import Normal

from unibyd.rl.distributed import Local
from unibyd.rl.networks import ActorCritic


@dataclasses.dataclass(frozen=True)
class PPOConfig:
    """The paper's PPO settings (appendix table) and the documented additions."""

    lr: float = 5e-4
    """Adam learning rate (the paper: 5e-4; with `kl_target` the starting rate)."""
    minibatch: int = 1024
    """Samples per gradient step (the paper: 1024)."""
    horizon: int = 32
    """Steps per env in each rollout (the paper: 32)."""
    epochs: int = 5
    """Optimisation passes over each rollout."""
    gamma: float = 0.99
    """Discount factor (the paper: 0.99)."""
    lam: float = 0.95
    """GAE lambda (the paper: 0.95)."""
    clip: float = 0.2
    """PPO's ratio clip epsilon (the paper: 0.2)."""
    c_vf: float = 4.0
    """Weight of the value loss (the paper: 4)."""
    c_bound: float = 0.1
    """Weight of the bound loss on the action mean (the paper's LSC: 0.1; 0 in rungs without LSC)."""
    mu_bound: float = 1.1
    """Soft bound on the action mean (not in the paper; rl_games's value)."""
    max_grad_norm: float = 1.0
    """Gradient-norm clip (the paper: 1.0)."""
    normalise_advantages: bool = True
    """Standardise the advantages per minibatch (rl_games; the paper says nothing)."""
    clip_value: bool = True
    """Clip the value update around the old values (rl_games; off: plain MSE)."""
    c_bc: float = 1.0
    """Weight of the behaviour-cloning auxiliary, `c_bc beta L_bc`, while the shadow engine acts (not in
    the paper; 0 switches it off). It is what lets the policy take over as `beta` fades: the expert's
    action at every visited state is known (`Rollout.expert`), and with the executed action a
    `beta`-mixture of policy and expert this is DAgger's mixing scheme (Ross et al. 2011) and
    DAPG's decaying demonstration term (Rajeswaran et al. 2018). Measured (synthetic gripper lift,
    64 envs, 10 gradient steps per epoch): without it the policy's mean never learned the expert's
    action (mean |mu - a^E| 0.055 against |a^E| 0.056 after 20 epochs), and no run took over."""
    bc_loss: Literal["nll", "mse"] = "nll"
    """`nll`: `-log pi(a^E | o)` over the real action dimensions (its pull on the mean scales with
    1 / sigma^2 and it also narrows sigma towards the imitation error); `mse`: `|mu - a^E|^2`, whose
    gradient with actions near 0.05 is drowned by the surrogate's (measured: no learning)."""
    kl_target: float | None = 0.016
    """Adaptive learning rate (rl_games's legacy schedule; ManipTrans uses 0.008): after each
    minibatch, lr / 1.5 when the KL to the rollout's policy exceeds 2x this, x 1.5 when below half of
    it; None: the paper's fixed `lr`. Measured (synthetic gripper lift, 64 envs, sigma 0.03-0.1):
    at the fixed lr 5e-4 the KL per epoch reached 0.05-0.4 with the shadow engine and 0.3-40 after it,
    and the policy fell apart at `beta` = 0; with 0.016 the rate settles near 2e-5."""
    lr_min: float = 1e-6
    """Lowest rate the KL-adaptive schedule may set."""
    lr_max: float = 1e-2
    """Highest rate the KL-adaptive schedule may set."""


def gaussian_kl(mu0: Tensor, log_std0: Tensor, mu1: Tensor, log_std1: Tensor, mask: Tensor | None = None) -> Tensor:
    """Mean over the batch of `KL(N(mu0, s0) || N(mu1, s1))` summed over the (`mask`ed) action
    dimensions (N, A):
    the policy's change itself, not its value at the stored actions (which, for executed actions in
    the tail of the policy, swings with tiny changes of the mean)."""
    var0, var1 = torch.exp(2 * log_std0), torch.exp(2 * log_std1)
    kl = log_std1 - log_std0 + (var0 + (mu0 - mu1) ** 2) / (2 * var1) - 0.5
    return (kl if mask is None else kl * mask).sum(-1).mean()


def bound_loss(mu: Tensor, mu_bound: float) -> Tensor:
    """`mean_t sum_j max(0, mu_j - b)^2 + max(0, -mu_j - b)^2` of action means (N, A)."""
    return ((mu - mu_bound).clamp(min=0) ** 2 + (-mu - mu_bound).clamp(min=0) ** 2).sum(-1).mean()


def behaviour_cloning_loss(dist: Normal, expert: Tensor, mask: Tensor, kind: Literal["nll", "mse"]) -> Tensor:
    """Mean over the batch of `-sum_j log pi(a^E_j | o)` (`nll`) or `sum_j (mu_j - a^E_j)^2` (`mse`),
    over the `mask`ed action dimensions; `expert`, `mask` (N, A)."""
    if kind == "nll":
        return -(dist.log_prob(expert) * mask).sum(-1).mean()
    return (((dist.mean - expert) ** 2) * mask).sum(-1).mean()


def clipped_surrogate(log_prob: Tensor, old_log_prob: Tensor, adv: Tensor, clip: float) -> Tensor:
    """`mean min(rho A, clip(rho, 1-eps, 1+eps) A)` (to be maximised). The log-ratio is capped at 20
    before `exp`: measured with a narrow policy (sigma 0.135), ratios overflowed to inf and the unused
    branch of `min` turned the gradient into NaN in up to 38 of 40 minibatches of an epoch."""
    ratio = torch.exp((log_prob - old_log_prob).clamp(max=20.0))  # exp overflow -> NaN gradients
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
    comm: Local | None = None,
    bc_coef: float = 0.0,
    shards: int = 1,
) -> dict[str, float]:
    """`cfg.epochs` passes of minibatch updates over `batch` (flat (B, ...) tensors: obs, actions,
    log_probs, values, advantages, returns); returns mean losses and statistics. `batch` also holds
    the rollout policy's `mu` and `log_std` (B, A) for the KL of the adaptive learning rate, and
    optionally `mask` (B, A), the real action dimensions.

    Data-parallel training (`comm`, `rl.distributed`): gradients, each minibatch's advantage
    statistics and the KL are averaged across processes, and a minibatch with a non-finite loss on
    any of them is skipped on all. `shards`: the batch is that many equal contiguous parts permuted
    alike, each minibatch the union of the parts' minibatches (`cfg.minibatch / shards` each) — one
    process reproducing a data-parallel update on the concatenated batch."""
    comm = comm or Local()
    n = batch["obs"].shape[0]
    if n % shards:
        raise ValueError(f"a batch of {n} does not split into {shards} equal shards")
    part = n // shards
    mb = max(1, min(cfg.minibatch, n) // shards)
    keys = ("surrogate", "value", "entropy", "bound", "kl", "clip_frac", "nonfinite", "bc")
    stats: dict[str, list[float]] = {k: [] for k in keys}
    for _ in range(cfg.epochs):
        order = torch.randperm(part, generator=generator)
        for start in range(0, part - mb + 1, mb):
            idx = torch.cat([order[start : start + mb] + k * part for k in range(shards)])
            adv = batch["advantages"][idx]
            if cfg.normalise_advantages and comm.world == 1:
                adv = (adv - adv.mean()) / (adv.std() + 1e-8)
            elif cfg.normalise_advantages:  # the whole minibatch's statistics, from every rank's sums
                a = adv.double()
                s = comm.sum(torch.stack([a.sum(), (a * a).sum(), torch.tensor(float(len(a)), dtype=torch.float64)]))
                mean, var = s[0] / s[2], (s[1] - s[0] ** 2 / s[2]) / (s[2] - 1)  # the unbiased variance, like std()
                adv = ((a - mean) / (var.clamp(min=0).sqrt() + 1e-8)).to(adv.dtype)
            dist, mu = model.distribution(batch["obs"][idx])
            mask = batch["mask"][idx] if "mask" in batch else torch.ones_like(mu)
            log_prob = (model.log_prob(dist, batch["actions"][idx]) * mask).sum(-1)
            surrogate = clipped_surrogate(log_prob, batch["log_probs"][idx], adv, cfg.clip)
            v = model.normalised_value(batch["obs"][idx])
            old_v = model.normalise_value(batch["values"][idx])
            target = model.normalise_value(batch["returns"][idx])
            vf = value_loss(v, old_v, target, cfg.clip if cfg.clip_value else None)
            entropy = (dist.entropy() * mask).sum(-1).mean()
            bound = bound_loss(mu, cfg.mu_bound)
            loss = -surrogate + cfg.c_vf * vf - entropy_coef * entropy + cfg.c_bound * bound
            if bc_coef > 0:
                bc = behaviour_cloning_loss(dist, batch["expert"][idx], mask, cfg.bc_loss)
                loss = loss + bc_coef * bc
                stats["bc"].append(bc.detach().item())
            optimiser.zero_grad(set_to_none=True)
            if comm.any(not bool(torch.isfinite(loss))):
                stats["nonfinite"].append(1.0)
                continue
            loss.backward()
            comm.grads(model)
            norm = nn.utils.clip_grad_norm_(model.parameters(), cfg.max_grad_norm)
            if not torch.isfinite(norm):  # a finite loss can still overflow its gradient
                optimiser.zero_grad(set_to_none=True)
                stats["nonfinite"].append(1.0)
                continue
            optimiser.step()
            with torch.no_grad():
                log_ratio = log_prob - batch["log_probs"][idx]
                kl = gaussian_kl(batch["mu"][idx], batch["log_std"][idx], mu, model.log_std.expand_as(mu), mask)
                kl = comm.mean(kl)
                stats["kl"].append(float(kl))
                stats["clip_frac"].append(float(((log_ratio.exp() - 1).abs() > cfg.clip).float().mean()))
                if cfg.kl_target is not None:
                    scale = 1 / 1.5 if kl > 2 * cfg.kl_target else 1.5 if kl < cfg.kl_target / 2 else 1.0
                    for group in optimiser.param_groups:
                        group["lr"] = min(cfg.lr_max, max(cfg.lr_min, group["lr"] * scale))
            for k, x in (("surrogate", surrogate), ("value", vf), ("entropy", entropy), ("bound", bound)):
                stats[k].append(x.detach().item())
    out = {k: sum(v) / len(v) for k, v in stats.items() if v and k != "nonfinite"}
    return out | {"nonfinite": float(len(stats["nonfinite"])), "lr": float(optimiser.param_groups[0]["lr"])}
