"""Rollout storage and generalised advantage estimation.

GAE (Schulman et al. 2016), per env, backwards over the horizon:

    delta_t = r_t + gamma V(s_{t+1}) (1 - term_t) - V(s_t)
    A_t     = delta_t + gamma lambda (1 - done_t) A_{t+1},     R_t = A_t + V(s_t)

`term_t`: the episode ended at t with no future (failure or success); `done_t = term_t or trunc_t`. A
time-out (`trunc_t`) bootstraps: its reward already holds `gamma V(final_obs)` (added by the
collector, as rsl_rl does), and the trace is cut there. `V(s_{t+1})` after the last step is the
value of the observation the next epoch starts from.
"""

from __future__ import annotations

import dataclasses

import torch
from torch import Tensor


def gae(
    rewards: Tensor, values: Tensor, terminated: Tensor, done: Tensor, last_value: Tensor, gamma: float, lam: float
) -> tuple[Tensor, Tensor]:
    """(advantages, returns), both (T, N), from rewards, values (T, N), bool masks (T, N) and the
    value after the last step (N,)."""
    steps = rewards.shape[0]
    adv = torch.zeros_like(rewards)
    running = torch.zeros_like(last_value)
    next_value = last_value
    for t in reversed(range(steps)):
        nonterminal = 1.0 - terminated[t].float()
        delta = rewards[t] + gamma * next_value * nonterminal - values[t]
        running = delta + gamma * lam * (1.0 - done[t].float()) * running
        adv[t] = running
        next_value = values[t]
    return adv, adv + values


@dataclasses.dataclass
class Rollout:
    """One epoch of experience, (T, N, ...)."""

    obs: Tensor
    actions: Tensor
    mu: Tensor  # the policy's action mean when the action was taken
    mask: Tensor  # (T, N, A) float: 1 on the action dimensions that drive an actuator
    expert: Tensor  # (T, N, A) the expert's action of the step
    log_probs: Tensor
    values: Tensor
    rewards: Tensor
    terminated: Tensor
    done: Tensor

    @classmethod
    def empty(cls, steps: int, n: int, obs_size: int, action_size: int) -> Rollout:
        z = lambda *s: torch.zeros((steps, n, *s))
        b = lambda: torch.zeros((steps, n), dtype=torch.bool)
        a = lambda: z(action_size)
        return cls(z(obs_size), a(), a(), a(), a(), z(), z(), z(), b(), b())

    def batch(self, advantages: Tensor, returns: Tensor, log_std: Tensor) -> dict[str, Tensor]:
        """The rollout as the flat (T * N, ...) batch `ppo_update` takes, with its advantages and
        returns (T, N) and the rollout policy's log-std (A,)."""
        flat = lambda x: x.flatten(0, 1)
        mu = flat(self.mu)
        return {
            "obs": flat(self.obs), "actions": flat(self.actions), "mu": mu, "mask": flat(self.mask),
            "expert": flat(self.expert), "log_probs": flat(self.log_probs), "values": flat(self.values),
            "advantages": flat(advantages), "returns": flat(returns),
            "log_std": log_std.detach().expand_as(mu).clone(),
        }  # fmt: skip
