"""The shadow engine gives the policy a learning signal while beta > 0.

PPO moves the policy's mean `mu` along the score-function gradient `E[A (a_stored - mu)] / sigma^2`.
Here every env starts at the same frame, samples `a = mu + sigma eps`, steps once, and `A` is the
reward minus its batch mean (a one-step bandit: the exact advantage at `beta = 1`, where the next
state does not depend on the policy). The estimate is compared with the direction from `mu` to the
expert's action.
"""

from __future__ import annotations

import dataclasses
import itertools

import pytest
import torch

from unibyd.mdp.curriculum import Curriculum
from unibyd.mdp.env import EnvConfig, TaskVecEnv
from unibyd.mdp.shadow import ShadowConfig, support_share
from unibyd.mdp.task import Task

N, SIGMA = 128, 0.3


def _gradient(
    task: Task, beta: float, stored: str, mu: torch.Tensor, seed: int = 0
) -> tuple[torch.Tensor, torch.Tensor]:
    """(score-function gradient estimate, expert action - mu) on the real action dimensions."""
    env = TaskVecEnv([task], N, EnvConfig(shadow=ShadowConfig(stored_action=stored)))  # type: ignore[arg-type]
    env.schedule = dataclasses.replace(Curriculum().schedule(), beta=beta)
    env.reset_at(torch.full((N,), task.num_frames // 2))
    mask = env.action_mask[0]
    expert = env.expert_action()[0]
    eps = torch.randn(N, env.action_size, generator=torch.Generator().manual_seed(seed))
    out = env.step((mu + SIGMA * eps).clamp(-1, 1))
    adv = out.reward - out.reward.mean()
    grad = (adv[:, None] * (out.stored_action - mu)).mean(0) / SIGMA**2
    env.close()
    return grad[mask], (expert - mu)[mask]


def _cos(a: torch.Tensor, b: torch.Tensor) -> float:
    return float(a @ b / (a.norm() * b.norm() + 1e-12))


def _away_from_expert(task: Task) -> torch.Tensor:
    """A policy mean 0.5 away from the expert's action on every real dimension (signs alternating)."""
    env = TaskVecEnv([task], 1, nthread=1)
    env.reset_at(torch.tensor([task.num_frames // 2]))
    expert, mask = env.expert_action()[0], env.action_mask[0]
    signs = torch.where(expert > 0, -1.0, 1.0)
    return torch.where(mask, (expert + 0.5 * signs).clamp(-1, 1), torch.zeros_like(expert))


@pytest.mark.parametrize(("beta", "stored"), [(1.0, "policy"), (0.5, "policy"), (0.5, "executed")])
def test_the_gradient_points_to_the_expert_action_while_blending(lift_gripper: Task, beta: float, stored: str) -> None:
    grad, to_expert = _gradient(lift_gripper, beta, stored, _away_from_expert(lift_gripper))
    assert _cos(grad, to_expert) > 0.5


def test_at_beta_one_the_executed_action_carries_no_signal(lift_gripper: Task) -> None:
    # the paper's algorithm: the stored action is the expert's whatever the policy sampled
    grad, to_expert = _gradient(lift_gripper, 1.0, "executed", _away_from_expert(lift_gripper))
    assert grad.abs().max() < 1e-4 * to_expert.abs().max() / SIGMA**2


def test_the_policy_improves_during_the_blending_phase(lift_gripper: Task) -> None:
    """Six normalised gradient steps of 0.15 at beta = 0.7, executed actions stored (the paper's algorithm)."""
    mu = _away_from_expert(lift_gripper)
    errors = []
    for it in range(6):
        grad, to_expert = _gradient(lift_gripper, 0.7, "executed", mu, seed=it)
        errors.append(float(to_expert.abs().mean()))
        real = torch.zeros_like(mu, dtype=torch.bool)
        real[: len(grad)] = True  # a one-hand task: its real dimensions lead the right-hand slot
        mu = mu.clone()
        mu[real] = (mu[real] + 0.15 * grad / grad.norm()).clamp(-1, 1)
    assert errors[-1] < 0.75 * errors[0] and all(b < a for a, b in itertools.pairwise(errors)), errors


def test_support_share_by_hand() -> None:
    linear, exponential = (
        ShadowConfig(support_decay="linear"),
        ShadowConfig(support_decay="exponential", support_floor=1e-3),
    )
    assert [support_share(b, linear) for b in (1.0, 0.5, 0.0)] == [1.0, 0.5, 0.0]
    assert support_share(1.0, exponential) == 1.0
    assert support_share(0.5, exponential) == pytest.approx(1e-3**0.5)
    assert support_share(1e-9, exponential) == pytest.approx(1e-3, rel=1e-6)
    assert support_share(0.0, exponential) == 0.0  # off at the end of the hand-over


def test_support_only_executes_the_policys_action(lift_gripper: Task) -> None:
    """`blend=False` (DexMachina's virtual object controller): at beta = 1 the policy's own action is
    executed and stored, there is no action-imitation term, and the object is still supported."""
    frames = torch.full((2,), lift_gripper.num_frames // 2)
    outs = {}
    for blend in (True, False):
        env = TaskVecEnv([lift_gripper], 2, EnvConfig(shadow=ShadowConfig(blend=blend)), nthread=1)
        env.schedule = dataclasses.replace(Curriculum().schedule(), beta=1.0)
        env.reset_at(frames)
        outs[blend] = (env.step(torch.zeros(2, env.action_size)), env.groups[0].supporting)
        env.close()
    (mixed, sup_mixed), (alone, sup_alone) = outs[True], outs[False]
    assert torch.equal(alone.stored_action, torch.zeros_like(alone.stored_action))
    assert "action" in mixed.terms and "action" not in alone.terms
    assert sup_mixed and sup_alone  # the support acts either way
    assert not torch.allclose(mixed.obs, alone.obs)  # the expert moved the hand only when blending
