"""The object support's wrench in numpy, for the CPU backend: the formula of
`sim.support.support_wrench`, term for term, without torch's per-operation cost.

The CPU backend evaluates the support before every physics substep on N float64 states; for a few
dozen envs torch's dispatch (about 60 small operations) costs more than MuJoCo's substep itself:
`benchmarks/support_speed.py` prints the torch and numpy cost per call. The torch form stays the
reference (and the Warp backend's, on the GPU); a test holds the two equal to 1e-12 on random states.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt
from torch import Tensor

from unibyd.sim.support import (
    FRICTION_BAND,
    HingeInertia,
    ObjectInertia,
    ObjectSupport,
    ObjectTarget,
    SupportConfig,
)

FloatArray = npt.NDArray[np.float64]


def _hamilton(a: FloatArray, b: FloatArray) -> FloatArray:
    aw, ax, ay, az = a
    bw, bx, by, bz = b
    return np.array([
        aw * bw - ax * bx - ay * by - az * bz,
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
    ])  # fmt: skip


def _homogeneous_matrix(q: FloatArray) -> FloatArray:
    w, x, y, z = q
    return np.array([
        w * w + x * x - y * y - z * z, 2 * (x * y - w * z), 2 * (x * z + w * y),
        2 * (x * y + w * z), w * w - x * x + y * y - z * z, 2 * (y * z - w * x),
        2 * (x * z - w * y), 2 * (y * z + w * x), w * w - x * x - y * y + z * z,
    ])  # fmt: skip


_E = np.eye(4)
_MUL = np.array([[_hamilton(_E[i], _E[j]) for j in range(4)] for i in range(4)]).reshape(16, 4)
"""The Hamilton product as a bilinear form: `a * b = (a (x) b) @ _MUL`, a (x) b flattened (16,)."""
_MAT = np.array(
    [[(_homogeneous_matrix(_E[i] + _E[j]) - _homogeneous_matrix(_E[i]) - _homogeneous_matrix(_E[j])) / 2
      if i != j else _homogeneous_matrix(_E[i]) for j in range(4)] for i in range(4)]
).reshape(16, 9)  # fmt: skip
"""The rotation matrix of a unit quaternion as a quadratic form: `R = (q (x) q) @ _MAT` (9,)."""


def quat_mul(a: FloatArray, b: FloatArray) -> FloatArray:
    """Hamilton product `a * b` (N, 4), w x y z."""
    return (a[:, :, None] * b[:, None, :]).reshape(-1, 16) @ _MUL


def quat_to_rotvec(q: FloatArray) -> FloatArray:
    """Rotation vector (N, 3) [rad] of the shortest rotation unit quaternions `q` (N, 4) represent."""
    q = np.where(q[:, :1] < 0, -q, q)
    v = q[:, 1:]
    s = np.sqrt((v * v).sum(axis=1, keepdims=True))
    angle = 2.0 * np.arctan2(s, q[:, :1])
    scale = np.where(s <= 1e-9, 2.0 / np.maximum(q[:, :1], 1e-12), angle / np.maximum(s, 1e-12))
    return v * scale


def quat_to_matrix(q: FloatArray) -> FloatArray:
    """Rotation matrices (N, 3, 3) of unit quaternions (N, 4)."""
    return ((q[:, :, None] * q[:, None, :]).reshape(-1, 16) @ _MAT).reshape(-1, 3, 3)


def _spd(e: FloatArray, de: FloatArray, kp: FloatArray, kd: FloatArray, dt: float) -> FloatArray:
    return (kp * (e + dt * de) + kd * de) / (1.0 + kd * dt + kp * dt * dt)


def support_wrench_numpy(
    beta: FloatArray,
    pos: FloatArray, quat: FloatArray, linvel: FloatArray, angvel: FloatArray,
    target_pos: FloatArray, target_quat: FloatArray, target_linvel: FloatArray, target_angvel: FloatArray,
    inertia: ObjectInertia, cfg: SupportConfig, gravity: float, dt: float,
) -> FloatArray:  # fmt: skip
    """World wrench (N, 6) [N, N m], as `sim.support.support_wrench` with `beta` (N,) and every
    other array (N, ...) float64 in the world frame."""
    b = beta.reshape(-1, 1)
    kp, kd = b * (cfg.kp_cfg / cfg.m_ref), b * (cfg.kd_cfg / cfg.m_ref)
    force = inertia.mass * _spd(target_pos - pos, target_linvel - linvel, kp, kd, dt)
    if cfg.max_force is not None:
        full = force / np.maximum(b, 1e-12)
        norm = np.sqrt((full * full).sum(axis=1, keepdims=True))
        force = force * np.minimum(cfg.max_force / np.maximum(norm, 1e-12), 1.0)
    if cfg.gravity_compensation:
        force = force + b * np.array([0.0, 0.0, inertia.mass * gravity])
    conj = quat * np.array([1.0, -1.0, -1.0, -1.0])
    e_rot = quat_to_rotvec(quat_mul(target_quat, conj))
    acc = _spd(e_rot, target_angvel - angvel, cfg.rot_scale * kp, cfg.rot_scale * kd, dt)
    rot = quat_to_matrix(quat_mul(quat, np.broadcast_to(inertia.iquat, quat.shape)))  # principal -> world
    local = np.einsum("nji,nj->ni", rot, acc) * inertia.inertia
    return np.concatenate([force, np.einsum("nij,nj->ni", rot, local)], axis=1)


def hinge_wrench_numpy(
    beta: FloatArray, base_quat: FloatArray, angle: FloatArray, angle_vel: FloatArray, target_angle: FloatArray,
    target_angle_vel: FloatArray, hinge: HingeInertia, cfg: SupportConfig, gravity: float, dt: float,
) -> FloatArray:  # fmt: skip
    """`sim.support.hinge_wrench` (N, 6) with `beta` (N, 1) and the angles (N,)."""
    kp, kd = beta * cfg.hinge_kp, beta * cfg.hinge_kd
    e = (target_angle - angle)[:, None]
    acc = _spd(e, (target_angle_vel - angle_vel)[:, None], kp, kd, dt)
    passive = beta * (hinge.damping * angle_vel[:, None] + hinge.friction * np.tanh(e / FRICTION_BAND))
    axis = quat_to_matrix(base_quat) @ hinge.axis
    force = np.zeros_like(axis)
    if cfg.gravity_compensation:
        force = force + beta * np.array([0.0, 0.0, hinge.mass * gravity])
    return np.concatenate([force, (hinge.inertia * acc + passive) * axis], axis=1)


def object_wrench_numpy(support: ObjectSupport, state: FloatArray, target: ObjectTarget, beta: Tensor) -> FloatArray:
    """`ObjectSupport.wrench` in numpy: (N, 6 `bodies`) from full-physics states (N, nstate) float64, the
    target's and `beta`'s CPU float64 tensors read in place."""
    quat = state[:, support.quat]
    angvel = np.einsum("nij,nj->ni", quat_to_matrix(quat), state[:, support.angvel])  # free joint: body frame
    base = support_wrench_numpy(
        beta.numpy(), state[:, support.pos], quat, state[:, support.linvel], angvel,
        target.pos.numpy(), target.quat.numpy(), target.linvel.numpy(), target.angvel.numpy(),
        support.inertia, support.cfg, support.gravity, support.dt,
    )  # fmt: skip
    if support.hinge is None:
        return base
    b = np.broadcast_to(beta.numpy().reshape(-1, 1), (len(quat), 1))
    angle, rate = state[:, support.angle], state[:, support.angle_vel]
    goal = angle if target.angle is None else np.broadcast_to(target.angle.numpy(), angle.shape)
    goal_rate = rate
    if target.angle is not None and target.angle_vel is not None:
        goal_rate = np.broadcast_to(target.angle_vel.numpy(), rate.shape)
    hinge = support.hinge_for(target)
    part = hinge_wrench_numpy(
        b, quat, angle, rate, goal, goal_rate, hinge, support.cfg, support.gravity, support.hinge_dt
    )
    base[:, 3:] -= part[:, 3:]
    return np.concatenate([base, part], axis=1)
