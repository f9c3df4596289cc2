"""Exact physics states of a scene, and the state of a scene at a frame of an expert trajectory.

A state is MuJoCo's `mjSTATE_FULLPHYSICS` vector (`mj_getState`): time, qpos, qvel, act, then the
rest of the full physics state, (nstate,) float64. Restoring it with `mj_setState` and stepping with
the same controls reproduces a trajectory bit for bit (the backends start every control step with a
zero solver warm-start, so nothing outside the vector carries over).
"""

from __future__ import annotations

import dataclasses

import mujoco
import numpy as np

from unibyd.retarget.expert import ExpertTrajectory
from unibyd.sim.scene import Scene

FULLPHYSICS = int(mujoco.mjtState.mjSTATE_FULLPHYSICS)


@dataclasses.dataclass(frozen=True)
class StateLayout:
    """Offsets of the parts of a full-physics state vector."""

    nstate: int
    time: int
    qpos: slice
    qvel: slice

    @classmethod
    def of(cls, model: mujoco.MjModel) -> StateLayout:
        nstate = mujoco.mj_stateSize(model, FULLPHYSICS)
        t = mujoco.mj_stateSize(model, int(mujoco.mjtState.mjSTATE_TIME))
        return cls(nstate, 0, slice(t, t + model.nq), slice(t + model.nq, t + model.nq + model.nv))


def default_state(model: mujoco.MjModel) -> np.ndarray:
    """The state of a fresh `MjData` (qpos0, at rest, time 0), (nstate,)."""
    data = mujoco.MjData(model)
    out = np.empty(mujoco.mj_stateSize(model, FULLPHYSICS))
    mujoco.mj_getState(model, data, out, FULLPHYSICS)
    return out


def _velocity(x: np.ndarray, dt: float, t: int) -> np.ndarray:
    """Finite-difference rate of `x` (T, ...) at frame t (central inside, one-sided at the ends)."""
    if len(x) < 2:
        return np.zeros_like(x[0])
    lo, hi = max(t - 1, 0), min(t + 1, len(x) - 1)
    return (x[hi] - x[lo]) / ((hi - lo) * dt)


def expert_state(scene: Scene, expert: ExpertTrajectory, t: int) -> np.ndarray:
    """The scene posed and moving as the expert at frame `t`: hand joints and their rates from the
    expert's qpos, object pose and velocities (and an articulated object's joint angle and its rate)
    from the demo. (nstate,)"""
    model = scene.model
    data = mujoco.MjData(model)
    dt = 1.0 / expert.fps
    for side, adr in scene.hand_qpos.items():
        q = expert.hand(side).qpos
        data.qpos[adr] = q[t]
        data.qvel[hand_dofs(scene)[side]] = _velocity(q, dt, t)
    if scene.object_qpos >= 0:
        a = scene.object_qpos
        data.qpos[a : a + 3] = expert.obj_pos[t]
        data.qpos[a + 3 : a + 7] = expert.obj_quat[t]
        dof = scene.object_dof
        data.qvel[dof : dof + 6] = free_joint_qvel(expert.obj_quat[t], expert.obj_linvel[t], expert.obj_angvel[t])
    if scene.hinge_qpos >= 0 and expert.obj_angle is not None:
        data.qpos[scene.hinge_qpos] = expert.obj_angle[t]
        data.qvel[scene.hinge_dof] = _velocity(expert.obj_angle, dt, t)
    out = np.empty(mujoco.mj_stateSize(model, FULLPHYSICS))
    mujoco.mj_getState(model, data, out, FULLPHYSICS)
    return out


def free_joint_qvel(quat: np.ndarray, linvel: np.ndarray, angvel: np.ndarray) -> np.ndarray:
    """(6,) free-joint qvel of a body at orientation `quat` (4,) (w, x, y, z) moving at `linvel` (3,)
    [m/s] and spinning at `angvel` (3,) [rad/s], both world frame: MuJoCo's free joint holds the spin
    in the body frame."""
    rot = np.empty(9)
    mujoco.mju_quat2Mat(rot, np.asarray(quat, dtype=np.float64) / np.linalg.norm(quat))
    return np.concatenate([linvel, rot.reshape(3, 3).T @ np.asarray(angvel, dtype=np.float64)])


def free_joint_velocity(quat: np.ndarray, qvel: np.ndarray) -> np.ndarray:
    """(6,) world-frame linear [m/s] and angular [rad/s] velocity from a free joint's qvel (6,) at
    orientation `quat` (4,): the inverse of `free_joint_qvel`."""
    rot = np.empty(9)
    mujoco.mju_quat2Mat(rot, np.asarray(quat, dtype=np.float64) / np.linalg.norm(quat))
    return np.concatenate([qvel[:3], rot.reshape(3, 3) @ np.asarray(qvel[3:6], dtype=np.float64)])


def hand_dofs(scene: Scene) -> dict[str, np.ndarray]:
    """Side -> scene dof addresses of the hand's joints, in the hand model's qpos order (all its joints
    are 1-dof hinges or slides)."""
    joint_of = {int(model_adr): j for j, model_adr in enumerate(scene.model.jnt_qposadr)}
    return {side: scene.model.jnt_dofadr[[joint_of[int(a)] for a in adr]] for side, adr in scene.hand_qpos.items()}


def _actuators(scene: Scene, side: str) -> np.ndarray:
    """Scene actuator ids of a hand's actuators, in the hand model's order, (nu_hand,)."""
    hand = scene.hands[side]
    return np.array([scene.model.actuator(f"{side}/{hand.model.actuator(a).name}").id for a in range(hand.model.nu)])


def hand_actuators(scene: Scene) -> dict[str, np.ndarray]:
    """Side -> scene actuator ids of that hand, in the hand model's actuator order."""
    return {side: _actuators(scene, side) for side in scene.hands}
