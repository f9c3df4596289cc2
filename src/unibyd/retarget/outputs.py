"""What a retargeted hand's IK solution gives (`retarget.pipeline`): the actuator targets and
fingertips per frame, the `ExpertHand`, and its fingertip error and penetration."""

from __future__ import annotations

import mujoco
import numpy as np

from unibyd.hands.spec import HandModel
from unibyd.human.articulation import part_signed_distance
from unibyd.human.demo import HumanDemo
from unibyd.human.objects import ObjectShape
from unibyd.human.rotations import from_matrices, to_local
from unibyd.human.skeleton import FINGERS
from unibyd.retarget.expert import ExpertHand, ExpertTrajectory
from unibyd.retarget.kinematics import HandKinematics
from unibyd.retarget.mapping import Mapping, human_groups
from unibyd.sim.scene import build_scene
from unibyd.sim.table import Table


def pose_outputs(hand: HandModel, qpos: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per row of the hand model's `qpos` (T, nq): the actuator targets that hold it (T, nu), clipped
    to the control ranges, and the fingertip sites' positions (T, F, 3) [m]."""
    m = hand.model
    data = mujoco.MjData(m)
    ctrl = np.zeros((len(qpos), m.nu))
    tips = np.zeros((len(qpos), len(hand.fingertip_sites), 3))
    for t, qp in enumerate(qpos):
        data.qpos[:] = qp
        mujoco.mj_kinematics(m, data)
        mujoco.mj_transmission(m, data)
        ctrl[t] = data.actuator_length
        tips[t] = data.site_xpos[hand.fingertip_sites]
    lo, hi = m.actuator_ctrlrange.T
    lim = m.actuator_ctrllimited.astype(bool)
    ctrl[:, lim] = np.clip(ctrl[:, lim], lo[lim], hi[lim])
    return ctrl, tips


def hand_outputs(
    hand: HandModel, side: str, p: np.ndarray, rot: np.ndarray, q: np.ndarray, mapping: Mapping, raw: np.ndarray,
    human_contact: np.ndarray, shape: ObjectShape | None, demo: HumanDemo,
) -> ExpertHand:  # fmt: skip
    qpos = HandKinematics(hand).qpos(p, rot, q)
    ctrl, tips = pose_outputs(hand, qpos)
    roles = hand.fingertip_roles
    tip_link = {lk.site: i for i, lk in enumerate(mapping.links)}
    human_tips = np.stack(
        [raw[:, tip_link[f"tip_{r}"]] if f"tip_{r}" in tip_link else tips[:, i] for i, r in enumerate(roles)], axis=1
    )
    groups = human_groups(hand)
    contacts = np.stack([human_contact[:, [FINGERS.index(g) for g in groups[r]]].any(axis=1) for r in roles], axis=1)
    if shape is not None:
        dist = part_signed_distance(shape, to_local(tips, demo.obj_pos, demo.obj_quat), demo.obj_angle, 0.02)
    else:
        dist = np.full(contacts.shape, np.inf)
    return ExpertHand(
        side=side, hand=hand.name, source=hand.source, wrist_pos=p, wrist_quat=from_matrices(rot), qpos=qpos, ctrl=ctrl,
        fingertips=tips, human_tips=human_tips, contacts=contacts, tip_distance=dist, fingertip_roles=tuple(roles),
    )  # fmt: skip


def fingertip_error_mm(eh: ExpertHand) -> tuple[float, float]:
    """Mean and 95th percentile over frames of the per-frame mean distance [mm] from each robot
    fingertip to the human fingertip it follows (world frame, unscaled)."""
    err = np.linalg.norm(eh.fingertips - eh.human_tips, axis=-1).mean(axis=1)
    return 1e3 * float(err.mean()), 1e3 * float(np.percentile(err, 95))


def measure_penetration(
    expert: ExpertTrajectory, hands: dict[str, HandModel], shape: ObjectShape | None, table: Table | None
) -> dict[str, tuple[float, float]]:
    """Deepest hand-object and hand-table penetration [m] per side over the trajectory, by MuJoCo's
    collision detection on the task scene (the object's convex collision pieces)."""
    scene = build_scene(hands, shape, table, expert.obj_pos[0])
    qpos = {h.side: h.qpos for h in expert.hands}
    return scene.worst_penetration(mujoco.MjData(scene.model), qpos, expert.obj_pos, expert.obj_quat, expert.obj_angle)
