"""The shadow engine's object support: a PD wrench that pulls the object towards the demo's pose.

Paper, appendix "Hybrid Markov-based Shadow Engine": `F = Kp (g - o) + Kd (g_dot - o_dot)` with
`Kp_start = Kp_cfg m_obj / m_ref`, `Kd_start = Kd_cfg m_obj / m_ref` (`Kp_cfg = 10`, `Kd_cfg = 3`,
`m_ref = 0.03788` kg), both scaled by `beta` (1 -> 0 over training). Mass-normalised gains are
acceleration gains: `F = m (kp e_p + kd e_v)` with `kp = Kp_cfg / m_ref = 264 s^-2` and
`kd = Kd_cfg / m_ref = 79 s^-1`. The orientation analogue uses the same acceleration gains through the
object's inertia: `tau = I_world (kp e_rot + kd e_omega)`, `e_rot` the rotation vector from the
object's orientation to the target's.

Those gains do not carry an object's weight (a 1 cm sag gives 2.6 m/s^2 against 9.81 m/s^2 of
gravity), so by default the support also cancels gravity, `+ beta m g`, fading with the same `beta`:
at `beta = 1` the object floats on the PD, at `beta = 0` nothing acts.

Gains and where they are evaluated (measured on GRAB cubesmall_lift with the Shadow hand, full
support, `docs/sim.md`): at the paper's gains the fingers push the object 1.2 cm off the demo on
median (5 cm at worst); a PD computed once per control step (60 Hz) and held over the substeps goes
unstable at 40x those gains. `ObjectSupport` therefore evaluates the PD at every physics substep
from the state itself (the backends call it between substeps), where `Kp_cfg = 1000`, `Kd_cfg = 10`
(the defaults) are stable and keep the object 0.23 cm from the demo on average. The paper's values are
`SupportConfig.paper()`.
"""

from __future__ import annotations

import dataclasses

import mujoco
import numpy as np
import torch
from torch import Tensor

from unibyd.sim.quat import quat_conj, quat_mul, quat_to_matrix, quat_to_rotvec
from unibyd.sim.scene import Scene


@dataclasses.dataclass(frozen=True)
class SupportConfig:
    """Gains of the object support: this project's defaults (the `support_gains` extension, 100x
    and 3.3x the paper's; `SupportConfig.paper()` gives the paper's 10 and 3)."""

    kp_cfg: float = 1000.0
    """Baseline proportional gain [N/m] at the reference mass (the paper: 10; see the module docstring)."""
    kd_cfg: float = 10.0
    """Baseline derivative gain [N s/m] at the reference mass (the paper: 3)."""
    m_ref: float = 0.03788
    """Reference object mass [kg]."""
    rot_scale: float = 1.0
    """Factor on the rotational acceleration gains (1: the same as the translational ones)."""
    gravity_compensation: bool = True
    """Also cancel the object's weight, scaled by the same beta (not in the paper; see the docstring)."""
    implicit: bool = False
    """Evaluate the PD in its stable implicit form over each physics step (unconditionally stable,
    but softer: measured worse tracking than the explicit PD at these gains and 240 Hz)."""
    hinge_kp: float = 900.0
    """An articulated object's hinge: proportional acceleration gain [s^-2] (times the hinge's effective
    inertia). Not the object's: a hinge between two free parts of like mass (a laptop) went unstable
    at those (the angle spinning at 140 rad/s); critically damped with `hinge_kd`."""
    hinge_kd: float = 60.0
    """The hinge's derivative acceleration gain [s^-1] (`2 sqrt(hinge_kp)`: critically damped)."""
    max_force: float | None = None
    """Limit on the PD force's magnitude [N] before `beta` scales it (DexMachina's virtual controller:
    50 N); None: no limit. Gravity compensation is not limited."""

    @classmethod
    def paper(cls) -> SupportConfig:
        """The paper's gains (`Kp_cfg = 10`, `Kd_cfg = 3`), with gravity compensation (itself an
        extension, `gravity_compensation`)."""
        return cls(kp_cfg=10.0, kd_cfg=3.0)


@dataclasses.dataclass(frozen=True)
class ObjectTarget:
    """Where the support pulls the object, (N, ...) world frame: position [m], orientation (w x y z),
    linear [m/s] and angular [rad/s] velocity; for an articulated object also its joint angle (N,)
    [rad] and rate (N,) [rad/s] (None: the hinge is not driven)."""

    pos: Tensor
    quat: Tensor
    linvel: Tensor
    angvel: Tensor
    angle: Tensor | None = None
    angle_vel: Tensor | None = None

    @classmethod
    def at_rest(cls, pos: Tensor, quat: Tensor) -> ObjectTarget:
        return cls(pos, quat, torch.zeros_like(pos), torch.zeros_like(pos))

    def to(self, **kwargs) -> ObjectTarget:
        """Every tensor `.to(**kwargs)` (a dtype, a device); None stays None."""

        def move(x: Tensor) -> Tensor:
            return torch.as_tensor(x).to(**kwargs)

        return ObjectTarget(
            move(self.pos), move(self.quat), move(self.linvel), move(self.angvel),
            None if self.angle is None else move(self.angle), None if self.angle_vel is None else move(self.angle_vel),
        )  # fmt: skip


FRICTION_BAND = 0.02
"""Angle error [rad] over which the support's push through the hinge's dry friction fades to zero."""


@dataclasses.dataclass(frozen=True)
class HingeInertia:
    """An articulated object's moving part, as the support drives its hinge (`hinge_wrench`)."""

    body: int
    """Its body id (the base's id + 1)."""
    mass: float
    """Its mass [kg]."""
    inertia: float
    """The hinge's effective inertia [kg m^2]: the torque pair's acceleration of the angle is torque / this
    (the base turns too), below the part's own inertia about the axis."""
    axis: np.ndarray
    """The hinge's axis (3,) in the base body's frame (the same at every angle)."""
    own_inertia: float = 0.0
    """The part's own moment of inertia about the axis [kg m^2]."""
    damping: float = 0.0
    """The hinge's passive damping [N m s/rad] (the support cancels it, as it cancels the weight)."""
    friction: float = 0.0
    """The hinge's dry friction [N m] (the support pushes through it toward the target)."""

    @classmethod
    def of(cls, scene: Scene) -> HingeInertia | None:
        """The scene's articulated part; None for a rigid object."""
        if scene.hinge_qpos < 0:
            return None
        m = scene.model
        j = int(np.flatnonzero(m.jnt_qposadr == scene.hinge_qpos)[0])
        b = int(m.jnt_bodyid[j])
        if b != scene.object_body + 1:
            raise ValueError(f"the hinge's body {b} does not follow the object's body {scene.object_body}")
        axis = np.asarray(m.jnt_axis[j], dtype=np.float64)  # the part's frame
        rot = np.empty(9)
        mujoco.mju_quat2Mat(rot, m.body_iquat[b])
        principal = rot.reshape(3, 3).T @ axis
        arm = m.body_ipos[b] - m.jnt_pos[j]  # from the axis' point to the centre of mass
        arm = arm - (arm @ axis) * axis
        own = float(principal @ (m.body_inertia[b] * principal) + m.body_mass[b] * (arm @ arm))
        # the hinge's effective inertia: the base is free, so a torque pair turns both parts (ARCTIC's
        # laptop: 0.85 of the screen's own inertia), 1 / (M^-1)_hh at the model's qpos0
        data = mujoco.MjData(m)
        mujoco.mj_forward(m, data)
        unit = np.zeros(m.nv)
        unit[scene.hinge_dof] = 1.0
        solved = np.zeros(m.nv)
        mujoco.mj_solveM(m, data, solved.reshape(1, -1), unit.reshape(1, -1))
        inertia = float(1.0 / solved[scene.hinge_dof])
        mujoco.mju_quat2Mat(rot, m.body_quat[b])  # the part's frame in the base's (angle 0)
        h = scene.hinge_dof
        damping, friction = float(m.dof_damping[h]), float(m.dof_frictionloss[h])
        return cls(b, float(m.body_mass[b]), inertia, rot.reshape(3, 3) @ axis, own, damping, friction)


def hinge_wrench(
    beta: Tensor, base_quat: Tensor, angle: Tensor, angle_vel: Tensor, target_angle: Tensor, target_angle_vel: Tensor,
    hinge: HingeInertia, cfg: SupportConfig, gravity: float = 9.81, dt: float = 0.0,
) -> Tensor:  # fmt: skip
    """World wrench (N, 6) on the moving part: `beta m g` up (its weight, with `gravity_compensation`)
    and the hinge's PD torque `beta I (kp e + kd de)` about the world axis, `e` the angle error [rad]
    (`SupportConfig.hinge_kp`, `hinge_kd`; `I` the hinge's effective inertia, `HingeInertia.inertia`),
    plus `beta (c w + f tanh(e / FRICTION_BAND))`: its damping `c` and friction `f` cancelled.
    The base takes the torque's reaction (`ObjectSupport.wrench`), so the pair moves the hinge only.
    `beta` (N, 1)."""
    on = {"dtype": base_quat.dtype, "device": base_quat.device}
    kp, kd = beta * cfg.hinge_kp, beta * cfg.hinge_kd
    e = (target_angle - angle).unsqueeze(-1)
    acc = _spd(e, (target_angle_vel - angle_vel).unsqueeze(-1), kp, kd, dt)
    # the hinge's passive resistance cancelled (a ketchup cap's damping is 50 times its PD torque)
    passive = beta * (hinge.damping * angle_vel.unsqueeze(-1) + hinge.friction * torch.tanh(e / FRICTION_BAND))
    axis = (quat_to_matrix(base_quat) @ torch.as_tensor(hinge.axis, **on)).reshape(-1, 3)
    force = torch.zeros_like(axis)
    if cfg.gravity_compensation:
        force = force + beta * torch.tensor([0.0, 0.0, hinge.mass * gravity], **on)
    return torch.cat([force, (hinge.inertia * acc + passive) * axis], dim=-1)


@dataclasses.dataclass(frozen=True)
class ObjectInertia:
    """Mass [kg], principal inertia (3,) [kg m^2] and the principal frame in the body frame (w x y z)."""

    mass: float
    inertia: np.ndarray
    iquat: np.ndarray

    @classmethod
    def of(cls, scene: Scene) -> ObjectInertia:
        b = scene.object_body
        if b < 0:
            raise ValueError("the scene has no object")
        m = scene.model
        return cls(float(m.body_mass[b]), m.body_inertia[b].copy(), m.body_iquat[b].copy())


def _spd(e: Tensor, de: Tensor, kp: Tensor, kd: Tensor, dt: float) -> Tensor:
    """Stable-PD acceleration (Tan et al. 2011): the PD evaluated at the end of the step, implicitly,
    `a = (kp (e + dt de) + kd de) / (1 + kd dt + kp dt^2)`; the plain PD `kp e + kd de` at `dt = 0`."""
    return (kp * (e + dt * de) + kd * de) / (1.0 + kd * dt + kp * dt * dt)


def support_wrench(
    beta: Tensor | float,
    pos: Tensor, quat: Tensor, linvel: Tensor, angvel: Tensor,
    target_pos: Tensor, target_quat: Tensor, target_linvel: Tensor, target_angvel: Tensor,
    inertia: ObjectInertia, cfg: SupportConfig = SupportConfig(), gravity: float = 9.81, dt: float = 0.0,
) -> Tensor:  # fmt: skip
    """World wrench (N, 6): force [N], torque [N m] on the object's centre of mass. Object and target
    poses (N, 3) [m], (N, 4), velocities (N, 3) [m/s], [rad/s] world frame; `beta` scalar or (N,);
    `dt` [s] > 0: the stable (implicit) form for a PD applied over physics steps of `dt`. Computed on
    the device of `pos`, where every tensor argument must be."""
    on = {"dtype": pos.dtype, "device": pos.device}  # the states' device: a GPU's under the Warp backend
    beta_t = torch.as_tensor(beta, **on).reshape(-1, 1)
    kp, kd = beta_t * (cfg.kp_cfg / cfg.m_ref), beta_t * (cfg.kd_cfg / cfg.m_ref)
    force = inertia.mass * _spd(target_pos - pos, target_linvel - linvel, kp, kd, dt)
    if cfg.max_force is not None:  # the limit applies to the full-gain force, then beta scales it
        full = force / beta_t.clamp(min=1e-12)
        scale = (cfg.max_force / full.norm(dim=-1, keepdim=True).clamp(min=1e-12)).clamp(max=1.0)
        force = force * scale
    if cfg.gravity_compensation:
        force = force + beta_t * torch.tensor([0.0, 0.0, inertia.mass * gravity], **on)
    e_rot = quat_to_rotvec(quat_mul(target_quat, quat_conj(quat)))
    acc = _spd(e_rot, target_angvel - angvel, cfg.rot_scale * kp, cfg.rot_scale * kd, dt)
    iq = torch.as_tensor(inertia.iquat, **on).expand_as(quat)
    rot = quat_to_matrix(quat_mul(quat, iq))  # principal frame -> world
    diag = torch.as_tensor(inertia.inertia, **on)
    torque = rot @ (diag * (rot.transpose(-1, -2) @ acc.unsqueeze(-1)).squeeze(-1)).unsqueeze(-1)
    return torch.cat([force, torque.squeeze(-1)], dim=-1)


class ObjectSupport:
    """The support wrench of N envs computed from their full-physics state vectors (float64)."""

    def __init__(self, scene: Scene, cfg: SupportConfig = SupportConfig()) -> None:
        from unibyd.sim.state import StateLayout

        if scene.object_qpos < 0:
            raise ValueError("the scene has no object to support")
        lay = StateLayout.of(scene.model)
        dof = scene.object_dof
        self.pos = slice(lay.qpos.start + scene.object_qpos, lay.qpos.start + scene.object_qpos + 3)
        self.quat = slice(self.pos.stop, self.pos.stop + 4)
        self.linvel = slice(lay.qvel.start + dof, lay.qvel.start + dof + 3)
        self.angvel = slice(self.linvel.stop, self.linvel.stop + 3)
        self.inertia = ObjectInertia.of(scene)
        self.cfg = cfg
        self.gravity = float(-scene.model.opt.gravity[2])
        self.dt = float(scene.model.opt.timestep) if cfg.implicit else 0.0
        self.hinge = HingeInertia.of(scene)
        self.angle = lay.qpos.start + scene.hinge_qpos
        self.angle_vel = lay.qvel.start + scene.hinge_dof
        self.hinge_dt = float(scene.model.opt.timestep)
        """The hinge's PD is always the stable (implicit) form: a lid's inertia is small, and the explicit PD at
        the support's gains diverged on ARCTIC s1/box_use_01 (step 141) where the hinge has no damping."""
        self._idle_hinge = None if self.hinge is None else dataclasses.replace(self.hinge, damping=0.0, friction=0.0)
        self.bodies = 1 if self.hinge is None else 2
        """Bodies the wrench acts on: the object's, and an articulated object's moving part (the next body)."""

    def hinge_for(self, target: ObjectTarget) -> HingeInertia:
        """The hinge as `target` drives it: without a target angle only the moving part's weight is carried
        (the PD error is zero and nothing cancels the hinge's damping or friction)."""
        assert self.hinge is not None and self._idle_hinge is not None
        return self.hinge if target.angle is not None else self._idle_hinge

    def wrench(self, state: Tensor, target: ObjectTarget, beta: Tensor | float) -> Tensor:
        """(N, 6 `bodies`) world force [N] and torque [N m] at the centre of mass of the object's body (and
        of its moving part, driven to `target.angle` when it has one), from states (N, nstate)."""
        quat = state[:, self.quat]
        angvel = (quat_to_matrix(quat) @ state[:, self.angvel].unsqueeze(-1)).squeeze(-1)  # free joint: body frame
        base = support_wrench(
            beta, state[:, self.pos], quat, state[:, self.linvel], angvel,
            target.pos, target.quat, target.linvel, target.angvel, self.inertia, self.cfg, self.gravity, self.dt,
        )  # fmt: skip
        if self.hinge is None:
            return base
        beta_t = torch.as_tensor(beta, dtype=quat.dtype, device=quat.device).reshape(-1, 1).expand(len(quat), 1)
        angle, rate = state[:, self.angle], state[:, self.angle_vel]
        goal = angle if target.angle is None else target.angle.expand_as(angle)
        goal_rate = rate if target.angle is None or target.angle_vel is None else target.angle_vel.expand_as(rate)
        hinge = self.hinge_for(target)
        part = hinge_wrench(beta_t, quat, angle, rate, goal, goal_rate, hinge, self.cfg, self.gravity, self.hinge_dt)
        base = torch.cat([base[:, :3], base[:, 3:] - part[:, 3:]], dim=-1)
        return torch.cat([base, part], dim=-1)
