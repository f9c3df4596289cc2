"""The paper's rewards (appendix "Computation of the Imitation Reward", "Goal Reward", "Dynamic
Reward Annealing"): `R = w_imi R_imitation + w_goal R_goal`, with

    R_imitation = sum_k w_k exp(-lambda_k E_k) - p,     R_goal = S_bonus if C_suc else 0.

Every `E_k` is one small function of the env tensors and the expert at the same frame; weights and
sensitivities are `RewardConfig` fields (the appendix's values). Decisions where the paper is silent
or ambiguous (and what ManipTrans does, `../shared/NOTES-peers.md`):

- **Joint positions** are named in the main text but have no weight in the appendix. ManipTrans
  covers the shape of the fingers with intermediate-link position terms (weights 0.5 and 0.3); the
  joint angles say the same for any hand without extra sensors, so `joint_pos` is
  `0.5 exp(-5 mean_j |q_j - q^E_j|)` (an error of 0.1 rad on average keeps 61 %).
- **Contact force**: the *resultant* of the fingertip forces is near zero in an opposing pinch (the
  forces cancel), so, as ManipTrans does, `F = sum_f w_f ||F_f||` over the fingertips, each weighted
  by the expert's fingertip-object distance (1 within 2 cm, linearly down to 0 at 3 cm), and
  `r_force = exp(-1 / (F + 1e-5))`. Where the expert is not near the object the term is ~0 whatever
  the policy does (it adds no gradient there).
- **Joint velocity** sensitivity: the paper's 0.1 (ManipTrans's code uses 1).
- **Power penalty** `p = 0.5 sum_j |tau_j qdot_j|` over the *finger* joints (the paper: "joint torques
  and angular velocities"). The wrist's six actuators carry the whole hand (tens of watts while it
  moves) and would swamp every other term; `power_wrist = True` includes them.
- **Action imitation** (`action`, for the shadow engine, see `mdp.shadow`): while `beta > 0` the
  simulator follows mostly the expert, so the state terms hardly depend on the policy's own action;
  `beta w_act exp(-lambda_act mean_i |Δa^π_i - Δa^E_i|)` over the hand's real action dimensions is
  the reward "computed from the predicted action". It fades out with `beta`.
- **Fingertip roles** a hand lacks have no term; roles beyond the five (a sixth finger) use the
  ring/little values.
"""

from __future__ import annotations

import dataclasses

import torch
from torch import Tensor

from unibyd.mdp.targets import HandTargets
from unibyd.sim.quat import quat_angle
from unibyd.sim.tensors import HandTensors


@dataclasses.dataclass(frozen=True)
class Term:
    """One kernel term `weight exp(-sensitivity E)`."""

    weight: float
    """`w` (the appendix's table)."""
    sensitivity: float
    """`lambda`, the kernel's sensitivity [1 / the error's unit]."""


@dataclasses.dataclass(frozen=True)
class RewardConfig:
    """Weights and sensitivities (the appendix's values unless the module docstring says otherwise)."""

    wrist_pos: Term = Term(0.1, 40.0)
    wrist_rot: Term = Term(0.6, 1.0)
    wrist_vel: Term = Term(0.1, 1.0)
    wrist_angvel: Term = Term(0.05, 1.0)
    joint_vel: Term = Term(0.1, 0.1)
    joint_pos: Term = Term(0.5, 5.0)
    tip_thumb: Term = Term(0.9, 100.0)
    tip_index: Term = Term(0.8, 90.0)
    tip_middle: Term = Term(0.75, 80.0)
    tip_ring: Term = Term(0.6, 60.0)
    tip_little: Term = Term(0.6, 60.0)
    contact_force: float = 1.0
    """Weight of `exp(-1 / (F + eps))`."""
    force_near: float = 0.02
    """Expert fingertip-object distance [m] up to which a fingertip's force counts fully."""
    force_far: float = 0.03
    """... and from which it no longer counts."""
    force_eps: float = 1e-5
    """`epsilon` [N] in the contact-force term `exp(-1 / (F + epsilon))`."""
    force_resultant: bool = False
    """`F` as the magnitude of the resultant `||sum_f w_f F_f||` (the appendix's "resultant vector");
    False (default, the `force_norms` extension): `sum_f w_f ||F_f||`, which an opposing pinch does
    not cancel."""
    obj_pos: Term = Term(5.0, 80.0)
    obj_rot: Term = Term(1.0, 3.0)
    obj_vel: Term = Term(0.1, 1.0)
    obj_angvel: Term = Term(0.1, 1.0)
    task: float = 0.0
    """Weight of DexMachina's task reward `exp(-task_pos d_pos) exp(-task_rot d_rot)` (a product: high
    only where position and orientation both track the demo); 0 (UniBYD): no such term."""
    task_pos: float = 20.0
    """DexMachina's position sensitivity [1/m]."""
    task_rot: float = 5.0
    """DexMachina's orientation sensitivity [1/rad]."""
    power: float = 0.5
    """Weight of the power penalty `sum |tau qdot|` [W]."""
    power_wrist: bool = False
    """Include the six wrist actuators in the power penalty."""
    action: Term = Term(1.0, 5.0)
    """Action imitation while the shadow engine acts (scaled by beta)."""
    goal_bonus: float = 20.0
    """`S_bonus`: the goal reward of a successful episode."""

    def tip(self, role: str) -> Term:
        return getattr(self, f"tip_{role}", self.tip_little)


def kernel(error: Tensor, term: Term) -> Tensor:
    """`w exp(-lambda E)`."""
    return term.weight * torch.exp(-term.sensitivity * error)


def mean_abs(a: Tensor, b: Tensor) -> Tensor:
    """Mean absolute difference over the last dimension, (N,)."""
    return (a - b).abs().mean(-1) if a.shape[-1] else torch.zeros(a.shape[:-1])


def force_weights(tip_distance: Tensor, near: float, far: float) -> Tensor:
    """(N, F) in [0, 1]: 1 where the expert fingertip is within `near` of the object, 0 beyond `far`."""
    return ((far - tip_distance) / (far - near)).clamp(0.0, 1.0)


def contact_force_reward(force: Tensor, tip_distance: Tensor, cfg: RewardConfig) -> Tensor:
    """`w exp(-1 / (sum_f w_f ||F_f|| + eps))` (or with `force_resultant` `||sum_f w_f F_f||`) from
    fingertip forces (N, F, 3) [N] and the expert's fingertip-object distances (N, F) [m]."""
    w = force_weights(tip_distance, cfg.force_near, cfg.force_far)
    total = (force * w[..., None]).sum(-2).norm(dim=-1) if cfg.force_resultant else (force.norm(dim=-1) * w).sum(-1)
    return cfg.contact_force * torch.exp(-1.0 / (total + cfg.force_eps))


def power(torque: Tensor, qvel: Tensor) -> Tensor:
    """`sum_j |tau_j qdot_j|` [W], (N,)."""
    return (torque * qvel).abs().sum(-1)


def hand_rewards(h: HandTensors, e: HandTargets, roles: list[str], cfg: RewardConfig) -> dict[str, Tensor]:
    """Weighted imitation terms of one hand (N,) against its expert at the same frame (`e` indexed to (N, ...))."""
    out = {
        "wrist_pos": kernel((h.wrist_pos - e.wrist_pos).norm(dim=-1), cfg.wrist_pos),
        "wrist_rot": kernel(quat_angle(h.wrist_quat, e.wrist_quat), cfg.wrist_rot),
        "wrist_vel": kernel(mean_abs(h.wrist_linvel, e.wrist_linvel), cfg.wrist_vel),
        "wrist_angvel": kernel(mean_abs(h.wrist_angvel, e.wrist_angvel), cfg.wrist_angvel),
        "joint_pos": kernel(mean_abs(h.joint_pos, e.joint_pos), cfg.joint_pos),
        "joint_vel": kernel(mean_abs(h.joint_vel, e.joint_vel), cfg.joint_vel),
    }
    tip_err = (h.fingertip_pos - e.fingertips).norm(dim=-1)
    for f, role in enumerate(roles):
        out[f"tip_{role}"] = kernel(tip_err[:, f], cfg.tip(role))
    out["contact_force"] = contact_force_reward(h.fingertip_force, e.tip_distance, cfg)
    p = power(h.joint_torque, h.joint_vel)
    if cfg.power_wrist:
        p = p + power(h.wrist_torque, h.wrist_qvel)
    out["power"] = -cfg.power * p
    return out


def object_rewards(
    pos: Tensor, quat: Tensor, linvel: Tensor, angvel: Tensor,
    target_pos: Tensor, target_quat: Tensor, target_linvel: Tensor, target_angvel: Tensor, cfg: RewardConfig,
) -> dict[str, Tensor]:  # fmt: skip
    """Weighted object terms (N,): position [m], orientation, velocities (N, 3) against the expert's;
    with `cfg.task > 0` also DexMachina's product `task` term."""
    d_pos, d_rot = (pos - target_pos).norm(dim=-1), quat_angle(quat, target_quat)
    out = {
        "obj_pos": kernel(d_pos, cfg.obj_pos),
        "obj_rot": kernel(d_rot, cfg.obj_rot),
        "obj_vel": kernel(mean_abs(linvel, target_linvel), cfg.obj_vel),
        "obj_angvel": kernel(mean_abs(angvel, target_angvel), cfg.obj_angvel),
    }
    if cfg.task > 0:
        out["task"] = cfg.task * torch.exp(-cfg.task_pos * d_pos) * torch.exp(-cfg.task_rot * d_rot)
    return out


def action_reward(policy: Tensor, expert: Tensor, mask: Tensor, beta: Tensor | float, cfg: RewardConfig) -> Tensor:
    """`beta w exp(-lambda mean_i |a^π_i - a^E_i|)` over the real action dimensions `mask` (A,), (N,)."""
    err = (policy.clamp(-1, 1) - expert).abs()[:, mask].mean(-1)
    b = torch.as_tensor(beta, dtype=err.dtype)
    return b * kernel(err, cfg.action)


def total_reward(imitation: Tensor, success: Tensor, w_imi: float, w_goal: float, bonus: float) -> Tensor:
    """`R = w_imi R_imitation + w_goal R_goal`, `R_goal = bonus` where the episode succeeded (N,) bool."""
    return w_imi * imitation + w_goal * bonus * success.to(imitation.dtype)
