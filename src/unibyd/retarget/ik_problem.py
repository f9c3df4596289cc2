"""The keypoint IK's problem and the parts of its objective that both solvers share (`retarget.ik`):
the weighted keypoint and posture costs, and the smoothness to the neighbouring frames' solutions."""

from __future__ import annotations

import dataclasses

import torch

from unibyd.retarget.ik_config import MIN_LEVER, IKConfig
from unibyd.retarget.ik_rows import Contact, Pen
from unibyd.retarget.kinematics import HandKinematics, Pose

Tensor = torch.Tensor


@dataclasses.dataclass
class Problem:
    kin: HandKinematics
    body: Tensor  # (K,) bodies of the keypoint sites
    local: Tensor  # (K, 3) site offsets
    weights: Tensor  # (K,)
    targets: Tensor  # (T, K, 3)
    contact: Contact | None
    cfg: IKConfig
    collide: bool = False  # add MuJoCo's contacts (`Contact.collide`) to the rows

    def __post_init__(self) -> None:
        lo, hi = self.kin.lower, self.kin.upper
        mid = torch.where(torch.isfinite(lo) & torch.isfinite(hi), 0.5 * (lo + hi), torch.zeros_like(lo))
        self.q_rest = mid
        lever_q = torch.where(self.kin.is_slide[self.kin._indep_cols], 1.0, self._hinge_levers()).to(lo.dtype)
        self.lever2 = torch.cat([torch.ones(3, dtype=lo.dtype), torch.full((3,), 0.01, dtype=lo.dtype), lever_q**2])

    def _hinge_levers(self) -> Tensor:
        """Each variable's smoothness lever [m] (V,) as a hinge (`IKConfig.hinge_lever`)."""
        dt = self.kin.lower.dtype
        if self.cfg.hinge_lever is not None:
            return torch.full((self.kin.nv,), self.cfg.hinge_lever, dtype=dt)
        q = self.kin.clamp(self.q_rest.clone())[None]
        pose = self.kin.forward(torch.zeros((1, 3), dtype=dt), torch.eye(3, dtype=dt)[None], q)
        x = self.kin.points(pose, self.body, self.local)
        reach = self.kin.jacobian(pose, q, self.body, x)[0, :, :, 6:].norm(dim=1).amax(dim=0)  # (V,)
        return reach.clamp_min(MIN_LEVER)


def rot_log_small(a: Tensor, b: Tensor) -> Tensor:
    """Rotation vector (..., 3) of `a b^T`, accurate for small rotations (vee of the skew part)."""
    m = a @ b.transpose(-1, -2)
    s = 0.5 * (m - m.transpose(-1, -2))
    return torch.stack([s[..., 2, 1], s[..., 0, 2], s[..., 1, 0]], dim=-1)


@dataclasses.dataclass
class Neighbours:
    """Mean of the neighbouring frames' solutions (smoothness targets) and a validity weight."""

    p: Tensor
    rot_prev: Tensor
    rot_next: Tensor
    q: Tensor
    w: Tensor  # (B,) 1 where at least one neighbour exists


def neighbours(p: Tensor, rot: Tensor, q: Tensor, frames: Tensor) -> Neighbours:
    n = p.shape[0]
    prev = torch.clamp(frames - 1, min=0)
    nxt = torch.clamp(frames + 1, max=n - 1)
    return Neighbours(
        0.5 * (p[prev] + p[nxt]),
        rot[prev],
        rot[nxt],
        0.5 * (q[prev] + q[nxt]),
        torch.full_like(frames, 1.0 if n > 1 else 0.0, dtype=p.dtype),
    )


def pose_cost(prob: Problem, pose: Pose, q: Tensor, frames: Tensor, pen: Pen | None) -> Tensor:
    """The part (B,) of the LM objective that depends on the configuration alone: weighted keypoint
    errors, the posture pull and the penetration rows `pen` of `pose`."""
    x = prob.kin.points(pose, prob.body, prob.local)
    cost = (prob.weights * ((x - prob.targets[frames]) ** 2).sum(-1)).sum(-1)
    cost = cost + prob.cfg.rest_weight * ((q - prob.q_rest) ** 2).sum(-1)
    if pen is not None:
        bi, _, _, depth, _, weight = pen
        cost = cost + torch.zeros_like(cost).index_add(0, bi, weight * depth**2)
    return cost


def smooth_residual(p: Tensor, rot: Tensor, q: Tensor, nb: Neighbours) -> Tensor:
    """Deviation (B, n) of each frame from the mean of its neighbours (rotations as vectors)."""
    rot_err = 0.5 * (rot_log_small(rot, nb.rot_prev) + rot_log_small(rot, nb.rot_next))
    return torch.cat([p - nb.p, rot_err, q - nb.q], dim=-1)


def smooth_cost(prob: Problem, p: Tensor, rot: Tensor, q: Tensor, nb: Neighbours) -> Tensor:
    """The temporal smoothness part (B,) of the LM objective."""
    return prob.cfg.smooth_weight * nb.w * (prob.lever2 * smooth_residual(p, rot, q, nb) ** 2).sum(-1)
