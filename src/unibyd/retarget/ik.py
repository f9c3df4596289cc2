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
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from typing import Literal

import numpy as np
import torch

from unibyd.retarget.collide import MjContacts
from unibyd.retarget.contact import TorchSdf
from unibyd.retarget.kinematics import HandKinematics, Pose, exp_so3, rotation_from_6d, rotation_to_6d, skew

Tensor = torch.Tensor
TABLE_REACH = 0.1
"""How far below the table top [m] a point still counts as inside the table."""
TABLE_EDGE = 0.03
"""The table's footprint is grown by this [m], more than the points' spacing: no link crosses the
edge between two points."""
MIN_LEVER = 0.03
"""The smallest hinge lever [m] in the smoothness term (a joint that moves no mapped keypoint far)."""


@dataclasses.dataclass(frozen=True)
class IKConfig:
    """Settings of the keypoint IK."""

    solver: Literal["lm", "adam"] = "lm"
    """`lm`: batched Levenberg-Marquardt on analytic Jacobians; `adam`: the paper's Adam solver."""
    max_iters: int = 25
    """LM iterations per batch for the keypoints."""
    contact_iters: int = 25
    """LM iterations per batch for the penetration stage that follows (it starts converged)."""
    tol: float = 1e-3
    """LM: a frame has settled (and is frozen) when an accepted step improves its cost by less than
    this fraction; a batch stops when 99 % of its frames have. (On GRAB `cubesmall_lift`, Shadow:
    1e-5 / 1e-4 / 1e-3 gave 1.1 / 1.1 / 1.2 mm mean fingertip error in 5.4 / 4.7 / 3.9 s.)"""
    adam_tol: float = 1e-5
    """Adam: stop when the mean loss improves by less than this in 20 iterations (paper: 1e-5)."""
    adam_iters: int = 4000
    """Adam iterations per batch at most (paper: 4,000)."""
    lr_wrist: float = 8e-4
    """Adam learning rate of the wrist position and 6-D rotation (paper: 8e-4)."""
    lr_joints: float = 4e-4
    """Adam learning rate of the joint angles (paper: 4e-4)."""
    smooth_weight: float = 2.0
    """Weight of the temporal smoothness term [1/m^2]; wrist rotations count with a 10 cm lever and
    hinge joints with `hinge_lever`, so that all terms are in metres of keypoint motion. (At 10 with
    the hinges' own levers the Barrett's expert on GRAB `cubesmall_lift` has 9 frames of 666 with a
    finger joint over 10 rad/s instead of 58, but the built-in three-finger hand's synthetic pour
    has 31 mm fingertip error instead of 17 and its expert, fully supported, fails from 19 of 20
    start frames: see docs/retarget.md "Where the IK starts, and how smooth it is". That is the
    Jacobi sweep not settling: with `sweep="red_black"` and 50 iterations the pour has 14.7 mm and its
    supported expert succeeds from every start frame.)"""
    hinge_lever: float | None = 0.03
    """Lever [m] of every hinge joint in the smoothness term; None: each hinge's own, the fastest
    mapped keypoint per radian of that joint at mid-range (at least `MIN_LEVER`). 3 cm understates
    the Barrett's spread joints, which swing a 12 cm finger; their own levers alone change little
    (Barrett `cubesmall_lift`, 30 Hz: 62 -> 38 frames with a finger joint over 10 rad/s)."""
    rest_weight: float = 1e-7
    """Weight of the pull to the middle of each joint's range [1/rad^2]: negligible beside 0.1 mm
    of fingertip error, it only picks a posture where the keypoints leave joints undetermined."""
    init: Literal["mid", "home"] = "mid"
    """Joint angles the first frame's solve starts from (later batches start from the frame before):
    `mid`, the middle of each joint's range, or `home`, the construction pose (every joint at 0
    clamped into its range: the hand as its designer drew it). On GRAB `cubesmall_lift` the Barrett's
    index finger, started at mid-range (its spread at 90 deg, a saddle), curls on to 2.2-2.8 rad
    beside the thumb and presses the cube into the table (a lower fingertip error than opposing the
    thumb: 12.8 against 23.5 mm); from home it closes towards the thumb, and the expert's own actions keep
    the cube on its track for 63 steps instead of 24 (Retarget replay, 30 Hz). Neither start is
    better everywhere: grasps that hold (`benchmarks/grasp_hold.py`, 4 lifted GRAB sequences x 5 hands
    x 8 frames) 65 of 160 from home, 59 from mid, but the built-in three-finger hand's synthetic pour
    has 40 mm fingertip error from home against 17 from mid."""
    penetration_weight: float = 3000.0
    """Weight of penetration into the object and the table [1/m^2]."""
    penetration_margin: float = 0.003
    """Distance [m] kept between the hand's collision points and the object / table. (GRAB
    `cubesmall_lift`, Shadow: 2 / 3 mm gave 5.4 / 3.5 mm deepest MuJoCo penetration at 3.2 / 3.6 mm
    mean fingertip error.)"""
    attract_weight: float = 0.0
    """Weight [1/m^2] of a pull that brings a finger the human touches the object with onto its
    surface (`Contact.attract`): its link's nearest collision point to `penetration_margin` from the
    surface; LM only. Keypoints put a robot fingertip where the human's is, a pad's thickness and a
    finger's shape off the object. Off by default: at 300, GRAB `cubesmall_lift` / Inspire has the
    middle finger's link within 4 mm of the cube in 98 % of its contact frames (76 % without), but
    the grasps that hold in physics (`benchmarks/grasp_hold.py`, 5 hands x 4 objects x 8 grasps) go
    from 59 to 61 of 160 (Barrett 12 -> 9, Allegro 13 -> 16) while the IK takes 7-75 % longer."""
    attract_reach: float = 0.03
    """Pull only links whose nearest point is within this distance of the object [m] (a human finger
    on the object can leave a robot finger of another shape far from it; pulling it across would
    wreck the rest of the pose)."""
    batch_frames: int = 512
    """Frames optimised together."""
    sweep: Literal["jacobi", "red_black"] = "jacobi"
    """How LM (one small system per frame) meets the smoothness term, which couples each frame to its
    neighbours: `jacobi` moves every frame at once towards its neighbours' current solutions;
    `red_black` moves the even frames, then the odd ones towards the even ones' new solutions (a
    Gauss-Seidel sweep, each frame moving every other iteration)."""
    repair_iters: int = 25
    """LM iterations of the repair stage (0: none; LM only): after the contact stage, the frames where
    MuJoCo's collision of the hand's convex geoms with the object's pieces and the table finds a
    penetration deeper than `repair_depth` are solved again with MuJoCo's contacts as the rows in
    place of the distance-field ones (a thin object part can cross a link between two of the
    distance-field points; `retarget.collide`)."""
    repair_depth: float = 0.005
    """Penetration [m] by MuJoCo's collision above which a frame is repaired. At 1 mm every GRAB
    `cubesmall_lift` expert came out under 1 mm deep (from 1.8-3.5 mm), but UniBYD trained on the
    Panda's repaired expert stayed at 0 % through 500 epochs (seed 0) where the unrepaired one, run
    as a control the same day, reached 100 %: shallow penetrations are left as they are (the
    issue's bar is 5 mm), deep ones repaired."""


@dataclasses.dataclass
class Contact:
    """What the hand must not penetrate, per frame of the sequence."""

    sdf: TorchSdf | None  # the object's signed distance in its frame
    obj_pos: Tensor  # (T, 3)
    obj_rot: Tensor  # (T, 3, 3)
    table: tuple[float, float, float, float, float] | None  # `sim.table.Table.terms`: x, y, top, half x, half y [m]
    body: Tensor  # (P,) hand bodies of the collision points
    local: Tensor  # (P, 3) their body-frame positions
    radius: float  # object bounding radius [m] (cull points farther than this from its origin)
    attract: Tensor | None = None  # (T, L) bool: body l should touch the object at frame t
    collide: MjContacts | None = None  # MuJoCo's contacts, for the repair stage (`IKConfig.repair_iters`)

    def __post_init__(self) -> None:
        """Layout for culling: the points of each body split into spatially compact chunks of at
        most `CHUNK` points (a forearm is mostly far from the table even when its end is on it);
        per chunk its body (L,), its points padded to `CHUNK` (L, CHUNK, 3) (padding: the chunk's
        centre, masked out by `group_valid` (L, CHUNK)), and its bounding sphere (centre (L, 3) in
        the body frame, radius (L,))."""
        chunks: list[Tensor] = []  # rows of `local`, one spatially compact chunk each
        for b in torch.unique(self.body):
            chunks.extend(_split(self.local, torch.nonzero(self.body == b)[:, 0]))
        n = len(chunks)
        self.group_body = torch.stack([self.body[c[0]] for c in chunks]) if n else torch.zeros(0, dtype=torch.long)
        self.group_centre = self.local.new_zeros((n, 3))
        self.group_radius = self.local.new_zeros(n)
        self.group_padded = self.local.new_zeros((n, CHUNK, 3))
        self.group_valid = torch.zeros((n, CHUNK), dtype=torch.bool)
        for i, rows in enumerate(chunks):
            pts = self.local[rows]
            centre = 0.5 * (pts.amin(0) + pts.amax(0))
            self.group_centre[i], self.group_radius[i] = centre, torch.linalg.norm(pts - centre, dim=-1).max()
            self.group_padded[i] = centre
            self.group_padded[i, : len(rows)] = pts
            self.group_valid[i, : len(rows)] = True
        # the points of every body that is ever attracted, padded to one row each (others: empty)
        nb = int(self.body.max()) + 1 if len(self.body) else 0
        nb = max(nb, self.attract.shape[1] if self.attract is not None else 0)
        wanted = self.attract.any(0).tolist() if self.attract is not None else []
        per = [torch.nonzero(self.body == b)[:, 0] if b < len(wanted) and wanted[b] else None for b in range(nb)]
        width = max((len(r) for r in per if r is not None), default=0)
        self.body_points = self.local.new_zeros((nb, width, 3))
        self.body_valid = torch.zeros((nb, width), dtype=torch.bool)
        for b, rows in enumerate(per):
            if rows is not None:
                self.body_points[b, : len(rows)] = self.local[rows]
                self.body_valid[b, : len(rows)] = True


CHUNK = 48
"""Most collision points in one culling chunk."""
CULL_SLACK = 0.003
"""Added to a chunk's bounding radius [m] when its centre's grid distance decides that it is clear."""


def _split(points: Tensor, rows: Tensor) -> list[Tensor]:
    """`rows` of `points` split in halves along their longest extent until at most `CHUNK` each."""
    if len(rows) <= CHUNK:
        return [rows]
    p = points[rows]
    axis = int(torch.argmax(p.amax(0) - p.amin(0)))
    order = rows[torch.argsort(p[:, axis])]
    half = len(order) // 2
    return _split(points, order[:half]) + _split(points, order[half:])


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
    collide: bool = False  # add MuJoCo's contacts (`Contact.collide`) to the rows

    def __post_init__(self) -> None:
        lo, hi = self.kin.lower, self.kin.upper
        mid = torch.where(torch.isfinite(lo) & torch.isfinite(hi), 0.5 * (lo + hi), torch.zeros_like(lo))
        self.q_rest = mid
        lever_q = torch.where(self.kin.is_slide[self.kin._indep_cols], 1.0, self._hinge_levers()).to(lo.dtype)
        self.lever2 = torch.cat([torch.ones(3, dtype=lo.dtype), torch.full((3,), 0.01, dtype=lo.dtype), lever_q**2])

    def _hinge_levers(self) -> Tensor:
        """Each variable's smoothness lever [m] (V,) as a hinge (`IKConfig.hinge_lever`)."""
        dt = self.kin.lower.dtype
        if self.cfg.hinge_lever is not None:
            return torch.full((self.kin.nv,), self.cfg.hinge_lever, dtype=dt)
        q = self.kin.clamp(self.q_rest.clone())[None]
        pose = self.kin.forward(torch.zeros((1, 3), dtype=dt), torch.eye(3, dtype=dt)[None], q)
        x = self.kin.points(pose, self.body, self.local)
        reach = self.kin.jacobian(pose, q, self.body, x)[0, :, :, 6:].norm(dim=1).amax(dim=0)  # (V,)
        return reach.clamp_min(MIN_LEVER)


Pen = tuple[Tensor, Tensor, Tensor, Tensor, Tensor, Tensor]


def _penetration(prob: _Problem, pose: Pose, frames: Tensor) -> Pen:
    """Active contact rows: (frame-in-batch (A,), body (A,), body-frame point (A, 3), depth below the
    margin (A,), world outward normal (A, 3), weight (A,)); each row costs `weight depth^2`.
    Penetration rows: depth > 0 (violated). Attraction rows (`Contact.attract`): the nearest point of
    a body that should touch the object, depth < 0 (it is farther than the margin).

    Chunks of points whose bounding sphere is clear of the object (by the object's distance at the
    sphere's centre) and of the table are skipped whole; the others are moved with one batched
    product per (frame, chunk) pair."""
    c = prob.contact
    assert c is not None
    margin = prob.cfg.penetration_margin
    rot, pos = pose.rot[:, c.group_body], pose.pos[:, c.group_body]  # (B, L, 3, 3), (B, L, 3)
    centre = pos + torch.einsum("blij,lj->bli", rot, c.group_centre)
    reach = c.group_radius + margin
    out_b, out_k, out_local, out_depth, out_n = [], [], [], [], []

    def emit(bi: Tensor, ki: Tensor, d: Tensor, n: Callable[[Tensor, Tensor], Tensor]) -> None:
        """Rows of the points of the (frame, chunk) pairs `bi, ki` (N,) whose distances `d` (N, CHUNK)
        are below the margin; `n(pair, slot)` gives their world normals."""
        pair, slot = torch.nonzero((d < margin) & c.group_valid[ki], as_tuple=True)
        out_b.append(bi[pair])
        out_k.append(c.group_body[ki[pair]])
        out_local.append(c.group_padded[ki[pair], slot])
        out_depth.append(margin - d[pair, slot])
        out_n.append(n(pair, slot))

    def moved(bi: Tensor, ki: Tensor, r: Tensor, t: Tensor) -> Tensor:
        """The chunks' points (N, CHUNK, 3) under rotations `r` (N, 3, 3) and translations `t` (N, 3)."""
        return torch.baddbmm(t[:, None, :], c.group_padded[ki], r.transpose(1, 2))

    mujoco_rows = prob.collide and c.collide is not None  # they replace the distance-field rows
    sdf = c.sdf
    obj, obj_rot = c.obj_pos[frames], c.obj_rot[frames]  # (B, 3), (B, 3, 3)
    if sdf is not None and not mujoco_rows:
        # the sphere test on the object's distance field (1-Lipschitz; slack for the interpolation
        # and for the grid's far values, upper bounds within about a millimetre), or on its
        # bounding sphere where the centre is off the grid
        # (the grid is queried only for the chunks within reach of the object's bounding sphere: a
        # chunk whose centre is farther than that from the surface has no point within the margin)
        slack = sdf.step + CULL_SLACK
        dist_o = torch.linalg.norm(centre - obj[:, None], dim=-1)
        cb, ck = torch.nonzero(dist_o < reach + c.radius + slack, as_tuple=True)
        dc = sdf.distance(torch.einsum("nji,nj->ni", obj_rot[cb], centre[cb, ck] - obj[cb]))
        near = torch.where(torch.isfinite(dc), dc < reach[ck] + slack, dist_o[cb, ck] < reach[ck] + c.radius)
        bi, ki = cb[near], ck[near]
        if len(bi):
            ro = obj_rot[bi].transpose(1, 2)  # world -> object frame
            r = ro @ rot[bi, ki]
            t = torch.einsum("nij,nj->ni", ro, pos[bi, ki] - obj[bi])
            local_pts = moved(bi, ki, r, t)
            d = sdf.distance(local_pts)  # (N, CHUNK); the gradient only where a row is emitted

            def object_normal(pair: Tensor, slot: Tensor) -> Tensor:
                nw = torch.einsum("aij,aj->ai", obj_rot[bi[pair]], sdf.gradient(local_pts[pair, slot]))
                return nw / torch.linalg.norm(nw, dim=-1, keepdim=True).clamp_min(1e-9)

            emit(bi, ki, d, object_normal)
    if sdf is not None and c.attract is not None and prob.cfg.attract_weight > 0:
        grid = sdf

        def object_depth(fb: Tensor, x: Tensor) -> tuple[Tensor, Tensor]:
            r = obj_rot[fb]  # (Q, 3, 3)
            d, grad = grid.query(torch.einsum("qji,qj->qi", r, x - obj[fb]))
            n = torch.einsum("qij,qj->qi", r, grad)
            return d, n / torch.linalg.norm(n, dim=-1, keepdim=True).clamp_min(1e-9)

        _attraction(prob, pose, frames, object_depth, (out_b, out_k, out_local, out_depth, out_n))
    if c.table is not None and not mujoco_rows:
        table = c.table
        near = _table_distance(centre, table, grow=reach) < reach
        bi, ki = torch.nonzero(near, as_tuple=True)
        if len(bi):
            # heights of the points alone where a chunk's sphere lies over the footprint (most do)
            cx, cy, top, hx, hy = table
            cn, rn = centre[bi, ki], c.group_radius[ki]
            inner = (torch.abs(cn[:, 0] - cx) + rn < hx + TABLE_EDGE) & (
                torch.abs(cn[:, 1] - cy) + rn < hy + TABLE_EDGE
            )
            z = pos[bi, ki, 2:3] + torch.bmm(c.group_padded[ki], rot[bi, ki, 2, :, None])[..., 0]  # (N, CHUNK)
            d = torch.where(z > top - TABLE_REACH, z - top, torch.full_like(z, float("inf")))
            if not bool(inner.all()):
                o = ~inner
                d[o] = _table_distance(moved(bi[o], ki[o], rot[bi[o], ki[o]], pos[bi[o], ki[o]]), table)
            up = pose.pos.new_tensor([0.0, 0.0, 1.0])
            emit(bi, ki, d, lambda pair, slot: up.expand(len(pair), 3))
    if mujoco_rows:
        assert c.collide is not None
        for out, rows in zip((out_b, out_k, out_local, out_depth, out_n), c.collide.rows(pose, frames), strict=True):
            out.append(rows)
    if not out_b:
        e = torch.zeros(0, dtype=torch.long)
        z = pose.pos.new_zeros((0, 3))
        return e, e, z, pose.pos.new_zeros(0), z, pose.pos.new_zeros(0)
    depth = torch.cat(out_depth)
    weight = torch.where(depth > 0, depth.new_tensor(prob.cfg.penetration_weight), prob.cfg.attract_weight)
    return torch.cat(out_b), torch.cat(out_k), torch.cat(out_local), depth, torch.cat(out_n), weight


def _attraction(
    prob: _Problem, pose: Pose, frames: Tensor, object_depth: Callable, out: tuple[list[Tensor], ...]
) -> None:
    """Append to `out` the attraction rows of the batch `frames`: for every (frame, body) that should
    touch the object, its collision point nearest to the object if that is farther than the margin
    and within `attract_reach`."""
    c, cfg = prob.contact, prob.cfg
    assert c is not None and c.attract is not None
    fb, body = torch.nonzero(c.attract[frames], as_tuple=True)
    if not len(fb):
        return
    pts, valid = c.body_points[body], c.body_valid[body]  # (A, W, 3), (A, W)
    x = pose.pos[fb, body][:, None] + torch.einsum("aij,awj->awi", pose.rot[fb, body], pts)
    w = pts.shape[1]
    d, n = object_depth(fb.repeat_interleave(w), x.reshape(-1, 3))
    d = torch.where(valid.reshape(-1) & torch.isfinite(d), d, torch.full_like(d, float("inf"))).reshape(-1, w)
    best = torch.argmin(d, dim=1)
    rows = torch.arange(len(fb))
    dmin = d[rows, best]
    far = (dmin > cfg.penetration_margin) & (dmin < cfg.attract_reach)
    out_b, out_k, out_local, out_depth, out_n = out
    out_b.append(fb[far])
    out_k.append(body[far])
    out_local.append(pts[rows, best][far])
    out_depth.append(cfg.penetration_margin - dmin[far])
    out_n.append(n.reshape(-1, w, 3)[rows, best][far])


def _table_distance(x: Tensor, table: tuple[float, float, float, float, float], grow: Tensor | float = 0.0) -> Tensor:
    """Height above the table top (...) [m] of points (..., 3) over the table's footprint and less
    than `TABLE_REACH` below its top; +inf elsewhere (a hand beside or far under the table, as GRAB
    hands start, does not touch it; a link that pierces the slab is pushed up even past its bottom)."""
    cx, cy, top, hx, hy = table
    edge = TABLE_EDGE
    over = (torch.abs(x[..., 0] - cx) < hx + edge + grow) & (torch.abs(x[..., 1] - cy) < hy + edge + grow)
    over &= x[..., 2] > top - TABLE_REACH - grow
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
        0.5 * (p[prev] + p[nxt]),
        rot[prev],
        rot[nxt],
        0.5 * (q[prev] + q[nxt]),
        torch.full_like(frames, 1.0 if n > 1 else 0.0, dtype=p.dtype),
    )


def _pose_cost(prob: _Problem, pose: Pose, q: Tensor, frames: Tensor, pen: Pen | None) -> Tensor:
    """The part (B,) of the LM objective that depends on the configuration alone: weighted keypoint
    errors, the posture pull and the penetration rows `pen` of `pose`."""
    x = prob.kin.points(pose, prob.body, prob.local)
    cost = (prob.weights * ((x - prob.targets[frames]) ** 2).sum(-1)).sum(-1)
    cost = cost + prob.cfg.rest_weight * ((q - prob.q_rest) ** 2).sum(-1)
    if pen is not None:
        bi, _, _, depth, _, weight = pen
        cost = cost + torch.zeros_like(cost).index_add(0, bi, weight * depth**2)
    return cost


def _smooth_residual(p: Tensor, rot: Tensor, q: Tensor, nb: _Neighbours) -> Tensor:
    """Deviation (B, n) of each frame from the mean of its neighbours (rotations as vectors)."""
    rot_err = 0.5 * (_rot_log_small(rot, nb.rot_prev) + _rot_log_small(rot, nb.rot_next))
    return torch.cat([p - nb.p, rot_err, q - nb.q], dim=-1)


def _smooth_cost(prob: _Problem, p: Tensor, rot: Tensor, q: Tensor, nb: _Neighbours) -> Tensor:
    """The temporal smoothness part (B,) of the LM objective."""
    return prob.cfg.smooth_weight * nb.w * (prob.lever2 * _smooth_residual(p, rot, q, nb) ** 2).sum(-1)


class _PoseTerms:
    """The configuration-dependent parts of an LM batch's objective and normal equations for the
    frames that `pose` and `pen` describe; a frame whose step was rejected keeps its configuration,
    so its terms are reused and only the neighbours' smoothness part is rebuilt."""

    def __init__(self, prob: _Problem, pose: Pose, q: Tensor, frames: Tensor, pen: Pen | None) -> None:
        self.prob = prob
        self.pose, self.pen = pose, pen
        self.cost = _pose_cost(prob, pose, q, frames, pen)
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


def _lm_batch(
    prob: _Problem,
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
    terms = _PoseTerms(prob, pose, q, frames, _penetration(prob, pose, frames) if prob.contact is not None else None)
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
        nb = _neighbours(gp, grot, gq, fr)
        ca = terms.cost + _smooth_cost(prob, pa, ra, qa, nb)
        h, g = _normal_equations(prob, terms, pa, ra, qa, nb)
        la = lam[idx]
        diag = torch.diagonal(h, dim1=-2, dim2=-1)
        damped = h + (la[:, None] * (diag + 1e-6))[..., None] * eye
        step = -torch.linalg.solve(damped, g[..., None])[..., 0]
        p_new = pa + step[:, :3]
        rot_new = exp_so3(step[:, 3:6]) @ ra
        q_new = kin.clamp(qa + step[:, 6:])
        pose_new = kin.forward(p_new, rot_new, q_new)
        pen_new = _penetration(prob, pose_new, fr) if prob.contact is not None else None
        pc_new = _pose_cost(prob, pose_new, q_new, fr, pen_new)
        cost_new = pc_new + _smooth_cost(prob, p_new, rot_new, q_new, nb)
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
    prob: _Problem, pose: Pose, q: Tensor, frames: Tensor, pen: Pen | None
) -> tuple[Tensor, Tensor]:
    """Gauss-Newton `H = J^T W J` (B, n, n) and gradient `g = J^T W r` (B, n) of the objective's
    configuration-dependent part (`_pose_cost`)."""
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
    prob: _Problem, terms: _PoseTerms, p: Tensor, rot: Tensor, q: Tensor, nb: _Neighbours
) -> tuple[Tensor, Tensor]:
    """The LM normal equations (B, n, n), (B, n): the configuration terms plus the smoothness to the
    neighbours, with the joints held at a limit (active set) removed."""
    ws = (prob.cfg.smooth_weight * nb.w)[:, None]
    h = terms.h + ws[..., None] * torch.diag(prob.lever2)
    g = terms.g + ws * prob.lever2 * _smooth_residual(p, rot, q, nb)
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


def _adam_batch(
    prob: _Problem, p: Tensor, rot: Tensor, q: Tensor, frames: Tensor, all_p: Tensor, all_rot: Tensor, all_q: Tensor
) -> tuple[Tensor, Tensor, Tensor, Tensor, int]:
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
            bi, bodies, local, _, _, _ = _penetration(prob, pose, frames)  # active set; depth recomputed differentiably
            if len(bi):
                xp = pose.pos[bi, bodies] + torch.einsum("aij,aj->ai", pose.rot[bi, bodies], local)
                depth = _depth(prob, xp, frames[bi])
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


def _put(
    state: tuple[Tensor, Tensor, Tensor], frames: Tensor, part: tuple[Tensor, Tensor, Tensor]
) -> tuple[Tensor, Tensor, Tensor]:
    """New copies of the sequence's (p, rot, q) with rows `frames` replaced by `part` (the solve
    never writes those tensors in place)."""
    p, rot, q = (x.clone() for x in state)
    p[frames], rot[frames], q[frames] = part
    return p, rot, q


def _start_pose(prob: _Problem) -> Tensor:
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
    prob = _Problem(kin, torch.as_tensor(body, dtype=torch.long), t(local), t(weights), t(targets), contact, cfg)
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
    batch = _adam_batch if cfg.solver == "adam" else _lm_batch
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
                    pen = _penetration(prob, kin.forward(pb, rb, qb), frames)
                    # frames that really penetrate, or where a finger should touch and is 1 mm+ off
                    hit = torch.unique(pen[0][(pen[3] > cfg.penetration_margin) | (pen[3] < -1e-3)])
                if len(hit):
                    iters += it
                    sub = frames[hit]
                    if cfg.solver == "lm":
                        pb, rb, qb, cb, it = _lm_batch(
                            prob, p[sub], rot[sub], q[sub], sub, p, rot, q, cfg.contact_iters
                        )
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
                pb, rb, qb, cb, it = _lm_batch(repair, p[sub], rot[sub], q[sub], sub, p, rot, q, cfg.repair_iters)
                p, rot, q = _put((p, rot, q), sub, (pb, rb, qb))
                cost[sub] = cb
                iters += it
    return IKResult(p.numpy(), rot.numpy(), q.numpy(), cost.numpy(), iters)


__all__ = ["Contact", "IKConfig", "IKResult", "kabsch", "skew", "solve"]
