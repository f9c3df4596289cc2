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
    linear [m/s] and angular [rad/s] velocity."""

    pos: Tensor
    quat: Tensor
    linvel: Tensor
    angvel: Tensor

    @classmethod
    def at_rest(cls, pos: Tensor, quat: Tensor) -> ObjectTarget:
        return cls(pos, quat, torch.zeros_like(pos), torch.zeros_like(pos))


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

    def wrench(self, state: Tensor, target: ObjectTarget, beta: Tensor | float) -> Tensor:
        """(N, 6) world force [N] and torque [N m] at the centre of mass, from states (N, nstate)."""
        quat = state[:, self.quat]
        angvel = (quat_to_matrix(quat) @ state[:, self.angvel].unsqueeze(-1)).squeeze(-1)  # free joint: body frame
        return support_wrench(
            beta, state[:, self.pos], quat, state[:, self.linvel], angvel,
            target.pos, target.quat, target.linvel, target.angvel, self.inertia, self.cfg, self.gravity, self.dt,
        )  # fmt: skip
