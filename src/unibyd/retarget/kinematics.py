"""Batched, differentiable forward kinematics of a hand below a free wrist pose, with Jacobians.

The hand's finger joints are split into *variables* (every hinge/slide finger joint that is not a
mimic follower) and *followers* (`q_f = c0 + c1 q_l + c2 q_l^2 + ...`, computed from their leader
before FK, as the paper requires). The wrist is not a joint here: the root body's world pose is
given directly as a position `p` (B, 3) [m] and a rotation matrix `R` (B, 3, 3).

FK follows MuJoCo's `mj_kinematics` exactly (body frame from the parent, then each joint of the body
in order: hinges rotate about their anchor, slides translate along their axis, both measured from
`qpos0`), so points agree with `MjData.site_xpos` to machine precision (tested).

Jacobians are with respect to the *tangent* of the decision variables: `(dp (3), dw (3), dq (V))`
where `dw` is a small world-frame rotation applied on the left, `R <- exp(dw) R`, about the wrist
position. That keeps Gauss-Newton steps free of Euler-angle singularities.
"""

from __future__ import annotations

import dataclasses

import mujoco
import numpy as np
import torch

from unibyd.errors import HandError
from unibyd.hands.spec import WRIST_JOINTS, HandModel

Tensor = torch.Tensor


def skew(v: Tensor) -> Tensor:
    """Cross-product matrices (..., 3, 3) of vectors (..., 3)."""
    z = torch.zeros_like(v[..., 0])
    x, y, w = v[..., 0], v[..., 1], v[..., 2]
    return torch.stack([torch.stack([z, -w, y], -1), torch.stack([w, z, -x], -1), torch.stack([-y, x, z], -1)], -2)


def exp_so3(w: Tensor) -> Tensor:
    """Rotation matrices (..., 3, 3) of rotation vectors (..., 3) [rad] (Rodrigues)."""
    theta = torch.linalg.norm(w, dim=-1, keepdim=True)[..., None]  # (..., 1, 1)
    k = skew(w)
    small = theta < 1e-8
    safe = torch.where(small, torch.ones_like(theta), theta)
    a = torch.where(small, 1.0 - theta**2 / 6.0, torch.sin(safe) / safe)
    b = torch.where(small, 0.5 - theta**2 / 24.0, (1.0 - torch.cos(safe)) / safe**2)
    eye = torch.eye(3, dtype=w.dtype, device=w.device).expand(k.shape)
    return eye + a * k + b * (k @ k)


def rotation_from_6d(r6: Tensor) -> Tensor:
    """Rotation matrices (..., 3, 3) from the continuous 6-D representation (..., 6) (Zhou et al.
    2019): the first two columns, orthonormalised by Gram-Schmidt."""
    a1, a2 = r6[..., :3], r6[..., 3:]
    b1 = a1 / torch.linalg.norm(a1, dim=-1, keepdim=True)
    b2 = a2 - (b1 * a2).sum(-1, keepdim=True) * b1
    b2 = b2 / torch.linalg.norm(b2, dim=-1, keepdim=True)
    b3 = torch.cross(b1, b2, dim=-1)
    return torch.stack([b1, b2, b3], dim=-1)


def rotation_to_6d(rot: Tensor) -> Tensor:
    """The 6-D representation (..., 6) of rotation matrices (..., 3, 3)."""
    return torch.cat([rot[..., :, 0], rot[..., :, 1]], dim=-1)


@dataclasses.dataclass
class Pose:
    """Result of FK for a batch of B configurations."""

    rot: Tensor  # (B, nbody, 3, 3) body rotations, world frame (index 0 = MuJoCo world, identity)
    pos: Tensor  # (B, nbody, 3) body origins [m]
    axis: Tensor  # (B, nj, 3) world axes of the finger joints
    anchor: Tensor  # (B, nj, 3) world anchors of the finger joints [m]
    qj: Tensor  # (B, nj) finger joint values, followers included


class HandKinematics:
    """FK and Jacobians of `hand`'s bodies and of points fixed on them."""

    def __init__(self, hand: HandModel, dtype: torch.dtype = torch.float64):
        m = hand.model
        self.hand = hand
        self.dtype = dtype
        self.root = m.body(hand.morphology.root).id
        wrist = {m.joint(j).id for j in WRIST_JOINTS}
        moving = (int(mujoco.mjtJoint.mjJNT_HINGE), int(mujoco.mjtJoint.mjJNT_SLIDE))
        joints = [j for j in range(m.njnt) if j not in wrist]
        for j in joints:
            if int(m.jnt_type[j]) not in moving:
                raise HandError(
                    f"hand {hand.name!r}: joint {m.joint(j).name!r} is a ball/free joint; only hinges and slides"
                )
            if m.jnt_bodyid[j] == self.root:
                raise HandError(f"hand {hand.name!r}: joint {m.joint(j).name!r} sits on the root body with the wrist")
        self.joints = joints  # MuJoCo joint ids of the finger joints
        self.joint_names = [m.joint(j).name for j in joints]
        col = {j: i for i, j in enumerate(joints)}
        followers = {m.joint(mj.follower).id: mj for mj in hand.morphology.mimic}
        self.variables = [j for j in joints if j not in followers]
        self.variable_names = [m.joint(j).name for j in self.variables]
        var_of = {j: i for i, j in enumerate(self.variables)}
        self.nj, self.nv = len(joints), len(self.variables)
        # followers: (joint column, leader variable, polynomial coefficients)
        self._followers: list[tuple[int, int, list[float]]] = []
        for j, mj in followers.items():
            lead = m.joint(mj.leader).id
            if lead not in var_of:
                raise HandError(f"hand {hand.name!r}: mimic leader {mj.leader!r} is itself a follower")
            self._followers.append((col[j], var_of[lead], list(mj.polycoef)))
        self._indep_cols = torch.tensor([col[j] for j in self.variables], dtype=torch.long)
        t = lambda a: torch.as_tensor(np.asarray(a, dtype=np.float64), dtype=dtype)
        lo = np.where(m.jnt_limited[self.variables].astype(bool), m.jnt_range[self.variables, 0], -np.inf)
        hi = np.where(m.jnt_limited[self.variables].astype(bool), m.jnt_range[self.variables, 1], np.inf)
        self.lower, self.upper = t(lo), t(hi)
        self.nbody = m.nbody
        self.parent = [int(x) for x in m.body_parentid]
        self.body_pos = t(m.body_pos)
        self.body_rot = t(np.array([_quat_mat(q) for q in m.body_quat]))
        self.jnt_type = [int(m.jnt_type[j]) for j in joints]
        self.jnt_pos = t(m.jnt_pos[joints]) if joints else t(np.zeros((0, 3)))
        self.jnt_axis = t(m.jnt_axis[joints]) if joints else t(np.zeros((0, 3)))
        self.qpos0 = t(m.qpos0[m.jnt_qposadr[joints]]) if joints else t(np.zeros(0))
        self._k = skew(self.jnt_axis / torch.linalg.norm(self.jnt_axis, dim=-1, keepdim=True).clamp_min(1e-12))
        self._k2 = self._k @ self._k
        self._eye = torch.eye(3, dtype=dtype)
        self.body_joints = {b: [col[j] for j in joints if m.jnt_bodyid[j] == b] for b in range(m.nbody)}
        self.qpos_adr = torch.as_tensor(m.jnt_qposadr[joints], dtype=torch.long)
        self.var_qpos_adr = np.asarray(m.jnt_qposadr[self.variables], dtype=np.int64)
        # ancestor[b, c]: finger joint column c moves body b
        anc = np.zeros((m.nbody, self.nj), dtype=bool)
        for b in range(1, m.nbody):
            anc[b] = anc[self.parent[b]]
            anc[b, self.body_joints[b]] = True
        self.ancestor = torch.as_tensor(anc)
        # per body, the columns of the joints that move it, padded with the dummy column `nj` (a zero
        # axis), and the variable each joint column follows (itself or its mimic leader)
        chain = [np.flatnonzero(anc[b]) for b in range(m.nbody)]
        width = max((len(c) for c in chain), default=0)
        self.chain = torch.full((m.nbody, width), self.nj, dtype=torch.long)
        for b, c in enumerate(chain):
            self.chain[b, : len(c)] = torch.as_tensor(c, dtype=torch.long)
        self.var_col = torch.zeros(self.nj + 1, dtype=torch.long)
        self.var_col[self._indep_cols] = torch.arange(self.nv)
        for c, lead, _ in self._followers:
            self.var_col[c] = lead
        slide = np.array([jt == int(mujoco.mjtJoint.mjJNT_SLIDE) for jt in self.jnt_type], dtype=bool)
        self.is_slide = torch.as_tensor(slide)
        self._slide_padded = torch.cat([self.is_slide, torch.zeros(1, dtype=torch.bool)])  # the dummy column: a hinge
        self._steps = self._fk_steps()
        # wrist joint <-> root pose: p = p0 + R0 t, R = R0 Rx(rx) Ry(ry) Rz(rz)
        self.root_pos0 = m.body_pos[self.root].copy()
        self.root_rot0 = _quat_mat(m.body_quat[self.root])
        self.wrist_qpos_adr = hand.wrist_qpos_adr

    # ------------------------------------------------------------------ joints

    def joint_values(self, q: Tensor) -> Tensor:
        """Finger joint values (B, nj) from variables (B, V): mimic couplings applied."""
        qj = q.new_zeros((q.shape[0], self.nj))
        qj[:, self._indep_cols] = q
        for c, lead, coef in self._followers:
            x = q[:, lead]
            qj[:, c] = sum(ck * x**k for k, ck in enumerate(coef))
        return qj

    def joint_derivative(self, q: Tensor) -> Tensor:
        """d q_joint / d q_var (B, nj, V): each joint column depends on one variable (`var_col`)."""
        d = q.new_zeros((q.shape[0], self.nj, self.nv))
        d[:, torch.arange(self.nj), self.var_col[: self.nj]] = self.joint_scale(q)
        return d

    def joint_scale(self, q: Tensor) -> Tensor:
        """d q_joint[c] / d q_var[var_col[c]] (B, nj): 1 for a variable, the coupling's slope for a
        mimic follower."""
        d = q.new_ones((q.shape[0], self.nj))
        for c, lead, coef in self._followers:
            x = q[:, lead]
            d[:, c] = sum(k * ck * x ** (k - 1) for k, ck in enumerate(coef) if k > 0)
        return d

    def clamp(self, q: Tensor) -> Tensor:
        """Variables clamped into their joint ranges (the paper's hard clamp)."""
        return torch.maximum(torch.minimum(q, self.upper), self.lower)

    # ------------------------------------------------------------------ FK

    def _fk_steps(self) -> list[tuple[int, int, int, Tensor]]:
        """FK as one step per body (and per further joint of a body): `(body, parent, joint column
        or -1, C)`, where the step's transform in its parent's frame is `[R | x] = C0 + w1 C1 + w2 C2`
        (C: (3, 3, 4), stored as (12, 3) so that `C @ (1, w1, w2)` gives it) with
        `w = (sin a, 1 - cos a)` for a hinge at angle `a` (Rodrigues about the fixed axis through the
        joint's anchor, folded with the body's offset) and `w = (d, 0)` for a slide at `d`."""
        steps: list[tuple[int, int, int, Tensor]] = []
        for b in range(1, self.nbody):
            if b == self.root:
                continue
            rot, pos = self.body_rot[b], self.body_pos[b]
            parent = self.parent[b]
            joints = self.body_joints[b] or [-1]
            for k, c in enumerate(joints):
                if k > 0:  # a further joint of the same body: from the frame of the previous one
                    rot, pos, parent = self._eye, torch.zeros_like(pos), b
                cst = rot.new_zeros((3, 3, 4))
                cst[0, :, :3], cst[0, :, 3] = rot, pos
                if c >= 0 and self.jnt_type[c] == int(mujoco.mjtJoint.mjJNT_SLIDE):
                    cst[1, :, 3] = rot @ self.jnt_axis[c]
                elif c >= 0:
                    jp = self.jnt_pos[c]
                    for i, k_mat in ((1, self._k[c]), (2, self._k2[c])):
                        cst[i, :, :3] = rot @ k_mat
                        cst[i, :, 3] = -(rot @ k_mat) @ jp
                steps.append((b, parent, c, cst.reshape(3, 12).T.contiguous()))
        return steps

    def forward(self, p: Tensor, rot: Tensor, q: Tensor) -> Pose:
        """Body frames for wrist positions `p` (B, 3), rotations `rot` (B, 3, 3), variables `q` (B, V).
        Computed batch-last ((3, 4, B) frames: every product runs over contiguous rows of B; a
        (B, 3, 3) batched product costs twice as much at these sizes on CPU)."""
        bsz = p.shape[0]
        qj = self.joint_values(q)
        angle = (qj - self.qpos0).T  # (nj, B)
        hinge_w = torch.stack([torch.ones_like(angle), torch.sin(angle), 1.0 - torch.cos(angle)], 1)  # (nj, 3, B)
        if bool(self.is_slide.any()):
            slide_w = torch.stack([torch.ones_like(angle), angle, torch.zeros_like(angle)], 1)
            w = torch.where(self.is_slide[:, None, None], slide_w, hinge_w)
        else:
            w = hinge_w
        world = torch.cat([torch.eye(3, dtype=p.dtype), p.new_zeros((3, 1))], -1)[..., None].expand(3, 4, bsz)
        frames: list[Tensor] = [world] * self.nbody  # (3, 4, B): [R | x] in the world
        frames[self.root] = torch.cat([rot, p[..., None]], -1).permute(1, 2, 0)
        after: list[Tensor] = [world] * self.nj
        for b, parent, c, cst in self._steps:
            local = (cst @ w[c]).view(3, 4, bsz) if c >= 0 else cst[:, 0].reshape(3, 4, 1)
            f = frames[parent]
            out = (f[:, :3, None] * local[None]).sum(1)  # (3, 4, B): R_parent [R | x]_local
            out[:, 3] += f[:, 3]
            frames[b] = out
            if c >= 0:
                after[c] = out
        full = torch.stack(frames).permute(3, 0, 1, 2)  # (B, nbody, 3, 4)
        rots, poss = full[..., :3].contiguous(), full[..., 3].contiguous()
        if self.nj:
            ja = torch.stack(after)  # (nj, 3, 4, B): the frame right after each joint
            jr = ja[:, :, :3]
            axes = (jr * self.jnt_axis[:, None, :, None]).sum(2).permute(2, 0, 1)  # (B, nj, 3)
            anchors = (ja[:, :, 3] + (jr * self.jnt_pos[:, None, :, None]).sum(2)).permute(2, 0, 1)
            if bool(self.is_slide.any()):  # a slide moved its body along the axis from the anchor
                anchors = anchors - torch.where(self.is_slide[:, None], axes * (qj - self.qpos0)[..., None], 0.0)
        else:
            axes = anchors = p.new_zeros((bsz, 0, 3))
        return Pose(rots, poss, axes, anchors, qj)

    def points(self, pose: Pose, body: Tensor, local: Tensor) -> Tensor:
        """World positions (B, P, 3) of points `local` (P, 3) [m] fixed in bodies `body` (P,)."""
        return pose.pos[:, body] + torch.einsum("bpij,pj->bpi", pose.rot[:, body], local)

    def jacobian(self, pose: Pose, q: Tensor, body: Tensor, x: Tensor) -> Tensor:
        """d x / d (dp, dw, dq): (B, P, 3, 6 + V) for world points `x` (B, P, 3) fixed in `body` (P,)."""
        bsz, npt = x.shape[:2]
        jac = x.new_zeros((bsz, npt, 3, 6 + self.nv))
        jac[..., :3] = torch.eye(3, dtype=x.dtype)
        jac[..., 3:6] = -skew(x - pose.pos[:, self.root, None])
        if self.nj:
            # column j of point p: a_j x (x_p - anchor_j) for a hinge, a_j for a slide; only the joints
            # on the chain of p's body (`chain`), scattered onto the variables they follow
            cols = self.chain[body]  # (P, m)
            zero = pose.axis.new_zeros((bsz, 1, 3))
            a = torch.cat([pose.axis, zero], 1)[:, cols]  # (B, P, m, 3)
            col = torch.linalg.cross(a, x[:, :, None] - torch.cat([pose.anchor, zero], 1)[:, cols])
            if bool(self.is_slide.any()):
                col = torch.where(self._slide_padded[cols][..., None], a, col)
            scale = torch.cat([self.joint_scale(q), q.new_zeros((bsz, 1))], 1)[:, cols]  # (B, P, m)
            src = (col * scale[..., None]).transpose(2, 3)  # (B, P, 3, m)
            index = self.var_col[cols][None, :, None, :].expand(bsz, -1, 3, -1)
            jac[..., 6:] = x.new_zeros((bsz, npt, 3, self.nv)).scatter_add_(-1, index, src)
        return jac

    def body_jacobians(self, pose: Pose, q: Tensor, frame: Tensor, body: Tensor) -> tuple[Tensor, Tensor]:
        """Linear Jacobian of the origin and angular Jacobian of body `body[u]` in configuration
        `frame[u]` of `pose`, both (U, 3, 6 + V). A point `x` fixed on the body moves as
        `d x = Jv dtheta + (Jw dtheta) x (x - o)`."""
        x = pose.pos[frame, body]  # (U, 3)
        n = 6 + self.nv
        eye = torch.eye(3, dtype=x.dtype)
        jv, jw = x.new_zeros((len(x), 3, n)), x.new_zeros((len(x), 3, n))
        jv[..., :3] = eye
        jv[..., 3:6] = -skew(x - pose.pos[frame, self.root])
        jw[..., 3:6] = eye
        if self.nj:
            a = pose.axis[frame]  # (U, nj, 3)
            moves = self.ancestor[body][..., None]  # (U, nj, 1)
            lin = torch.where(self.is_slide[:, None], a, torch.linalg.cross(a, x[:, None] - pose.anchor[frame]))
            ang = torch.where(self.is_slide[:, None], torch.zeros_like(a), a)
            deriv = self.joint_derivative(q)[frame]  # (U, nj, V)
            jv[..., 6:] = torch.bmm((lin * moves).transpose(1, 2), deriv)
            jw[..., 6:] = torch.bmm((ang * moves).transpose(1, 2), deriv)
        return jv, jw

    # ------------------------------------------------------------------ wrist joints of the hand model

    def wrist_qpos(self, p: np.ndarray, rot: np.ndarray) -> np.ndarray:
        """The hand model's wrist joints (T, 6) (`wrist_tx..rz`) that put its root at `p` (T, 3), `rot`
        (T, 3, 3); rotations unwrapped over time so that consecutive frames never jump by 2 pi."""
        from scipy.spatial.transform import Rotation

        t = (p - self.root_pos0) @ self.root_rot0
        local = np.einsum("ji,tjk->tik", self.root_rot0, rot)
        euler = Rotation.from_matrix(local).as_euler("XYZ")
        return np.concatenate([t, np.unwrap(euler, axis=0)], axis=1)

    def pose_qpos(self, pose: Pose) -> np.ndarray:
        """Full hand-model `qpos` (B, nq) of the configurations of `pose`."""
        as_np = lambda x: x.double().numpy()
        return self._qpos(as_np(pose.pos[:, self.root]), as_np(pose.rot[:, self.root]), as_np(pose.qj))

    def qpos(self, p: np.ndarray, rot: np.ndarray, q: np.ndarray) -> np.ndarray:
        """Full hand-model `qpos` (T, nq): wrist joints, finger joints (followers included)."""
        return self._qpos(p, rot, self.joint_values(torch.as_tensor(q, dtype=self.dtype)).numpy())

    def _qpos(self, p: np.ndarray, rot: np.ndarray, qj: np.ndarray) -> np.ndarray:
        """`qpos` (T, nq) of root positions `p` (T, 3), rotations `rot` (T, 3, 3) and finger joint
        values `qj` (T, nj) (followers included)."""
        out = np.tile(self.hand.home_qpos(), (len(p), 1))
        out[:, self.wrist_qpos_adr] = self.wrist_qpos(p, rot)
        out[:, self.qpos_adr.numpy()] = qj
        return out


def _quat_mat(quat: np.ndarray) -> np.ndarray:
    mat = np.zeros(9)
    mujoco.mju_quat2Mat(mat, np.asarray(quat, dtype=np.float64))
    return mat.reshape(3, 3)
