"""Batched Levenberg-Marquardt for the keypoint IK (`retarget.ik`): one small system per frame on
analytic Jacobians, the Jacobi or red-black sweep over the smoothness term, an active set for the
joints at a limit; frames that settle are frozen."""

from __future__ import annotations

import torch

from unibyd.retarget.ik_problem import Neighbours, Problem, neighbours, pose_cost, smooth_cost, smooth_residual
from unibyd.retarget.ik_rows import Pen, penetration
from unibyd.retarget.kinematics import Pose, exp_so3

Tensor = torch.Tensor


class _PoseTerms:
    """The configuration-dependent parts of an LM batch's objective and normal equations for the
    frames that `pose` and `pen` describe; a frame whose step was rejected keeps its configuration,
    so its terms are reused and only the neighbours' smoothness part is rebuilt."""

    def __init__(self, prob: Problem, pose: Pose, q: Tensor, frames: Tensor, pen: Pen | None) -> None:
        self.prob = prob
        self.pose, self.pen = pose, pen
        self.cost = pose_cost(prob, pose, q, frames, pen)
        self.h, self.g = _pose_normal_equations(prob, pose, q, frames, pen)
        self.stale = torch.zeros(len(frames), dtype=torch.bool)

    def keep(self, keep: Tensor) -> None:
        """Drop the frames where `keep` (B,) is false."""
        self.pose, self.pen, self.cost = _pose_rows(self.pose, keep), _pen_rows(self.pen, keep), self.cost[keep]
        self.h, self.g, self.stale = self.h[keep], self.g[keep], self.stale[keep]

    def take(self, better: Tensor, pose: Pose, pen: Pen | None, cost: Tensor) -> None:
        """Move the frames where `better` (B,) is set to the new configuration (`cost`: its pose cost);
        their normal equations are rebuilt on the next `refresh`."""
        self.pose, self.pen = _pose_where(better, pose, self.pose), _pen_where(better, pen, self.pen)
        self.cost = torch.where(better, cost, self.cost)
        self.stale |= better

    def refresh(self, q: Tensor, frames: Tensor) -> None:
        """Rebuild the normal equations of the frames that moved (`q` (B, V), `frames` (B,): the
        variables and frame indices of the frames described)."""
        if not bool(self.stale.any()):
            return
        s = self.stale
        h, g = _pose_normal_equations(self.prob, _pose_rows(self.pose, s), q[s], frames[s], _pen_rows(self.pen, s))
        self.h[s], self.g[s] = h, g
        self.stale = torch.zeros_like(s)


def lm_batch(
    prob: Problem,
    p: Tensor,
    rot: Tensor,
    q: Tensor,
    frames: Tensor,
    all_p: Tensor,
    all_rot: Tensor,
    all_q: Tensor,
    iters: int | None = None,
) -> tuple[Tensor, Tensor, Tensor, Tensor, int]:
    """LM on every frame of a batch at once; a frame that has settled (relative improvement below
    `tol`, or damping saturated) is frozen, so later iterations only pay for the frames still moving."""
    cfg, kin = prob.cfg, prob.kin
    n = 6 + kin.nv
    nb_all = len(frames)
    lam = torch.full((nb_all,), 1e-2, dtype=p.dtype)
    cost = torch.zeros(nb_all, dtype=p.dtype)
    active = torch.ones(nb_all, dtype=torch.bool)
    eye = torch.eye(n, dtype=p.dtype)
    p, rot, q = p.clone(), rot.clone(), q.clone()
    pose = kin.forward(p, rot, q)
    terms = _PoseTerms(prob, pose, q, frames, penetration(prob, pose, frames) if prob.contact is not None else None)
    sub = torch.arange(nb_all)  # the frames that `terms` describe
    it = 0
    for it in range(1, (iters or cfg.max_iters) + 1):
        idx = torch.nonzero(active, as_tuple=True)[0]
        if len(idx) < len(sub):  # frames frozen since: drop them from the terms
            terms.keep(active[sub])
            sub = idx
        fr = frames[idx]
        pa, ra, qa = p[idx], rot[idx], q[idx]
        terms.refresh(qa, fr)
        # Jacobi sweep: smoothness targets from the current solutions of the neighbours
        gp, grot, gq = all_p.clone(), all_rot.clone(), all_q.clone()
        gp[frames], grot[frames], gq[frames] = p, rot, q
        nb = neighbours(gp, grot, gq, fr)
        ca = terms.cost + smooth_cost(prob, pa, ra, qa, nb)
        h, g = _normal_equations(prob, terms, pa, ra, qa, nb)
        la = lam[idx]
        diag = torch.diagonal(h, dim1=-2, dim2=-1)
        damped = h + (la[:, None] * (diag + 1e-6))[..., None] * eye
        step = -torch.linalg.solve(damped, g[..., None])[..., 0]
        p_new = pa + step[:, :3]
        rot_new = exp_so3(step[:, 3:6]) @ ra
        q_new = kin.clamp(qa + step[:, 6:])
        pose_new = kin.forward(p_new, rot_new, q_new)
        pen_new = penetration(prob, pose_new, fr) if prob.contact is not None else None
        pc_new = pose_cost(prob, pose_new, q_new, fr, pen_new)
        cost_new = pc_new + smooth_cost(prob, p_new, rot_new, q_new, nb)
        better = cost_new < ca
        turn = torch.ones_like(better) if cfg.sweep == "jacobi" else (fr % 2) == (it % 2)
        better &= turn
        gain = torch.where(better, (ca - cost_new) / ca.clamp_min(1e-12), torch.zeros_like(ca))
        la = torch.where(turn, torch.where(better, la / 3.0, la * 4.0), la).clamp(1e-7, 1e7)
        p[idx] = torch.where(better[:, None], p_new, pa)
        q[idx] = torch.where(better[:, None], q_new, qa)
        rot[idx] = torch.where(better[:, None, None], rot_new, ra)
        cost[idx] = torch.where(better, cost_new, ca)
        lam[idx] = la
        terms.take(better, pose_new, pen_new, pc_new)
        settled = (((gain < cfg.tol) & better) | (la >= 1e6)) & turn
        active[idx[settled]] = False
        if float(active.double().mean()) <= 0.01:
            break
    return p, rot, q, cost, it


def _pose_rows(pose: Pose, keep: Tensor) -> Pose:
    """The configurations of `pose` where `keep` (B,) is set."""
    return Pose(pose.rot[keep], pose.pos[keep], pose.axis[keep], pose.anchor[keep], pose.qj[keep])


def _pose_where(take: Tensor, new: Pose, old: Pose) -> Pose:
    """Per configuration `new` where `take` (B,) is set, else `old`."""
    pick = lambda a, b: torch.where(take.view(-1, *([1] * (a.dim() - 1))), a, b)
    fields = lambda x: (x.rot, x.pos, x.axis, x.anchor, x.qj)
    return Pose(*(pick(a, b) for a, b in zip(fields(new), fields(old), strict=True)))


def _pen_rows(pen: Pen | None, keep: Tensor) -> Pen | None:
    """The contact rows of the frames where `keep` (B,) is set, their frame indices renumbered."""
    if pen is None:
        return None
    rows = keep[pen[0]]
    renumber = torch.cumsum(keep.long(), 0) - 1
    return (renumber[pen[0][rows]], *(t[rows] for t in pen[1:]))  # type: ignore[return-value]


def _pen_where(take: Tensor, new: Pen | None, old: Pen | None) -> Pen | None:
    """The contact rows of `new` for the frames where `take` (B,) is set, of `old` elsewhere."""
    if new is None or old is None:
        return None
    a, b = take[new[0]], ~take[old[0]]
    return tuple(torch.cat([x[a], y[b]]) for x, y in zip(new, old, strict=True))  # type: ignore[return-value]


def _pose_normal_equations(
    prob: Problem, pose: Pose, q: Tensor, frames: Tensor, pen: Pen | None
) -> tuple[Tensor, Tensor]:
    """Gauss-Newton `H = J^T W J` (B, n, n) and gradient `g = J^T W r` (B, n) of the objective's
    configuration-dependent part (`pose_cost`)."""
    cfg, kin = prob.cfg, prob.kin
    n = 6 + kin.nv
    x = kin.points(pose, prob.body, prob.local)
    jac = kin.jacobian(pose, q, prob.body, x)  # (B, K, 3, n)
    err = x - prob.targets[frames]
    sw = prob.weights.sqrt()[None, :, None]
    jw = (jac * sw[..., None]).reshape(len(frames), -1, n)  # (B, K*3, n)
    h = torch.bmm(jw.transpose(1, 2), jw)
    g = torch.bmm(jw.transpose(1, 2), (err * sw).reshape(len(frames), -1, 1))[..., 0]
    # posture: an identity Jacobian on the joints' block
    h[:, 6:, 6:] += cfg.rest_weight * torch.eye(kin.nv, dtype=q.dtype)
    g[:, 6:] += cfg.rest_weight * (q - prob.q_rest)
    if pen is not None:
        bi, bodies, local, depth, normal, weight = pen
        if len(bi):
            # row a: d(n . x) = n . (Jv dtheta + (Jw dtheta) x r) = w_a . J6 dtheta with w_a = (n, r x n)
            # and J6 = (Jv; Jw) of its body; the rows of one (frame, body) are summed as 6 x 6 blocks
            # first, so that each pair costs one J6^T M J6 however many of its points are active
            lever = torch.einsum("aij,aj->ai", pose.rot[bi, bodies], local)  # x - body origin
            w6 = torch.cat([normal, torch.linalg.cross(lever, normal)], dim=-1)  # (A, 6)
            pair, pi = torch.unique(bi * kin.nbody + bodies, return_inverse=True)
            m6 = w6.new_zeros((len(pair), 6, 6)).index_add_(0, pi, weight[:, None, None] * w6[:, :, None] * w6[:, None])
            g6 = w6.new_zeros((len(pair), 6)).index_add_(0, pi, (weight * depth)[:, None] * w6)
            pf, pb = pair // kin.nbody, pair % kin.nbody
            j6 = torch.cat(kin.body_jacobians(pose, q, pf, pb), dim=1)  # (U, 6, n)
            h.index_add_(0, pf, torch.bmm(j6.transpose(1, 2), torch.bmm(m6, j6)))
            g.index_add_(0, pf, -torch.einsum("uk,ukn->un", g6, j6))
    return h, g


def _normal_equations(
    prob: Problem, terms: _PoseTerms, p: Tensor, rot: Tensor, q: Tensor, nb: Neighbours
) -> tuple[Tensor, Tensor]:
    """The LM normal equations (B, n, n), (B, n): the configuration terms plus the smoothness to the
    neighbours, with the joints held at a limit (active set) removed."""
    ws = (prob.cfg.smooth_weight * nb.w)[:, None]
    h = terms.h + ws[..., None] * torch.diag(prob.lever2)
    g = terms.g + ws * prob.lever2 * smooth_residual(p, rot, q, nb)
    kin = prob.kin
    # joints at a limit that the descent direction pushes further out stay there this step (active
    # set); clamping alone would shorten the whole step and stall LM
    gq = g[:, 6:]
    fixed = ((q >= kin.upper - 1e-9) & (gq < 0)) | ((q <= kin.lower + 1e-9) & (gq > 0))
    if bool(fixed.any()):
        keep = torch.cat([torch.ones((len(fixed), 6), dtype=torch.bool), ~fixed], dim=1).to(h.dtype)
        h = h * keep[:, :, None] * keep[:, None, :] + torch.diag_embed(1.0 - keep)
        g = g * keep
    return h, g
