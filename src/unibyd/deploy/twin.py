"""The loop's model of the scene: a measured state (`robot.Reading`) posed in the task's MuJoCo
scene gives the policy's observation exactly as training computed it, the contacts that observation
holds (fingertip forces and touches, estimated from the model unless the robot measures them), and
the penetrations the safety checks read.

Posing is one `mj_forward` at the measured state with the last targets as controls and a zero solver
warm-start, then the same gathers as the CPU backend (`sim.tensors.TensorLayout`); at a state the
simulator was reset to, the observation equals the training environment's bit for bit. Velocities the
robot does not report are differentiated: joints and object position by backward differences over the
readings' clock, the object's spin from the relative rotation of consecutive orientations.
"""

from __future__ import annotations

import mujoco
import numpy as np
import torch

from unibyd.deploy.robot import Reading
from unibyd.mdp.observations import ObsBuilder, ObsConfig
from unibyd.mdp.task import Task
from unibyd.sim.quat import quat_conj, quat_mul, quat_to_rotvec
from unibyd.sim.state import FULLPHYSICS, StateLayout, free_joint_qvel, hand_dofs
from unibyd.sim.tensors import SimTensors, TensorLayout


def _t(x: np.ndarray) -> torch.Tensor:
    return torch.as_tensor(np.asarray(x, dtype=np.float64))


class Twin:
    """Observations (1, O) and contact checks of one task's scene at measured states."""

    def __init__(self, task: Task, obs: ObsConfig) -> None:
        scene = task.scene
        self.task, self.scene, self.model = task, scene, scene.model
        self.data = mujoco.MjData(self.model)
        self.state_layout = StateLayout.of(self.model)
        self.layout = TensorLayout.of(scene)
        self.builder = ObsBuilder(scene, task.targets, obs)
        self._buffer = torch.zeros((1, self.layout.width), dtype=torch.float32)
        self.tensors: SimTensors = self.layout.views(self._buffer, scene)
        self._dofs = hand_dofs(scene)
        self._obj_dof = scene.object_dof
        self._state = np.empty(self.state_layout.nstate)
        self._previous: Reading | None = None

    def reset(self) -> None:
        """Forget the previous reading (a new trial: nothing to differentiate against)."""
        self._previous = None

    def _rates(self, reading: Reading) -> tuple[dict[str, np.ndarray], np.ndarray]:
        """Hand joint velocities per side and the object's (6,) world velocity, measured or differentiated."""
        prev = self._previous
        dt = reading.time - prev.time if prev is not None else 0.0
        qvel = {}
        for side, h in reading.hands.items():
            if h.qvel is not None:
                qvel[side] = np.asarray(h.qvel, dtype=np.float64)
            elif prev is not None and dt > 0:
                qvel[side] = (np.asarray(h.qpos) - prev.hands[side].qpos) / dt
            else:
                qvel[side] = np.zeros(len(h.qpos))
        if reading.obj_vel is not None:
            obj_vel = np.asarray(reading.obj_vel, dtype=np.float64)
        elif prev is not None and dt > 0:
            turn = quat_mul(_t(reading.obj_quat)[None], quat_conj(_t(prev.obj_quat)[None]))
            spin = quat_to_rotvec(turn)[0].numpy() / dt
            obj_vel = np.concatenate([(np.asarray(reading.obj_pos) - prev.obj_pos) / dt, spin])
        else:
            obj_vel = np.zeros(6)
        return qvel, obj_vel

    def pose(self, reading: Reading, ctrl: np.ndarray | None = None) -> np.ndarray:
        """Pose the scene at `reading` (controls `ctrl` (nu,), default zeros) and run `mj_forward`;
        returns the full-physics state (nstate,). Updates `tensors`."""
        m, d, scene = self.model, self.data, self.scene
        qvel, obj_vel = self._rates(reading)
        mujoco.mj_resetData(m, d)
        d.time = reading.time
        for side, h in reading.hands.items():
            d.qpos[scene.hand_qpos[side]] = h.qpos
            d.qvel[self._dofs[side]] = qvel[side]
        a, dof = scene.object_qpos, self._obj_dof
        quat = np.asarray(reading.obj_quat, dtype=np.float64)
        d.qpos[a : a + 3], d.qpos[a + 3 : a + 7] = reading.obj_pos, quat / np.linalg.norm(quat)
        d.qvel[dof : dof + 6] = free_joint_qvel(d.qpos[a + 3 : a + 7], obj_vel[:3], obj_vel[3:])
        if ctrl is not None:
            d.ctrl[:] = ctrl
        mujoco.mj_forward(m, d)
        mujoco.mj_getState(m, d, self._state, FULLPHYSICS)
        lay = self.layout
        ks = len(lay.state_src)
        self._buffer[0, :ks] = torch.from_numpy(self._state[lay.state_src])
        self._buffer[0, ks:] = torch.from_numpy(d.sensordata[lay.sensor_src])
        for side, h in reading.hands.items():
            if h.tip_force is not None:
                force = torch.as_tensor(np.asarray(h.tip_force), dtype=torch.float32)
                self.tensors.hands[side].fingertip_force[0] = force
                self.tensors.hands[side].fingertip_contacts[0] = (force.norm(dim=-1) > 0).float()
        self._previous = reading
        return self._state.copy()

    def observe(self, reading: Reading, frame: int, ctrl: np.ndarray | None = None) -> torch.Tensor:
        """The policy's observation (1, O) at `reading`, expert frame `frame` (see `pose`)."""
        self.pose(reading, ctrl)
        return self.builder(self.tensors, torch.tensor([frame]))

    def penetration(self) -> dict[str, tuple[float, float]]:
        """Side -> (deepest hand-object, hand-table) penetration [m] at the last posed state."""
        return self.scene.penetration(self.data)
