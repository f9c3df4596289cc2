"""The robot interface the runtime loop drives, and the simulator standing in for a robot.

A robot reads joint states and an object pose and takes joint targets; that is all the loop asks.
Joints are the hand model's, in its qpos order: the six wrist joints first (tx, ty, tz [m], then the
rx, ry, rz chain [rad], in the task scene's world frame), then the finger joints [rad] / [m]. Targets
are the hand model's actuators, in its actuator order: six wrist position targets, then the finger
actuators. On a real platform the adapter turns the wrist targets into an arm flange pose through the
hand-flange extrinsics and the arm's IK, and the finger targets into the hand's own commands
(docs/deploy.md).
"""

from __future__ import annotations

import abc
import dataclasses

import numpy as np
import torch

from unibyd.mdp.task import Task
from unibyd.sim.cpu import CpuBackend
from unibyd.sim.state import free_joint_velocity, hand_actuators, hand_dofs


@dataclasses.dataclass
class HandReading:
    """One hand's measured state."""

    qpos: np.ndarray
    """(6 + J,) wrist and finger joint positions (hand-model qpos order)."""
    qvel: np.ndarray | None = None
    """(6 + J,) their velocities; None: the loop differentiates `qpos` over time."""
    tip_force: np.ndarray | None = None
    """(F, 3) measured fingertip contact forces [N], world frame, in the hand's fingertip order; None:
    estimated by the loop's model of the scene from the measured state."""


@dataclasses.dataclass
class Reading:
    """What the loop reads each tick."""

    time: float
    """The robot's clock [s]."""
    hands: dict[str, HandReading]
    """Side -> its hand's state."""
    obj_pos: np.ndarray
    """(3,) object position [m] (e.g. from a pose tracker such as FoundationPose)."""
    obj_quat: np.ndarray
    """(4,) object orientation, w x y z."""
    obj_vel: np.ndarray | None = None
    """(6,) object linear [m/s] and angular [rad/s] velocity, world frame; None: differentiated."""


class Robot(abc.ABC):
    """What the runtime loop drives."""

    @abc.abstractmethod
    def read(self) -> Reading:
        """The current measured state."""

    @abc.abstractmethod
    def send(self, targets: dict[str, np.ndarray]) -> None:
        """Command side -> actuator targets (nu_hand,) (hand-model actuator order)."""

    def stop(self, reason: str) -> None:  # noqa: B027  (optional hook)
        """Emergency stop (a detected failure or fault): hold or go limp, as the platform does it."""


class SimRobot(Robot):
    """The task's simulation as the robot: `send` holds the targets for one control period (the task's
    control step) and steps physics. `velocities=False` reports poses only, as a pose tracker would."""

    def __init__(self, task: Task, velocities: bool = True, nthread: int = 1) -> None:
        self.task = task
        self.backend = CpuBackend(task.scene, 1, nthread=nthread)
        self.velocities = velocities
        scene = task.scene
        self._dofs = hand_dofs(scene)
        self._acts = hand_actuators(scene)
        self._ctrl = torch.zeros((1, scene.model.nu), dtype=torch.float32)
        self._obj_dof = scene.object_dof
        self.stopped: str | None = None
        self.sent = 0

    def reset(self, state: np.ndarray | torch.Tensor) -> None:
        """Start from a full-physics state (nstate,) (e.g. the expert's frame 0)."""
        self.backend.reset(torch.zeros(1, dtype=torch.long), torch.as_tensor(state, dtype=torch.float64)[None])
        self.stopped, self.sent = None, 0

    def state(self) -> np.ndarray:
        """The simulator's full-physics state (nstate,)."""
        return self.backend.get_state()[0].numpy()

    def read(self) -> Reading:
        scene, lay = self.task.scene, self.backend.state_layout
        s = self.state()
        q, v = s[lay.qpos], s[lay.qvel]
        hands = {
            side: HandReading(q[adr].copy(), v[self._dofs[side]].copy() if self.velocities else None)
            for side, adr in scene.hand_qpos.items()
        }
        a = scene.object_qpos
        obj_vel = None
        if self.velocities:
            obj_vel = free_joint_velocity(q[a + 3 : a + 7], v[self._obj_dof : self._obj_dof + 6])
        return Reading(float(s[lay.time]), hands, q[a : a + 3].copy(), q[a + 3 : a + 7].copy(), obj_vel)

    def send(self, targets: dict[str, np.ndarray]) -> None:
        for side, u in targets.items():
            self._ctrl[0, self._acts[side]] = torch.as_tensor(u, dtype=torch.float32)
        self.backend.set_ctrl(self._ctrl)
        self.backend.step()
        self.sent += 1

    def stop(self, reason: str) -> None:
        self.stopped = reason

    def close(self) -> None:
        self.backend.close()
