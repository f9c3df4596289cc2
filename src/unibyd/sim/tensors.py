"""`SimTensors`: every task quantity of a batch of envs as torch tensors (N, ...), float32, views into
one preallocated buffer that a backend refills after each step with two vectorised gathers (one from
the state vectors, one from `sensordata`).

What is where comes from the scene alone (`TensorLayout.of`), so every backend fills the same layout.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import torch

from unibyd.sim.scene import Scene
from unibyd.sim.state import StateLayout, hand_dofs


@dataclasses.dataclass
class HandTensors:
    """One hand of the batch. Positions [m], quaternions w x y z, velocities [m/s] / [rad/s], world frame."""

    side: str
    wrist_pos: torch.Tensor  # (N, 3) root body position
    wrist_quat: torch.Tensor  # (N, 4)
    wrist_linvel: torch.Tensor  # (N, 3)
    wrist_angvel: torch.Tensor  # (N, 3)
    wrist_qpos: torch.Tensor  # (N, 6) the six wrist joints (tx, ty, tz [m], rx, ry, rz [rad])
    wrist_qvel: torch.Tensor  # (N, 6)
    wrist_torque: torch.Tensor  # (N, 6) actuator forces on the wrist joints [N] / [N m]
    joint_pos: torch.Tensor  # (N, J) finger joints [rad] / [m], hand-model qpos order after the wrist
    joint_vel: torch.Tensor  # (N, J)
    joint_torque: torch.Tensor  # (N, J) actuator force on each finger joint [N m] / [N]
    fingertip_pos: torch.Tensor  # (N, F, 3) in `fingertip_roles` order
    fingertip_force: torch.Tensor  # (N, F, 3) net contact force between fingertip link and object [N]
    fingertip_contacts: torch.Tensor  # (N, F) number of fingertip-object contacts
    object_contacts: torch.Tensor  # (N,) number of hand-object contacts
    finger_contacts: torch.Tensor  # (N, F) number of contacts of any link of each finger with the object
    tiplink_pos: torch.Tensor  # (N, F, 3) body frame of each fingertip's link
    tiplink_quat: torch.Tensor  # (N, F, 4)

    def contact_regions(self, near: torch.Tensor | None = None) -> torch.Tensor:
        """(N,) long: how many regions of the hand touch the object, each finger (any of its links)
        and the palm (every other link) counting once, however many contact points it has; with
        `near` (N, F) bool, a finger whose flag is set counts as well (its fingertip link is within a
        distance of the object, `mdp.proximity`)."""
        fingers = self.finger_contacts.sum(-1)
        touching = self.finger_contacts > 0
        if near is not None:
            touching = touching | near
        return touching.sum(-1) + (self.object_contacts > fingers)

    def rows(self, idx: torch.Tensor) -> HandTensors:
        """The envs `idx` (K,) only (copies)."""
        return HandTensors(self.side, *(getattr(self, f.name)[idx] for f in dataclasses.fields(self)[1:]))


@dataclasses.dataclass
class SimTensors:
    """All task tensors of N envs: one `HandTensors` per hand side, the object, and time [s]."""

    time: torch.Tensor  # (N,)
    hands: dict[str, HandTensors]
    obj_pos: torch.Tensor  # (N, 3) object body frame origin
    obj_quat: torch.Tensor  # (N, 4)
    obj_linvel: torch.Tensor  # (N, 3)
    obj_angvel: torch.Tensor  # (N, 3)

    def rows(self, idx: torch.Tensor) -> SimTensors:
        """The envs `idx` (K,) only (copies)."""
        return SimTensors(
            self.time[idx], {s: h.rows(idx) for s, h in self.hands.items()},
            self.obj_pos[idx], self.obj_quat[idx], self.obj_linvel[idx], self.obj_angvel[idx],
        )  # fmt: skip


@dataclasses.dataclass(frozen=True)
class TensorLayout:
    """Which state / sensordata entries fill which buffer columns: the buffer is
    `[state[:, state_src] | sensordata[:, sensor_src]]`."""

    state_src: np.ndarray  # (Ks,) indices into a full-physics state vector
    sensor_src: np.ndarray  # (Kd,) indices into sensordata
    columns: dict[str, tuple[int, int]]  # field name -> (start, stop) in the buffer

    @property
    def width(self) -> int:
        return len(self.state_src) + len(self.sensor_src)

    @classmethod
    def of(cls, scene: Scene) -> TensorLayout:
        if scene.sensors is None:
            raise ValueError("the scene was built without a PhysicsConfig, so it has no task sensors")
        st = StateLayout.of(scene.model)
        qpos0, qvel0 = st.qpos.start, st.qvel.start
        state_parts: list[tuple[str, np.ndarray]] = [("time", np.array([st.time]))]
        dofs = hand_dofs(scene)
        for side, adr in scene.hand_qpos.items():
            state_parts += [
                (f"{side}/wrist_qpos", qpos0 + adr[:6]), (f"{side}/joint_pos", qpos0 + adr[6:]),
                (f"{side}/wrist_qvel", qvel0 + dofs[side][:6]), (f"{side}/joint_vel", qvel0 + dofs[side][6:]),
            ]  # fmt: skip
        sm = scene.sensors
        sensor_parts: list[tuple[str, np.ndarray]] = []
        for side, hand in scene.hands.items():
            roles = hand.fingertip_roles
            joints = [hand.model.joint(j).name for j in range(hand.model.njnt)]
            torques = sm.columns(*(f"{side}/torque_{j}" for j in joints))
            sensor_parts += [
                (f"{side}/wrist_{k}", sm.columns(f"{side}/wrist_{k}")) for k in ("pos", "quat", "linvel", "angvel")
            ]
            sensor_parts += [
                (f"{side}/wrist_torque", torques[:6]), (f"{side}/joint_torque", torques[6:]),
                (f"{side}/fingertip_pos", sm.columns(*(f"{side}/tip_{r}" for r in roles))),
            ]  # fmt: skip
            if scene.object_qpos >= 0:
                force = np.stack([sm.columns(f"{side}/tipforce_{r}") for r in roles])  # (F, 4): found, force
                sensor_parts += [
                    (f"{side}/fingertip_force", force[:, 1:].ravel()), (f"{side}/fingertip_contacts", force[:, 0]),
                    (f"{side}/object_contacts", sm.columns(f"{side}/touch")),
                    (f"{side}/finger_contacts", sm.columns(*(f"{side}/fingercontact_{r}" for r in roles))),
                    (f"{side}/tiplink_pos", sm.columns(*(f"{side}/tiplink_{r}_pos" for r in roles))),
                    (f"{side}/tiplink_quat", sm.columns(*(f"{side}/tiplink_{r}_quat" for r in roles))),
                ]  # fmt: skip
        if scene.object_qpos >= 0:
            sensor_parts += [(f"obj_{k}", sm.columns(f"object_{k}")) for k in ("pos", "quat", "linvel", "angvel")]
        columns: dict[str, tuple[int, int]] = {}
        start = 0
        for name, idx in state_parts + sensor_parts:
            columns[name] = (start, start + len(idx))
            start += len(idx)
        return cls(
            np.concatenate([i for _, i in state_parts]).astype(np.int64),
            np.concatenate([i for _, i in sensor_parts]).astype(np.int64) if sensor_parts else np.zeros(0, np.int64),
            columns,
        )

    def views(self, buffer: torch.Tensor, scene: Scene) -> SimTensors:
        """`SimTensors` viewing `buffer` (N, width); fields of a scene without an object read zeros."""
        n = buffer.shape[0]

        def col(name: str, *shape: int) -> torch.Tensor:
            if name not in self.columns:
                return torch.zeros((n, *shape), dtype=buffer.dtype, device=buffer.device)
            a, b = self.columns[name]
            return buffer[:, a:b].unflatten(1, shape) if len(shape) > 1 else buffer[:, a:b]

        hands = {}
        for side, hand in scene.hands.items():
            nf, nj = len(hand.fingertip_roles), len(scene.hand_qpos[side]) - 6
            hands[side] = HandTensors(
                side, col(f"{side}/wrist_pos", 3), col(f"{side}/wrist_quat", 4), col(f"{side}/wrist_linvel", 3),
                col(f"{side}/wrist_angvel", 3), col(f"{side}/wrist_qpos", 6), col(f"{side}/wrist_qvel", 6),
                col(f"{side}/wrist_torque", 6), col(f"{side}/joint_pos", nj), col(f"{side}/joint_vel", nj),
                col(f"{side}/joint_torque", nj), col(f"{side}/fingertip_pos", nf, 3),
                col(f"{side}/fingertip_force", nf, 3), col(f"{side}/fingertip_contacts", nf),
                col(f"{side}/object_contacts", 1)[:, 0], col(f"{side}/finger_contacts", nf),
                col(f"{side}/tiplink_pos", nf, 3), col(f"{side}/tiplink_quat", nf, 4),
            )  # fmt: skip
        return SimTensors(
            col("time", 1)[:, 0],
            hands,
            col("obj_pos", 3),
            col("obj_quat", 4),
            col("obj_linvel", 3),
            col("obj_angvel", 3),
        )
