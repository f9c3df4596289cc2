"""Physics replay of an expert trajectory: the hand tracks the expert's wrist and joint targets, with
an optional share `beta` of the object support (`sim.support`). `beta = 0` is the paper's Retarget
baseline; `beta = 1` is the shadow engine's full support.

Step k (k = 0 .. T-2) starts at the expert's frame k (episode start: `expert_state` of frame 0), sets
the targets of frame k + 1 and the support towards the demo's object at frame k + 1, and runs one
control step; the object pose read afterwards is compared with frame k + 1.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import torch
from tqdm import tqdm

from unibyd.bench.metrics import Metrics, episode_success, orientation_error, position_error, summarise
from unibyd.human.kinematics import linear_velocity
from unibyd.human.objects import ObjectShape
from unibyd.retarget.expert import ExpertTrajectory
from unibyd.sim.backend import SimName, make_backend
from unibyd.sim.grip import GripConfig, grip_ctrl
from unibyd.sim.scene import Scene
from unibyd.sim.state import expert_state, hand_actuators
from unibyd.sim.support import ObjectTarget, SupportConfig

_TARGET = ("obj_pos", "obj_quat", "obj_linvel", "obj_angvel")


@dataclasses.dataclass
class ReplayResult:
    """One replayed episode: object and hand trajectories (K <= T-1 steps), errors and the verdict. A
    simulation that diverges ends the episode there (`diverged_at`), as a failure."""

    obj_pos: np.ndarray  # (T-1, 3) [m]
    obj_quat: np.ndarray  # (T-1, 4)
    qpos: np.ndarray  # (T-1, nq) scene qpos (for rendering)
    pe: np.ndarray  # (T-1,) [m] object position error against the demo
    oe: np.ndarray  # (T-1,) [rad]
    tip_force: dict[str, np.ndarray]  # side -> (T-1, F) fingertip contact force magnitude [N]
    diverged_at: int | None  # the step at which the simulation diverged (the episode ends), else None
    beta: float
    angle_error: np.ndarray | None = None  # (T-1,) [rad] an articulated object's |angle - the demo's|; else None

    @property
    def success(self) -> bool:
        return self.diverged_at is None and episode_success(self.pe, self.oe)

    @property
    def metrics(self) -> Metrics:
        if self.diverged_at is not None:  # a failed episode, whatever its steps so far
            return summarise([(np.array([np.inf]), np.array([np.inf]))])
        return summarise([(self.pe, self.oe)])


def expert_ctrl(
    scene: Scene,
    expert: ExpertTrajectory,
    shape: ObjectShape | None = None,
    grip: GripConfig = GripConfig(),
    frames: np.ndarray | None = None,
) -> np.ndarray:
    """The expert's actuator targets in the scene's actuator order, (T, nu), or (K, nu) at `frames`
    only (the grip preload is then computed for those frames alone); with `shape`, the touching
    fingers squeeze as `grip` says (`sim.grip`)."""
    idx = np.arange(expert.num_steps) if frames is None else np.asarray(frames, dtype=np.int64)
    ctrl = np.zeros((len(idx), scene.model.nu))
    for side, ids in hand_actuators(scene).items():
        eh = expert.hand(side)
        if shape is None:
            ctrl[:, ids] = eh.ctrl[idx]
            continue
        at = dataclasses.replace(
            eh,
            **{
                f.name: getattr(eh, f.name)[idx]
                for f in dataclasses.fields(eh)
                if isinstance(getattr(eh, f.name), np.ndarray)
            },
        )
        ctrl[:, ids] = grip_ctrl(scene.hands[side], at, shape, expert.obj_pos[idx], expert.obj_quat[idx], grip)
    return ctrl


def replay(
    scene: Scene,
    expert: ExpertTrajectory,
    beta: float = 0.0,
    support: SupportConfig = SupportConfig(),
    sim: SimName = "cpu",
    shape: ObjectShape | None = None,
    grip: GripConfig = GripConfig(),
    progress: bool = False,
) -> ReplayResult:
    """Replay `expert` in `scene` (built with a PhysicsConfig whose control rate is the expert's);
    with the object's `shape`, the touching fingers squeeze as `grip` says."""
    assert scene.physics is not None
    if abs(scene.physics.control_hz - expert.fps) > 1e-6:
        raise ValueError(f"the scene runs at {scene.physics.control_hz} Hz but the expert at {expert.fps} Hz")
    backend = make_backend(scene, 1, sim, nthread=1, support=support)
    backend.reset(np.zeros(1, dtype=np.int64), expert_state(scene, expert, 0)[None])
    ctrl = expert_ctrl(scene, expert, shape, grip)
    target = {k: torch.as_tensor(getattr(expert, k)) for k in _TARGET}
    hinged = expert.obj_angle is not None and scene.hinge_qpos >= 0
    angle = angle_rate = None
    if hinged and expert.obj_angle is not None:
        angle = torch.as_tensor(expert.obj_angle)
        angle_rate = torch.as_tensor(linear_velocity(expert.obj_angle, expert.fps))
    ten = backend.tensors
    steps = expert.num_steps - 1
    obj_pos, obj_quat, qpos = np.zeros((steps, 3)), np.zeros((steps, 4)), np.zeros((steps, scene.model.nq))
    forces = {side: np.zeros((steps, len(h.fingertip_roles))) for side, h in scene.hands.items()}
    qslice = backend.state_layout.qpos
    diverged_at, done = None, steps
    for k in tqdm(range(steps), desc="replay", disable=not progress, leave=False):
        backend.set_ctrl(ctrl[k + 1][None])
        if beta > 0:
            at = slice(k + 1, k + 2)
            pos, quat, linvel, angvel = (target[key][at] for key in _TARGET)
            goal = ObjectTarget(
                pos, quat, linvel, angvel,
                None if angle is None else angle[at], None if angle_rate is None else angle_rate[at],
            )  # fmt: skip
            backend.set_object_support(goal, beta)
        if bool(backend.step()[0]):
            diverged_at, done = k, k
            break
        obj_pos[k], obj_quat[k] = ten.obj_pos[0].numpy(), ten.obj_quat[0].numpy()
        qpos[k] = backend.get_state()[0, qslice].numpy()
        for side, h in ten.hands.items():
            forces[side][k] = h.fingertip_force[0].norm(dim=-1).numpy()
    pe = position_error(obj_pos[:done], expert.obj_pos[1 : done + 1])
    oe = orientation_error(obj_quat[:done], expert.obj_quat[1 : done + 1])
    forces = {side: f[:done] for side, f in forces.items()}
    angle_error = None
    if hinged and expert.obj_angle is not None:
        angle_error = np.abs(qpos[:done, scene.hinge_qpos] - expert.obj_angle[1 : done + 1])
    return ReplayResult(obj_pos[:done], obj_quat[:done], qpos[:done], pe, oe, forces, diverged_at, beta, angle_error)
