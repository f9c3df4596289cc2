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
               levers l_r = 0.1 m, l_q = `IKConfig.hinge_lever` for hinges (3 cm, or each hinge's
               fastest mapped keypoint per radian; 1 for slides) make it metres
  penetration  w_pen sum max(0, margin - d)^2 over hand collision points, `d` the signed distance
               to the object (`SdfGrid`) and the height above the table top (over its footprint).

Frames are solved in batches of `batch_frames`, all frames of a batch at once; each batch starts
from a closed-form wrist (weighted Kabsch of the palm and finger-base keypoints) and the joints of
the previous batch's last frame, is solved without the penetration term, then with it (continuation:
with the penalty on from the start, an object that the initial pose puts between the fingers keeps
them on the wrong side). Joints at a limit that the descent pushes outward are held for the step
(active set), so that clamping does not stall LM. Last, a repair stage (`repair_iters`, LM only)
solves again the frames where MuJoCo's collision of the hand's convex geoms finds them deeper than
`repair_depth` in the object or the table, with MuJoCo's contacts as the rows (`retarget.collide`).

Cost per LM iteration: one FK, one penetration query (the accepted step's pose and rows are
reused), the keypoint Jacobian, and for the contact rows one 6 x 6 block per (frame, body) pair
and that pair's body Jacobian only.

The code: `ik_config` (the settings), `ik_problem` (the problem and the terms both solvers share),
`ik_rows` (the contact rows: penetration and attraction), `ik_lm` (the LM solver), and here the
Adam solver and the pass over the sequence.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

import numpy as np
import torch

from unibyd.retarget.ik_config import MIN_LEVER, IKConfig
from unibyd.retarget.ik_lm import lm_batch
from unibyd.retarget.ik_problem import Problem, neighbours, rot_log_small
from unibyd.retarget.ik_rows import Contact, penetration, penetration_depth
from unibyd.retarget.kinematics import HandKinematics, rotation_from_6d, rotation_to_6d, skew

Tensor = torch.Tensor


@dataclasses.dataclass
class IKResult:
    p: np.ndarray  # (T, 3) wrist (root body) positions [m]
    rot: np.ndarray  # (T, 3, 3) wrist rotations
    q: np.ndarray  # (T, V) free joint values
    cost: np.ndarray  # (T,) final objective
    iterations: int  # total over batches


def _adam_batch(
    prob: Problem, p: Tensor, rot: Tensor, q: Tensor, frames: Tensor, all_p: Tensor, all_rot: Tensor, all_q: Tensor
) -> tuple[Tensor, Tensor, Tensor, Tensor, int]:
    """The paper's solver: Adam on (p, r6, q), hard clamp, weighted (non-squared) keypoint distances."""
    cfg, kin = prob.cfg, prob.kin
    nb = neighbours(all_p, all_rot, all_q, frames)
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
        rot_err = 0.5 * (rot_log_small(r, nb.rot_prev) + rot_log_small(r, nb.rot_next))
        dev = torch.cat([p_ - nb.p, rot_err, qc - nb.q], dim=-1)
        per_frame = per_frame + ws * (prob.lever2 * dev**2).sum(-1)
        per_frame = per_frame + cfg.rest_weight * ((qc - prob.q_rest) ** 2).sum(-1)
        if prob.contact is not None:
            bi, bodies, local, _, _, _ = penetration(prob, pose, frames)  # active set; depth recomputed differentiably
            if len(bi):
                xp = pose.pos[bi, bodies] + torch.einsum("aij,aj->ai", pose.rot[bi, bodies], local)
                depth = penetration_depth(prob, xp, frames[bi])
                per_frame = per_frame + cfg.penetration_weight * torch.zeros_like(per_frame).index_add(0, bi, depth**2)
        loss = per_frame.sum()
        loss.backward()
        opt.step()
        with torch.no_grad():
            q_.copy_(kin.clamp(q_))
        if it % 20 == 0:
            mean = float(per_frame.detach().mean())
            if last - mean < cfg.adam_tol:
                break
            last = mean
    with torch.no_grad():
        return p_.detach(), rotation_from_6d(r6).detach(), kin.clamp(q_).detach(), per_frame.detach(), it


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


def _put(
    state: tuple[Tensor, Tensor, Tensor], frames: Tensor, part: tuple[Tensor, Tensor, Tensor]
) -> tuple[Tensor, Tensor, Tensor]:
    """New copies of the sequence's (p, rot, q) with rows `frames` replaced by `part` (the solve
    never writes those tensors in place)."""
    p, rot, q = (x.clone() for x in state)
    p[frames], rot[frames], q[frames] = part
    return p, rot, q


def _start_pose(prob: Problem) -> Tensor:
    """The joint variables the first frame starts from (`IKConfig.init`), (V,)."""
    start = prob.q_rest if prob.cfg.init == "mid" else torch.zeros_like(prob.q_rest)
    return prob.kin.clamp(start.clone())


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
    t = lambda a: torch.as_tensor(np.asarray(a), dtype=dt)
    prob = Problem(kin, torch.as_tensor(body, dtype=torch.long), t(local), t(weights), t(targets), contact, cfg)
    nframes = targets.shape[0]
    # closed-form wrist init: the start pose's sites (in the root frame) onto the targets
    start_q = _start_pose(prob)[None]
    eye = torch.eye(3, dtype=dt)[None]
    start_pose = kin.forward(torch.zeros((1, 3), dtype=dt), eye, start_q)
    src = kin.points(start_pose, prob.body, prob.local)[0]
    rot, p = kabsch(src, prob.targets, t(init_weights))
    q = start_q.expand(nframes, -1).clone()
    iters = 0
    cost = torch.zeros(nframes, dtype=dt)
    batch = _adam_batch if cfg.solver == "adam" else lm_batch
    free = dataclasses.replace(prob, contact=None)
    with torch.no_grad() if cfg.solver == "lm" else torch.enable_grad():
        for start in range(0, nframes, cfg.batch_frames):
            frames = torch.arange(start, min(start + cfg.batch_frames, nframes))
            if start > 0:
                q[frames] = q[start - 1].clone()
            if contact is None:
                pb, rb, qb, cb, it = batch(prob, p[frames], rot[frames], q[frames], frames, p, rot, q)
                p, rot, q = _put((p, rot, q), frames, (pb, rb, qb))
                cost[frames] = cb
            else:
                # continuation: keypoints first, then penetration from there, on the frames where
                # something penetrates (starting with the penalty on, an object that the initial
                # pose puts between the fingers keeps them on the wrong side)
                pb, rb, qb, cb, it = batch(free, p[frames], rot[frames], q[frames], frames, p, rot, q)
                p, rot, q = _put((p, rot, q), frames, (pb, rb, qb))
                cost[frames] = cb
                with torch.no_grad():
                    pen = penetration(prob, kin.forward(pb, rb, qb), frames)
                    # frames that really penetrate, or where a finger should touch and is 1 mm+ off
                    hit = torch.unique(pen[0][(pen[3] > cfg.penetration_margin) | (pen[3] < -1e-3)])
                if len(hit):
                    iters += it
                    sub = frames[hit]
                    if cfg.solver == "lm":
                        pb, rb, qb, cb, it = lm_batch(prob, p[sub], rot[sub], q[sub], sub, p, rot, q, cfg.contact_iters)
                    else:
                        pb, rb, qb, cb, it = batch(prob, p[sub], rot[sub], q[sub], sub, p, rot, q)
                    p, rot, q = _put((p, rot, q), sub, (pb, rb, qb))
                    cost[sub] = cb
            iters += it
            if progress is not None:
                progress(len(frames))
    if contact is not None and contact.collide is not None and cfg.solver == "lm" and cfg.repair_iters > 0:
        with torch.no_grad():
            everything = torch.arange(nframes)
            deep = contact.collide.depth(kin.forward(p, rot, q), everything) > cfg.repair_depth
            bad = everything[torch.as_tensor(deep)]
            repair = dataclasses.replace(prob, collide=True)
            for start in range(0, len(bad), cfg.batch_frames):
                sub = bad[start : start + cfg.batch_frames]
                pb, rb, qb, cb, it = lm_batch(repair, p[sub], rot[sub], q[sub], sub, p, rot, q, cfg.repair_iters)
                p, rot, q = _put((p, rot, q), sub, (pb, rb, qb))
                cost[sub] = cb
                iters += it
    return IKResult(p.numpy(), rot.numpy(), q.numpy(), cost.numpy(), iters)


__all__ = ["MIN_LEVER", "Contact", "IKConfig", "IKResult", "kabsch", "skew", "solve"]
