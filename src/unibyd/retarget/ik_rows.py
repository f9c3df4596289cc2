"""The keypoint IK's contact rows (`retarget.ik`): the hand's collision points that come closer than
the margin to the object (its distance field) or the table, and the attraction rows of links that
should touch the object; each row costs `weight depth^2`. Points are culled in spatially compact
chunks by their bounding spheres."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from typing import TYPE_CHECKING

import torch

from unibyd.retarget.collide import MjContacts
from unibyd.retarget.contact import TorchSdf
from unibyd.retarget.kinematics import Pose

if TYPE_CHECKING:
    from unibyd.retarget.ik_problem import Problem

Tensor = torch.Tensor
TABLE_REACH = 0.1
"""How far below the table top [m] a point still counts as inside the table."""
TABLE_EDGE = 0.03
"""The table's footprint is grown by this [m], more than the points' spacing: no link crosses the
edge between two points."""


@dataclasses.dataclass
class PartTrack:
    """A further rigid part of the object (an articulated object's moving part) over the sequence."""

    sdf: TorchSdf  # its signed distance in its own frame
    pos: Tensor  # (T, 3) its frame's origin [m], world
    rot: Tensor  # (T, 3, 3) its frame's orientation, world
    radius: float  # its bounding radius about its origin [m]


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
    parts: tuple[PartTrack, ...] = ()  # further rigid parts (an articulated object's lid), posed per frame

    def surfaces(self) -> list[tuple[TorchSdf, Tensor, Tensor, float]]:
        """Every part's (distance grid, position (T, 3), rotation (T, 3, 3), bounding radius [m])."""
        base = [(self.sdf, self.obj_pos, self.obj_rot, self.radius)] if self.sdf is not None else []
        return base + [(p.sdf, p.pos, p.rot, p.radius) for p in self.parts]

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


Pen = tuple[Tensor, Tensor, Tensor, Tensor, Tensor, Tensor]


def penetration(prob: Problem, pose: Pose, frames: Tensor) -> Pen:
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
    surfaces = c.surfaces()
    for sdf, part_pos, part_rot, radius in surfaces if not mujoco_rows else []:
        obj, obj_rot = part_pos[frames], part_rot[frames]  # (B, 3), (B, 3, 3)
        # the sphere test on the part's distance field (1-Lipschitz; slack for the interpolation
        # and for the grid's far values, upper bounds within about a millimetre), or on its
        # bounding sphere where the centre is off the grid
        # (the grid is queried only for the chunks within reach of the part's bounding sphere: a
        # chunk whose centre is farther than that from the surface has no point within the margin)
        slack = sdf.step + CULL_SLACK
        dist_o = torch.linalg.norm(centre - obj[:, None], dim=-1)
        cb, ck = torch.nonzero(dist_o < reach + radius + slack, as_tuple=True)
        dc = sdf.distance(torch.einsum("nji,nj->ni", obj_rot[cb], centre[cb, ck] - obj[cb]))
        near = torch.where(torch.isfinite(dc), dc < reach[ck] + slack, dist_o[cb, ck] < reach[ck] + radius)
        bi, ki = cb[near], ck[near]
        if len(bi):
            ro = obj_rot[bi].transpose(1, 2)  # world -> part frame
            r = ro @ rot[bi, ki]
            t = torch.einsum("nij,nj->ni", ro, pos[bi, ki] - obj[bi])
            local_pts = moved(bi, ki, r, t)
            d = sdf.distance(local_pts)  # (N, CHUNK); the gradient only where a row is emitted

            def object_normal(pair: Tensor, slot: Tensor) -> Tensor:
                nw = torch.einsum("aij,aj->ai", obj_rot[bi[pair]], sdf.gradient(local_pts[pair, slot]))  # noqa: B023
                return nw / torch.linalg.norm(nw, dim=-1, keepdim=True).clamp_min(1e-9)

            emit(bi, ki, d, object_normal)  # `emit` calls `object_normal` at once
    if surfaces and c.attract is not None and prob.cfg.attract_weight > 0:

        def object_depth(fb: Tensor, x: Tensor) -> tuple[Tensor, Tensor]:
            """The nearest part's distance (Q,) and world outward normal (Q, 3) at points `x` (Q, 3)."""
            best_d, best_n = None, None
            for grid, part_pos, part_rot, _ in surfaces:
                r = part_rot[frames][fb]  # (Q, 3, 3)
                d, grad = grid.query(torch.einsum("qji,qj->qi", r, x - part_pos[frames][fb]))
                n = torch.einsum("qij,qj->qi", r, grad)
                n = n / torch.linalg.norm(n, dim=-1, keepdim=True).clamp_min(1e-9)
                if best_d is None or best_n is None:
                    best_d, best_n = d, n
                else:
                    closer = d < best_d
                    best_d, best_n = torch.where(closer, d, best_d), torch.where(closer[:, None], n, best_n)
            assert best_d is not None and best_n is not None
            return best_d, best_n

        attraction(prob, pose, frames, object_depth, (out_b, out_k, out_local, out_depth, out_n))
    if c.table is not None and not mujoco_rows:
        table = c.table
        near = table_distance(centre, table, grow=reach) < reach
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
                d[o] = table_distance(moved(bi[o], ki[o], rot[bi[o], ki[o]], pos[bi[o], ki[o]]), table)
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


def attraction(
    prob: Problem, pose: Pose, frames: Tensor, object_depth: Callable, out: tuple[list[Tensor], ...]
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


def table_distance(x: Tensor, table: tuple[float, float, float, float, float], grow: Tensor | float = 0.0) -> Tensor:
    """Height above the table top (...) [m] of points (..., 3) over the table's footprint and less
    than `TABLE_REACH` below its top; +inf elsewhere (a hand beside or far under the table, as GRAB
    hands start, does not touch it; a link that pierces the slab is pushed up even past its bottom)."""
    cx, cy, top, hx, hy = table
    edge = TABLE_EDGE
    over = (torch.abs(x[..., 0] - cx) < hx + edge + grow) & (torch.abs(x[..., 1] - cy) < hy + edge + grow)
    over &= x[..., 2] > top - TABLE_REACH - grow
    return torch.where(over, x[..., 2] - top, torch.full_like(x[..., 2], float("inf")))


def penetration_depth(prob: Problem, x: Tensor, frames: Tensor) -> Tensor:
    """Differentiable penetration depth below the margin (A,) of world points `x` (A, 3)."""
    c = prob.contact
    assert c is not None
    margin = prob.cfg.penetration_margin
    depth = x.new_zeros(x.shape[0])
    for sdf, part_pos, part_rot, _ in c.surfaces():
        local = torch.einsum("aji,aj->ai", part_rot[frames], x - part_pos[frames])
        d, _ = sdf.query(local)
        depth = torch.maximum(depth, torch.where(torch.isfinite(d), margin - d, depth))
    if c.table is not None:
        depth = torch.maximum(depth, margin - table_distance(x, c.table))
    return torch.clamp(depth, min=0.0)
