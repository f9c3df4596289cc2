"""Keypoint IK over whole sequences: batched Levenberg-Marquardt (default) or the paper's Adam.

Decision variables per frame: wrist position `p` (3) [m], wrist rotation (a rotation matrix updated
on its tangent by LM; the 6-D representation for Adam), and the hand's free finger joints `q` (V)
[rad or m]; mimic followers are computed from their leaders before FK and joints are hard-clamped
to their ranges after every step.

Objective per frame (`_terms`):
  keypoints    sum_k w_k |x_k - y_k|^2        (Adam: the paper's (1/K) sum_k w_k |x_k - y_k|)
  posture      w_rest |q - q_rest|^2           (a faint pull to the mid-range, for the null space)
  smoothness   w_smooth (|p - p_nb|^2 + l_r^2 |log(R R_nb^T)|^2 + l_q^2 |q - q_nb|^2), p_nb etc. the mean of
               the neighbouring frames' current solutions (a Jacobi sweep over the sequence);
               levers l_r = 0.1 m, l_q = 0.03 m for hinges (1 for slides) make it metres
  penetration  w_pen sum max(0, margin - d)^2 over hand collision points, `d` the signed distance
               to the object (`SdfGrid`) and the height above the table top (over its footprint).

Frames are solved in batches of `batch_frames`, all frames of a batch at once; each batch starts
from a closed-form wrist (weighted Kabsch of the palm and finger-base keypoints) and the joints of
the previous batch's last frame.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from typing import Literal

import numpy as np
import torch

from unibyd.retarget.contact import TorchSdf
from unibyd.retarget.kinematics import HandKinematics, Pose, exp_so3, rotation_from_6d, rotation_to_6d, skew

Tensor = torch.Tensor
TABLE_REACH = 0.1
"""How far below the table top [m] a point still counts as inside the table."""


@dataclasses.dataclass(frozen=True)
class IKConfig:
    """Settings of the keypoint IK."""

    solver: Literal["lm", "adam"] = "lm"
    """`lm`: batched Levenberg-Marquardt on analytic Jacobians; `adam`: the paper's Adam solver."""
    max_iters: int = 25
    """LM iterations per batch (converges in 10-30)."""
    tol: float = 1e-5
    """LM: a frame has settled when its relative cost improvement falls below this; a batch stops when
    99 % of its frames have. Adam: stop when the mean loss improves less than this in 20 iterations."""
    adam_iters: int = 4000
    """Adam iterations per batch at most (paper: 4,000)."""
    lr_wrist: float = 8e-4
    """Adam learning rate of the wrist position and 6-D rotation (paper: 8e-4)."""
    lr_joints: float = 4e-4
    """Adam learning rate of the joint angles (paper: 4e-4)."""
    smooth_weight: float = 2.0
    """Weight of the temporal smoothness term [1/m^2]; rotations count with a 10 cm lever, hinge
    joints with a 3 cm lever, so that all terms are in metres of keypoint motion."""
    rest_weight: float = 1e-7
    """Weight of the pull to the middle of each joint's range [1/rad^2]: negligible beside 0.1 mm
    of fingertip error, it only picks a posture where the keypoints leave joints undetermined."""
    penetration_weight: float = 3000.0
    """Weight of penetration into the object and the table [1/m^2]."""
    penetration_margin: float = 0.001
    """Distance [m] kept between the hand's collision points and the object / table."""
    batch_frames: int = 512
    """Frames optimised together."""


@dataclasses.dataclass
class Contact:
    """What the hand must not penetrate, per frame of the sequence."""

    sdf: TorchSdf | None  # the object's signed distance in its frame
    obj_pos: Tensor  # (T, 3)
    obj_rot: Tensor  # (T, 3, 3)
    table: tuple[float, float, float] | None  # table top centre (x, y, z) [m]; the box of `sim.scene`
    body: Tensor  # (P,) hand bodies of the collision points
    local: Tensor  # (P, 3) their body-frame positions
    radius: float  # object bounding radius [m] (cull points farther than this from its origin)


@dataclasses.dataclass
class IKResult:
    p: np.ndarray  # (T, 3) wrist (root body) positions [m]
    rot: np.ndarray  # (T, 3, 3) wrist rotations
    q: np.ndarray  # (T, V) free joint values
    cost: np.ndarray  # (T,) final objective
    iterations: int  # total over batches


@dataclasses.dataclass
class _Problem:
    kin: HandKinematics
    body: Tensor  # (K,) bodies of the keypoint sites
    local: Tensor  # (K, 3) site offsets
    weights: Tensor  # (K,)
    targets: Tensor  # (T, K, 3)
    contact: Contact | None
    cfg: IKConfig

    def __post_init__(self) -> None:
        lo, hi = self.kin.lower, self.kin.upper
        mid = torch.where(torch.isfinite(lo) & torch.isfinite(hi), 0.5 * (lo + hi), torch.zeros_like(lo))
        self.q_rest = mid
        lever_q = torch.where(self.kin.is_slide[self.kin._indep_cols], 1.0, 0.03).to(lo.dtype)
        self.lever2 = torch.cat([torch.ones(3, dtype=lo.dtype), torch.full((3,), 0.01, dtype=lo.dtype), lever_q**2])


def _penetration(prob: _Problem, pose: Pose, frames: Tensor) -> tuple[Tensor, Tensor, Tensor, Tensor]:
    """Active penetration constraints: (frame-in-batch (A,), point (A,), depth-below-margin (A,),
    world outward normal (A, 3)). Depth > 0 means violated."""
    c = prob.contact
    assert c is not None
    x = prob.kin.points(pose, c.body, c.local)  # (B, P, 3)
    margin = prob.cfg.penetration_margin
    rows_b, rows_p, depth, normal = [], [], [], []
    if c.sdf is not None:
        rel = x - c.obj_pos[frames, None]
        near = torch.linalg.norm(rel, dim=-1) < c.radius + margin + 0.01
        bi, pi = torch.nonzero(near, as_tuple=True)
        if len(bi):
            rot = c.obj_rot[frames][bi]  # (A, 3, 3)
            local = torch.einsum("aji,aj->ai", rot, rel[bi, pi])
            d, grad = c.sdf.query(local)
            hit = d < margin
            n = torch.einsum("aij,aj->ai", rot[hit], grad[hit])
            n = n / torch.linalg.norm(n, dim=-1, keepdim=True).clamp_min(1e-9)
            rows_b.append(bi[hit]), rows_p.append(pi[hit]), depth.append(margin - d[hit]), normal.append(n)
    if c.table is not None:
        d = _table_distance(x, c.table)
        bi, pi = torch.nonzero(d < margin, as_tuple=True)
        rows_b.append(bi), rows_p.append(pi), depth.append(margin - d[bi, pi])
        n = torch.zeros((len(bi), 3), dtype=x.dtype)
        n[:, 2] = 1.0
        normal.append(n)
    if not rows_b:
        e = torch.zeros(0, dtype=torch.long)
        return e, e, x.new_zeros(0), x.new_zeros((0, 3))
    return torch.cat(rows_b), torch.cat(rows_p), torch.cat(depth), torch.cat(normal)


def _table_distance(x: Tensor, table: tuple[float, float, float]) -> Tensor:
    """Height above the table top (...) [m] of points (..., 3) over the table's footprint and less
    than `TABLE_REACH` below its top; +inf elsewhere (a hand beside or far under the table, as GRAB
    hands start, does not touch it; a link that pierces the slab is pushed up even past its bottom)."""
    from unibyd.sim.scene import TABLE_HALF

    cx, cy, top = table
    edge = 0.03  # the footprint grows by more than the collision points' spacing, so that no link crosses the edge between points
    over = (torch.abs(x[..., 0] - cx) < TABLE_HALF[0] + edge) & (torch.abs(x[..., 1] - cy) < TABLE_HALF[1] + edge)
    over &= x[..., 2] > top - TABLE_REACH
    return torch.where(over, x[..., 2] - top, torch.full_like(x[..., 2], float("inf")))


def _rot_log_small(a: Tensor, b: Tensor) -> Tensor:
    """Rotation vector (..., 3) of `a b^T`, accurate for small rotations (vee of the skew part)."""
    m = a @ b.transpose(-1, -2)
    s = 0.5 * (m - m.transpose(-1, -2))
    return torch.stack([s[..., 2, 1], s[..., 0, 2], s[..., 1, 0]], dim=-1)


@dataclasses.dataclass
class _Neighbours:
    """Mean of the neighbouring frames' solutions (smoothness targets) and a validity weight."""

    p: Tensor
    rot_prev: Tensor
    rot_next: Tensor
    q: Tensor
    w: Tensor  # (B,) 1 where at least one neighbour exists


def _neighbours(p: Tensor, rot: Tensor, q: Tensor, frames: Tensor) -> _Neighbours:
    n = p.shape[0]
    prev = torch.clamp(frames - 1, min=0)
    nxt = torch.clamp(frames + 1, max=n - 1)
    return _Neighbours(
        0.5 * (p[prev] + p[nxt]), rot[prev], rot[nxt], 0.5 * (q[prev] + q[nxt]), torch.full_like(frames, 1.0 if n > 1 else 0.0, dtype=p.dtype)
    )


def _cost(prob: _Problem, pose: Pose, p: Tensor, rot: Tensor, q: Tensor, frames: Tensor, nb: _Neighbours) -> Tensor:
    """Objective (B,) of the LM formulation."""
    cfg = prob.cfg
    x = prob.kin.points(pose, prob.body, prob.local)
    err = x - prob.targets[frames]
    cost = (prob.weights * (err**2).sum(-1)).sum(-1)
    cost = cost + cfg.rest_weight * ((q - prob.q_rest) ** 2).sum(-1)
    ws = cfg.smooth_weight * nb.w
    rot_err = 0.5 * (_rot_log_small(rot, nb.rot_prev) + _rot_log_small(rot, nb.rot_next))
    dev = torch.cat([p - nb.p, rot_err, q - nb.q], dim=-1)
    cost = cost + ws * (prob.lever2 * dev**2).sum(-1)
    if prob.contact is not None:
        bi, _, depth, _ = _penetration(prob, pose, frames)
        cost = cost + cfg.penetration_weight * torch.zeros_like(cost).index_add(0, bi, depth**2)
    return cost


def _lm_batch(prob: _Problem, p: Tensor, rot: Tensor, q: Tensor, frames: Tensor, all_p: Tensor, all_rot: Tensor, all_q: Tensor) -> tuple[Tensor, Tensor, Tensor, Tensor, int]:
    cfg, kin = prob.cfg, prob.kin
    n = 6 + kin.nv
    lam = torch.full((len(frames),), 1e-2, dtype=p.dtype)
    eye = torch.eye(n, dtype=p.dtype)
    pose = kin.forward(p, rot, q)
    it = 0
    for it in range(1, cfg.max_iters + 1):
        # Jacobi sweep: smoothness targets from the current solutions of the neighbours
        gp, grot, gq = all_p.clone(), all_rot.clone(), all_q.clone()
        gp[frames], grot[frames], gq[frames] = p, rot, q
        nb = _neighbours(gp, grot, gq, frames)
        cost = _cost(prob, pose, p, rot, q, frames, nb)
        x = kin.points(pose, prob.body, prob.local)
        jac = kin.jacobian(pose, q, prob.body, x)  # (B, K, 3, n)
        err = x - prob.targets[frames]
        sw = prob.weights.sqrt()[None, :, None]
        jw = (jac * sw[..., None]).reshape(len(frames), -1, n)  # (B, K*3, n)
        h = torch.bmm(jw.transpose(1, 2), jw)
        g = torch.bmm(jw.transpose(1, 2), (err * sw).reshape(len(frames), -1, 1))[..., 0]
        # posture and smoothness: identity Jacobians on their blocks
        h[:, 6:, 6:] += cfg.rest_weight * torch.eye(kin.nv, dtype=p.dtype)
        g[:, 6:] += cfg.rest_weight * (q - prob.q_rest)
        ws = (cfg.smooth_weight * nb.w)[:, None]
        h += ws[..., None] * torch.diag(prob.lever2)
        rot_err = 0.5 * (_rot_log_small(rot, nb.rot_prev) + _rot_log_small(rot, nb.rot_next))
        g += ws * prob.lever2 * torch.cat([p - nb.p, rot_err, q - nb.q], dim=-1)
        if prob.contact is not None:
            c = prob.contact
            bi, pi, depth, normal = _penetration(prob, pose, frames)
            if len(bi):
                uf, ui = torch.unique(bi, return_inverse=True)  # only the frames with active points
                sub = Pose(pose.rot[uf], pose.pos[uf], pose.axis[uf], pose.anchor[uf], pose.qj[uf])
                jv, jw = kin.body_jacobians(sub, q[uf])
                bodies = c.body[pi]
                xp = pose.pos[bi, bodies] + torch.einsum("aij,aj->ai", pose.rot[bi, bodies], c.local[pi])
                lever = xp - pose.pos[bi, bodies]
                # d(n . x) = n . (Jv dtheta + (Jw dtheta) x r) = n . Jv dtheta + (r x n) . Jw dtheta
                row = torch.einsum("ai,ain->an", normal, jv[ui, bodies]) + torch.einsum(
                    "ai,ain->an", torch.cross(lever, normal, dim=-1), jw[ui, bodies]
                )
                wp = cfg.penetration_weight
                h.index_add_(0, bi, wp * torch.einsum("an,am->anm", row, row))
                g.index_add_(0, bi, -wp * row * depth[:, None])
        diag = torch.diagonal(h, dim1=-2, dim2=-1)
        damped = h + (lam[:, None] * (diag + 1e-6))[..., None] * eye
        step = -torch.linalg.solve(damped, g[..., None])[..., 0]
        p_new = p + step[:, :3]
        rot_new = exp_so3(step[:, 3:6]) @ rot
        q_new = kin.clamp(q + step[:, 6:])
        pose_new = kin.forward(p_new, rot_new, q_new)
        cost_new = _cost(prob, pose_new, p_new, rot_new, q_new, frames, nb)
        better = cost_new < cost
        gain = torch.where(better, (cost - cost_new) / cost.clamp_min(1e-12), torch.zeros_like(cost))
        lam = torch.where(better, lam / 3.0, lam * 4.0).clamp(1e-7, 1e7)
        b3 = better[:, None]
        p, q = torch.where(b3, p_new, p), torch.where(b3, q_new, q)
        rot = torch.where(better[:, None, None], rot_new, rot)
        cost = torch.where(better, cost_new, cost)
        pose = Pose(
            torch.where(better[:, None, None, None], pose_new.rot, pose.rot),
            torch.where(better[:, None, None], pose_new.pos, pose.pos),
            torch.where(better[:, None, None], pose_new.axis, pose.axis),
            torch.where(better[:, None, None], pose_new.anchor, pose.anchor),
            torch.where(b3, pose_new.qj, pose.qj),
        )
        settled = ((gain < cfg.tol) & better) | (lam >= 1e6)
        if float(settled.double().mean()) >= 0.99:
            break
    return p, rot, q, cost, it


def _adam_batch(prob: _Problem, p: Tensor, rot: Tensor, q: Tensor, frames: Tensor, all_p: Tensor, all_rot: Tensor, all_q: Tensor) -> tuple[Tensor, Tensor, Tensor, Tensor, int]:
    """The paper's solver: Adam on (p, r6, q), hard clamp, weighted (non-squared) keypoint distances."""
    cfg, kin = prob.cfg, prob.kin
    nb = _neighbours(all_p, all_rot, all_q, frames)
    p_ = p.clone().requires_grad_(True)
    r6 = rotation_to_6d(rot).clone().requires_grad_(True)
    q_ = q.clone().requires_grad_(True)
    opt = torch.optim.Adam([{"params": [p_, r6], "lr": cfg.lr_wrist}, {"params": [q_], "lr": cfg.lr_joints}])
    k = prob.weights.shape[0]
    last = float("inf")
    it = 0
    per_frame = torch.zeros(len(frames), dtype=p.dtype)
    for it in range(1, cfg.adam_iters + 1):
        opt.zero_grad()
        qc = kin.clamp(q_)
        r = rotation_from_6d(r6)
        pose = kin.forward(p_, r, qc)
        x = kin.points(pose, prob.body, prob.local)
        dist = torch.linalg.norm(x - prob.targets[frames], dim=-1)
        per_frame = (prob.weights * dist).sum(-1) / k
        ws = cfg.smooth_weight * nb.w
        rot_err = 0.5 * (_rot_log_small(r, nb.rot_prev) + _rot_log_small(r, nb.rot_next))
        dev = torch.cat([p_ - nb.p, rot_err, qc - nb.q], dim=-1)
        per_frame = per_frame + ws * (prob.lever2 * dev**2).sum(-1)
        per_frame = per_frame + cfg.rest_weight * ((qc - prob.q_rest) ** 2).sum(-1)
        if prob.contact is not None:
            bi, pi, _, _ = _penetration(prob, pose, frames)  # active set; depth recomputed differentiably
            if len(bi):
                c = prob.contact
                xp = kin.points(pose, c.body, c.local)[bi, pi]
                depth = _depth(prob, xp, frames[bi])
                per_frame = per_frame + cfg.penetration_weight * torch.zeros_like(per_frame).index_add(0, bi, depth**2)
        loss = per_frame.sum()
        loss.backward()
        opt.step()
        with torch.no_grad():
            q_.copy_(kin.clamp(q_))
        if it % 20 == 0:
            mean = float(per_frame.detach().mean())
            if last - mean < cfg.tol:
                break
            last = mean
    with torch.no_grad():
        return p_.detach(), rotation_from_6d(r6).detach(), kin.clamp(q_).detach(), per_frame.detach(), it


def _depth(prob: _Problem, x: Tensor, frames: Tensor) -> Tensor:
    """Differentiable penetration depth below the margin (A,) of world points `x` (A, 3)."""
    c = prob.contact
    assert c is not None
    margin = prob.cfg.penetration_margin
    depth = x.new_zeros(x.shape[0])
    if c.sdf is not None:
        local = torch.einsum("aji,aj->ai", c.obj_rot[frames], x - c.obj_pos[frames])
        d, _ = c.sdf.query(local)
        depth = torch.maximum(depth, torch.where(torch.isfinite(d), margin - d, depth))
    if c.table is not None:
        depth = torch.maximum(depth, margin - _table_distance(x, c.table))
    return torch.clamp(depth, min=0.0)


def kabsch(src: Tensor, dst: Tensor, w: Tensor) -> tuple[Tensor, Tensor]:
    """Rotations (B, 3, 3) and translations (B, 3) minimising sum_k w_k |R src_k + t - dst_k|^2 for
    points `src` (K, 3), `dst` (B, K, 3), weights `w` (K,)."""
    w = w / w.sum()
    cs = (w[:, None] * src).sum(0)
    cd = (w[None, :, None] * dst).sum(1)
    cov = torch.einsum("k,bki,kj->bij", w, dst - cd[:, None], src - cs)
    u, _, vt = torch.linalg.svd(cov)
    d = torch.sign(torch.linalg.det(u @ vt))
    fix = torch.diag_embed(torch.stack([torch.ones_like(d), torch.ones_like(d), d], -1))
    rot = u @ fix @ vt
    return rot, cd - torch.einsum("bij,j->bi", rot, cs)


def solve(
    kin: HandKinematics,
    body: np.ndarray,
    local: np.ndarray,
    weights: np.ndarray,
    targets: np.ndarray,
    init_weights: np.ndarray,
    config: IKConfig | None = None,
    contact: Contact | None = None,
    progress: Callable[[int], None] | None = None,
) -> IKResult:
    """Solve the IK of every frame of `targets` (T, K, 3) [m] for sites at `local` (K, 3) on bodies
    `body` (K,) with `weights` (K,); `init_weights` (K,) weight the Kabsch wrist initialisation."""
    cfg = config or IKConfig()
    dt = kin.dtype
    t = lambda a: torch.as_tensor(np.asarray(a), dtype=dt)  # noqa: E731
    prob = _Problem(kin, torch.as_tensor(body, dtype=torch.long), t(local), t(weights), t(targets), contact, cfg)
    nframes = targets.shape[0]
    # closed-form wrist init: the home pose's sites (in the root frame) onto the targets
    home_q = kin.clamp(prob.q_rest.clone())[None]
    eye = torch.eye(3, dtype=dt)[None]
    home = kin.forward(torch.zeros((1, 3), dtype=dt), eye, home_q)
    src = kin.points(home, prob.body, prob.local)[0]
    rot, p = kabsch(src, prob.targets, t(init_weights))
    q = home_q.expand(nframes, -1).clone()
    iters = 0
    cost = torch.zeros(nframes, dtype=dt)
    batch = _adam_batch if cfg.solver == "adam" else _lm_batch
    with torch.no_grad() if cfg.solver == "lm" else torch.enable_grad():
        for start in range(0, nframes, cfg.batch_frames):
            frames = torch.arange(start, min(start + cfg.batch_frames, nframes))
            if start > 0:
                q[frames] = q[start - 1].clone()
            pb, rb, qb, cb, it = batch(prob, p[frames], rot[frames], q[frames], frames, p, rot, q)
            p, rot, q = p.clone(), rot.clone(), q.clone()
            p[frames], rot[frames], q[frames], cost[frames] = pb, rb, qb, cb
            iters += it
            if progress is not None:
                progress(len(frames))
    return IKResult(p.numpy(), rot.numpy(), q.numpy(), cost.numpy(), iters)


__all__ = ["Contact", "IKConfig", "IKResult", "kabsch", "skew", "solve"]
