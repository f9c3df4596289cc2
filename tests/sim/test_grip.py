"""Grip preload: a touching finger's target makes its servo press with the asked force."""

from __future__ import annotations

import dataclasses

import mujoco
import numpy as np
import pytest

from tests.sim.conftest import grip_state
from unibyd.hands.spec import HandModel
from unibyd.human.objects import ObjectShape
from unibyd.retarget.expert import ExpertHand
from unibyd.sim.backend import make_backend
from unibyd.sim.grip import GripConfig, grip_ctrl
from unibyd.sim.scene import Scene
from unibyd.sim.state import FULLPHYSICS


def _expert_hand(scene: Scene, hand: HandModel, q: np.ndarray, touching: bool) -> ExpertHand:
    data = mujoco.MjData(scene.model)
    data.qpos[scene.hand_qpos["right"]] = q
    mujoco.mj_kinematics(scene.model, data)
    root = data.xpos[scene.model.body("right/palm").id]
    z = np.zeros((1, 2, 3))
    return ExpertHand(
        "right", hand.name, hand.name, root[None], data.xquat[scene.model.body("right/palm").id][None], q[None],
        hand.ctrl_for(q)[None], z, z, np.full((1, 2), touching), np.zeros((1, 2)), tuple(hand.fingertip_roles),
    )  # fmt: skip


def test_the_preload_is_the_servo_offset_of_the_asked_force_and_squeezes_harder(
    scene: Scene, gripper: HandModel, box: ObjectShape
) -> None:
    """Both jaws on the box's faces: the one jaw servo (the other jaw mimics it) is offset by
    sum_tips J^T F / kp = 2 F / kp; in physics the squeeze grows with F (soft contacts take part of it)."""
    state, q = grip_state(scene, 0.015, 0.05)  # both fingertip sites exactly on the box's faces
    data = mujoco.MjData(scene.model)
    mujoco.mj_setState(scene.model, data, state, FULLPHYSICS)
    a = scene.object_qpos
    pos, quat = data.qpos[a : a + 3][None].copy(), data.qpos[a + 3 : a + 7][None].copy()
    eh = _expert_hand(scene, gripper, q, touching=True)
    jaw = int(gripper.finger_actuators[0])
    kp = float(gripper.model.actuator_gainprm[jaw, 0])
    untouched = _expert_hand(scene, gripper, q, touching=False)
    np.testing.assert_array_equal(grip_ctrl(gripper, untouched, box, pos, quat)[0], eh.ctrl[0])
    squeeze = []
    for force in (0.0, 2.0, 5.0):
        ctrl = grip_ctrl(gripper, eh, box, pos, quat, GripConfig(force=force))[0]
        # the jaw closes (smaller opening) by 2 F / kp
        assert eh.ctrl[0, jaw] - ctrl[jaw] == pytest.approx(2 * force / kp, rel=0.02, abs=1e-5)
        backend = make_backend(scene, 1, nthread=1)
        backend.reset(np.zeros(1, dtype=np.int64), state[None])
        backend.set_ctrl(ctrl[None])
        for _ in range(60):
            backend.step()
        squeeze.append(float(backend.tensors.hands["right"].fingertip_force[0, :, 1].abs().mean()))
    assert squeeze[0] < squeeze[1] < squeeze[2]


def test_a_finger_far_from_the_object_does_not_squeeze(scene: Scene, gripper: HandModel, box: ObjectShape) -> None:
    """The human touches but the robot jaw is 3 cm off (beyond `near`): no preload, the kinematic
    targets; with `near = inf` (the human labels alone) the same expert squeezes."""
    state, q = grip_state(scene, 0.015, 0.05)
    data = mujoco.MjData(scene.model)
    mujoco.mj_setState(scene.model, data, state, FULLPHYSICS)
    a = scene.object_qpos
    pos, quat = data.qpos[a : a + 3][None].copy(), data.qpos[a + 3 : a + 7][None].copy()
    eh = dataclasses.replace(_expert_hand(scene, gripper, q, touching=True), tip_distance=np.full((1, 2), 0.03))
    np.testing.assert_array_equal(grip_ctrl(gripper, eh, box, pos, quat, GripConfig(near=0.025))[0], eh.ctrl[0])
    assert not np.array_equal(grip_ctrl(gripper, eh, box, pos, quat, GripConfig(near=np.inf))[0], eh.ctrl[0])
