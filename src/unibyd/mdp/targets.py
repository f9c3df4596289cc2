"""`ExpertTargets`: an expert trajectory as the per-frame torch tensors the task reads (rewards,
observations, expert actions, episode starts), computed once per task.

Rates the expert does not store are finite differences of its poses (central inside, one-sided at
the ends): wrist linear velocity from positions, wrist angular velocity (world frame) from
consecutive orientations (`human.kinematics.angular_velocity` without smoothing: a 3-frame window
fits its quadratic exactly), joint velocities from joint positions.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import torch
from torch import Tensor

from unibyd.human.kinematics import angular_velocity
from unibyd.human.objects import ObjectShape
from unibyd.retarget.expert import ExpertTrajectory
from unibyd.sim.grip import GripConfig
from unibyd.sim.replay import expert_ctrl
from unibyd.sim.scene import Scene
from unibyd.sim.state import expert_state, hand_actuators


def _rate(x: np.ndarray, dt: float) -> np.ndarray:
    """d/dt of (T, ...) samples `dt` apart (zeros for a single frame)."""
    return np.gradient(x, dt, axis=0) if len(x) > 1 else np.zeros_like(x)


@dataclasses.dataclass
class HandTargets:
    """One hand's expert, (T, ...) float32, world frame; `F` fingertips in the hand's role order, `J`
    finger joints in hand-model qpos order."""

    wrist_pos: Tensor  # (T, 3) [m]
    wrist_quat: Tensor  # (T, 4)
    wrist_linvel: Tensor  # (T, 3) [m/s]
    wrist_angvel: Tensor  # (T, 3) [rad/s]
    wrist_qpos: Tensor  # (T, 6) the wrist joints' targets
    joint_pos: Tensor  # (T, J)
    joint_vel: Tensor  # (T, J)
    fingertips: Tensor  # (T, F, 3) [m]
    contacts: Tensor  # (T, F) bool: the finger should touch the object
    tip_distance: Tensor  # (T, F) [m] expert fingertip-object distance
    tiplink_distance: Tensor  # (T, F) [m] the expert's fingertip links (their surface) to the object; inf: none
    finger_ctrl: Tensor  # (T, nu_f) finger actuator targets (with the grip preload)


@dataclasses.dataclass
class ExpertTargets:
    """A task's expert at the control rate: `hands` by side, the object, and full-physics start states."""

    dt: float
    hands: dict[str, HandTargets]
    obj_pos: Tensor  # (T, 3)
    obj_quat: Tensor  # (T, 4)
    obj_linvel: Tensor  # (T, 3)
    obj_angvel: Tensor  # (T, 3)
    states: Tensor  # (T, nstate) float64: the scene as the expert at each frame (`sim.state.expert_state`)

    @property
    def num_frames(self) -> int:
        return int(self.obj_pos.shape[0])

    @classmethod
    def build(
        cls, scene: Scene, expert: ExpertTrajectory, shape: ObjectShape | None = None, grip: GripConfig = GripConfig()
    ) -> ExpertTargets:
        """From `expert` (at the scene's control rate); with `shape`, finger targets squeeze as `grip` says."""
        dt = 1.0 / expert.fps
        ctrl = expert_ctrl(scene, expert, shape, grip)
        f32 = lambda x: torch.as_tensor(np.asarray(x), dtype=torch.float32)
        hands = {}
        links = {side: np.full(expert.hand(side).fingertips.shape[:2], np.inf) for side in scene.hands}
        if shape is not None:
            from unibyd.mdp.proximity import TipProximity

            qpos = {side: expert.hand(side).qpos for side in scene.hands}
            links = TipProximity(scene, shape).kinematic_distance(scene, qpos, expert.obj_pos, expert.obj_quat)
        for side, ids in hand_actuators(scene).items():
            eh, hm = expert.hand(side), scene.hands[side]
            fingers = ctrl[:, ids][:, hm.finger_actuators]
            hands[side] = HandTargets(
                f32(eh.wrist_pos), f32(eh.wrist_quat), f32(_rate(eh.wrist_pos, dt)),
                f32(angular_velocity(eh.wrist_quat, expert.fps, window_s=0.0)), f32(eh.qpos[:, :6]),
                f32(eh.qpos[:, 6:]),
                f32(_rate(eh.qpos[:, 6:], dt)), f32(eh.fingertips), torch.as_tensor(eh.contacts.astype(bool)),
                f32(eh.tip_distance), f32(links[side]), f32(fingers),
            )  # fmt: skip
        states = np.stack([expert_state(scene, expert, t) for t in range(expert.num_steps)])
        return cls(
            dt, hands, f32(expert.obj_pos), f32(expert.obj_quat), f32(expert.obj_linvel), f32(expert.obj_angvel),
            torch.as_tensor(states),
        )  # fmt: skip
