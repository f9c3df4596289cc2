"""Grip preload: joint targets that squeeze the object where the expert's fingers touch it.

Kinematic retargeting puts a touching fingertip *on* the object's surface (a few mm off, as the
penetration terms want), so a position-controlled finger aimed there exerts no force and a lifted
object falls out (measured in `docs/sim.md`). For every frame where at least `min_fingers` fingers
touch the object, and every finger whose human finger touches it (`ExpertHand.contacts`), the target
moves that fingertip onto the surface and `depth` beyond, `dq = J^T (J J^T + lambda I)^-1 dx` with
`dx = -n (max(d, 0) + depth)`, plus the joint offset at which the blocked servo presses with `force`,
`dq += K^-1 J^T (-n force)`; `d` is the tip's signed distance, `n` the outward surface normal
(signed-distance gradient), `J` the fingertip Jacobian in the finger's joint variables (mimic
couplings included), `K` the servo gains.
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

    depth: float = 0.0
    """How far inside the object surface a touching fingertip is aimed [m], beyond reaching the surface."""
    force: float = 5.0
    """Aim each touching finger so that its servo, blocked at a rigid surface, would press with this
    force [N] along the normal: `dq += K^-1 J^T (-n force)`, K the finger servos' stiffness (so weak
    and stiff hands squeeze alike; MuJoCo's soft contacts and the pads' thickness make the actual force
    differ: on the gripper test +0.3 N per N asked). Measured (`benchmarks/grasp_hold.py --variants`,
    48 lifted GRAB grasps): 5 N holds 20, no preload 1, a fixed depth of 5 / 10 / 20 mm 18 / 18 / 15.
    Both 0: the kinematic targets."""
    min_fingers: int = 2
    """Squeeze only in frames where at least this many fingers touch (a lone finger would shove the object)."""
    near: float = 0.025
    """A finger counts as touching only where its robot fingertip is within this distance of the object
    surface [m] (`ExpertHand.tip_distance`) as well as its human finger touching. A human finger resting
    on the object can leave the robot finger far off: on GRAB `cubesmall_lift` the Panda's index jaw is
    44 mm from the cube in frames 30-100 while the human touches it, and squeezing there swings that jaw
    across the gap and shoves the cube 23 mm before the real grasp. inf: the human labels alone."""
    damping: float = 1e-4
    """Damping of the least-squares step [m^2]."""


def _stiffness(hand: HandModel, joints: list[int]) -> np.ndarray:
    """Position-servo gain [N m/rad or N/m] driving each joint (inf where no actuator drives it)."""
    m = hand.model
    kp = np.full(len(joints), np.inf)
    for a in range(m.nu):
        if m.actuator_trntype[a] == 0 and int(m.actuator_trnid[a, 0]) in joints:  # joint transmission
            kp[joints.index(int(m.actuator_trnid[a, 0]))] = float(m.actuator_gainprm[a, 0])
    return kp


def grip_qpos(
    hand: HandModel, expert: ExpertHand, shape: ObjectShape, obj_pos: np.ndarray, obj_quat: np.ndarray,
    cfg: GripConfig = GripConfig(),
) -> np.ndarray:  # fmt: skip
    """Hand-model qpos (T, nq) with the touching fingers closed `cfg.depth` into the object."""
    qpos = expert.qpos.copy()
    touching = np.asarray(expert.contacts, dtype=bool) & (np.asarray(expert.tip_distance) <= cfg.near)
    touching &= touching.sum(axis=1, keepdims=True) >= min(cfg.min_fingers, touching.shape[1])
    if (cfg.depth <= 0 and cfg.force <= 0) or not touching.any():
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
    dist, normal_local = np.zeros(touching.shape), np.zeros((*touching.shape, 3))
    dist[touching], normal_local[touching] = shape.surface_normals(local[touching])  # only where it is used
    normal = np.einsum("tij,tfj->tfi", matrices(obj_quat), normal_local)
    dx = -normal * (np.maximum(dist, 0.0) + cfg.depth)[..., None] * touching[..., None]  # (T, F, 3)
    # one least-squares step for all touching tips together (fingers coupled by a mimic joint or a
    # shared palm joint move once, not once per tip); rows of the other fingers leave them free
    jt = (jac * torch.as_tensor(touching)[..., None, None]).flatten(1, 2)  # (T, 3F, V)
    jj = jt @ jt.transpose(-1, -2) + cfg.damping * torch.eye(jt.shape[1], dtype=jt.dtype)
    step = (jt.transpose(-1, -2) @ torch.linalg.solve(jj, torch.as_tensor(dx).flatten(1)[..., None]))[..., 0]
    if cfg.force > 0:  # virtual work: the servo torques that press each touching tip with `force`
        push = torch.as_tensor(-normal * cfg.force * touching[..., None]).flatten(1)  # (T, 3F) [N]
        torque = (jt.transpose(-1, -2) @ push[..., None])[..., 0]  # (T, V)
        step = step + torque / torch.as_tensor(_stiffness(hand, kin.variables))
    q_new = kin.clamp(q + step)
    qpos[:, kin.var_qpos_adr] = q_new.numpy()
    qj = kin.joint_values(q_new).numpy()
    qpos[:, kin.qpos_adr.numpy()] = qj
    return qpos


def grip_ctrl(
    hand: HandModel, expert: ExpertHand, shape: ObjectShape, obj_pos: np.ndarray, obj_quat: np.ndarray,
    cfg: GripConfig = GripConfig(),
) -> np.ndarray:  # fmt: skip
    """Actuator targets (T, nu) of `grip_qpos` (the expert's own `ctrl` when nothing touches)."""
    if (cfg.depth <= 0 and cfg.force <= 0) or not np.asarray(expert.contacts).any():
        return expert.ctrl.copy()
    qpos = grip_qpos(hand, expert, shape, obj_pos, obj_quat, cfg)
    ctrl = expert.ctrl.copy()
    for t in np.flatnonzero(np.any(qpos != expert.qpos, axis=1)):  # the frames the grip changed
        ctrl[t] = hand.ctrl_for(qpos[t])
    return ctrl
