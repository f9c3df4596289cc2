"""Grip preload: joint targets that squeeze the object where the expert's fingers touch it.

Kinematic retargeting puts a touching fingertip *on* the object's surface (a few mm off, as the
penetration terms want), so a position-controlled finger aimed there exerts no force and a lifted
object falls out (measured in `docs/sim.md`). For every frame where at least `min_fingers` fingers
touch the object, and every finger whose human finger touches it (`ExpertHand.contacts`), the target
moves that fingertip to `depth` inside the surface: `dq = J^T (J J^T + lambda I)^-1 dx` with
`dx = -n (max(d, 0) + depth)`, `d` the tip's signed distance and `n` the outward surface normal
(signed-distance gradient), `J` the fingertip Jacobian in the finger's joint variables (mimic
couplings included). The finger stops at the surface and its servo
presses with about `kp * dq`.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import torch

from unibyd.hands.spec import HandModel
from unibyd.human.objects import ObjectShape
from unibyd.human.rotations import matrices, to_local
from unibyd.retarget.expert import ExpertHand
from unibyd.retarget.kinematics import HandKinematics


@dataclasses.dataclass(frozen=True)
class GripConfig:
    """How much the expert's touching fingers squeeze."""

    depth: float = 0.005
    """How far inside the object surface a touching fingertip is aimed [m]; 0 keeps the kinematic targets.
    Measured (`benchmarks/grasp_hold.py --variants`): 0 holds no GRAB grasp; 5 mm holds 20 of 48 lifted
    grasps (Shadow, Allegro, Barrett on two objects), 10 mm 19, 20 mm 13."""
    min_fingers: int = 2
    """Squeeze only in frames where at least this many fingers touch (a lone finger would shove the object)."""
    damping: float = 1e-4
    """Damping of the least-squares step [m^2]."""


def _normals(shape: ObjectShape, local: np.ndarray, h: float = 1e-3) -> tuple[np.ndarray, np.ndarray]:
    """Signed distance (...) [m] and unit outward normal (..., 3) at object-frame points (..., 3)."""
    flat = local.reshape(-1, 3)
    d = shape.signed_distance(flat, exact_within=0.05)
    grad = np.stack(
        [shape.signed_distance(flat + h * e, 0.05) - shape.signed_distance(flat - h * e, 0.05) for e in np.eye(3)], -1
    )
    normal = grad / np.maximum(np.linalg.norm(grad, axis=-1, keepdims=True), 1e-12)
    return d.reshape(local.shape[:-1]), normal.reshape(local.shape)


def grip_qpos(
    hand: HandModel, expert: ExpertHand, shape: ObjectShape, obj_pos: np.ndarray, obj_quat: np.ndarray,
    cfg: GripConfig = GripConfig(),
) -> np.ndarray:  # fmt: skip
    """Hand-model qpos (T, nq) with the touching fingers closed `cfg.depth` into the object."""
    qpos = expert.qpos.copy()
    touching = np.asarray(expert.contacts, dtype=bool)
    touching &= touching.sum(axis=1, keepdims=True) >= min(cfg.min_fingers, touching.shape[1])
    if cfg.depth <= 0 or not touching.any():
        return qpos
    kin = HandKinematics(hand)
    m = hand.model
    q = torch.as_tensor(qpos[:, kin.var_qpos_adr])
    p = torch.as_tensor(expert.wrist_pos, dtype=torch.float64)
    rot = torch.as_tensor(matrices(expert.wrist_quat), dtype=torch.float64)
    pose = kin.forward(p, rot, q)
    body = torch.as_tensor(m.site_bodyid[hand.fingertip_sites], dtype=torch.long)
    tips = kin.points(pose, body, torch.as_tensor(m.site_pos[hand.fingertip_sites]))  # (T, F, 3)
    jac = kin.jacobian(pose, q, body, tips)[..., 6:]  # (T, F, 3, V)
    local = to_local(tips.numpy(), obj_pos, obj_quat)
    dist, normal_local = _normals(shape, local)
    normal = np.einsum("tij,tfj->tfi", matrices(obj_quat), normal_local)
    dx = -normal * (np.maximum(dist, 0.0) + cfg.depth)[..., None] * touching[..., None]  # (T, F, 3)
    jj = jac @ jac.transpose(-1, -2) + cfg.damping * torch.eye(3, dtype=jac.dtype)
    step = (jac.transpose(-1, -2) @ torch.linalg.solve(jj, torch.as_tensor(dx)[..., None]))[..., 0]  # (T, F, V)
    q_new = kin.clamp(q + step.sum(1))
    qpos[:, kin.var_qpos_adr] = q_new.numpy()
    qj = kin.joint_values(q_new).numpy()
    qpos[:, kin.qpos_adr.numpy()] = qj
    return qpos


def grip_ctrl(
    hand: HandModel, expert: ExpertHand, shape: ObjectShape, obj_pos: np.ndarray, obj_quat: np.ndarray,
    cfg: GripConfig = GripConfig(),
) -> np.ndarray:  # fmt: skip
    """Actuator targets (T, nu) of `grip_qpos` (the expert's own `ctrl` when nothing touches)."""
    if cfg.depth <= 0 or not np.asarray(expert.contacts).any():
        return expert.ctrl.copy()
    qpos = grip_qpos(hand, expert, shape, obj_pos, obj_quat, cfg)
    return np.stack([hand.ctrl_for(x) for x in qpos])
