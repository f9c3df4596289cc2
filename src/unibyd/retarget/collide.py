"""MuJoCo's own collision detection as penetration rows of the IK (its repair stage).

The IK's distance-field rows (`ik_rows.penetration`) test points on the hand's links against the
object. A thin part of an object — a mug's handle — can cross a link between two of those points,
and MuJoCo, colliding the convex hulls themselves, then reports a deep penetration that the points
never see (GRAB `mug_drink_1`, Inspire: 10.7 mm by MuJoCo where the deepest point was 2 mm inside).
`MjContacts` poses the task scene (hand, object, table) at each frame and turns every hand-object
and hand-table contact that MuJoCo finds closer than the margin into a row of the same form: the
contact point fixed on the hand's body, the direction that separates the hand, the depth below the
margin.
"""

from __future__ import annotations

import mujoco
import numpy as np
import torch

from unibyd.retarget.kinematics import HandKinematics, Pose
from unibyd.sim.scene import Scene

Tensor = torch.Tensor


class MjContacts:
    """Contacts of one hand of `scene` (side `side`) posed by `kin`'s poses, with the object at
    `obj_pos` (T, 3) [m] / `obj_quat` (T, 4) (wxyz) and joint angle `obj_angle` (T,) [rad] (articulated
    objects) at frame t; reported below `margin` [m]."""

    def __init__(
        self,
        scene: Scene,
        side: str,
        kin: HandKinematics,
        obj_pos: np.ndarray,
        obj_quat: np.ndarray,
        margin: float,
        obj_angle: np.ndarray | None = None,
    ):
        self.scene, self.side, self.kin, self.margin = scene, side, kin, margin
        self.obj_pos, self.obj_quat, self.obj_angle = obj_pos, obj_quat, obj_angle
        m = scene.model
        geoms = scene.hand_geoms[side]
        m.geom_margin[geoms] = margin  # MuJoCo reports pairs closer than the larger of their margins
        hand = kin.hand.model
        prefix = f"{side}/"
        self.hand_body = np.full(m.ngeom, -1, dtype=np.int64)  # scene geom -> hand-model body (-1: not the hand's)
        for g in geoms:
            name = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, int(m.geom_bodyid[g])) or ""
            self.hand_body[g] = hand.body(name.removeprefix(prefix)).id
        self.other = np.zeros(m.ngeom, dtype=bool)  # the object's pieces and the table
        self.other[scene.object_geoms] = True
        if scene.table_geom >= 0:
            self.other[scene.table_geom] = True
        self.data = mujoco.MjData(m)

    def _contacts(self, pose: Pose, frames: Tensor):
        """Per configuration b of `pose` (at sequence frame `frames[b]`): the collided `MjData`'s
        relevant contacts as (hand geom is geom1 (C,), hand body (C,), dist (C,), pos (C, 3), normal
        from geom1 to geom2 (C, 3))."""
        m, d = self.scene.model, self.data
        qpos = self.kin.pose_qpos(pose)
        for b, t in enumerate(frames.tolist()):
            angle = None if self.obj_angle is None else self.obj_angle[t]
            self.scene.set_pose(d, {self.side: qpos[b]}, self.obj_pos[t], self.obj_quat[t], angle)
            mujoco.mj_kinematics(m, d)
            mujoco.mj_collision(m, d)
            n = d.ncon
            if not n:
                yield b, None
                continue
            g1, g2 = d.contact.geom1[:n], d.contact.geom2[:n]
            first = self.hand_body[g1] >= 0
            hand_geom = np.where(first, g1, g2)
            keep = (self.hand_body[hand_geom] >= 0) & self.other[np.where(first, g2, g1)]
            keep &= d.contact.dist[:n] < self.margin
            if not keep.any():
                yield b, None
                continue
            yield (
                b,
                (
                    first[keep],
                    self.hand_body[hand_geom[keep]],
                    d.contact.dist[:n][keep].copy(),
                    d.contact.pos[:n][keep].copy(),
                    d.contact.frame[:n, :3][keep].copy(),
                ),
            )

    def depth(self, pose: Pose, frames: Tensor) -> np.ndarray:
        """Deepest penetration (B,) [m] (0 when none) of the hand into the object or the table."""
        out = np.zeros(len(frames))
        for b, c in self._contacts(pose, frames):
            if c is not None:
                out[b] = max(0.0, float(-c[2].min()))
        return out

    def rows(self, pose: Pose, frames: Tensor) -> tuple[Tensor, Tensor, Tensor, Tensor, Tensor]:
        """Rows in `ik_rows.penetration`'s layout: configuration (A,), hand body (A,), contact point in the
        body's frame (A, 3), depth below the margin (A,), world direction that separates the hand (A, 3).
        MuJoCo's contact point lies midway between the surfaces; its normal points from geom1 to
        geom2, so the hand separates along it when it is geom2 and against it when geom1."""
        bs, bodies, dists, points, normals = [], [], [], [], []
        for b, c in self._contacts(pose, frames):
            if c is None:
                continue
            first, body, dist, pos, normal = c
            bs.append(np.full(len(body), b))
            bodies.append(body)
            dists.append(dist)
            points.append(pos)
            normals.append(np.where(first[:, None], -normal, normal))
        dt = pose.pos.dtype
        if not bs:
            e = torch.zeros(0, dtype=torch.long)
            z = pose.pos.new_zeros((0, 3))
            return e, e, z, pose.pos.new_zeros(0), z
        bi, body = torch.as_tensor(np.concatenate(bs)), torch.as_tensor(np.concatenate(bodies))
        x = torch.as_tensor(np.concatenate(points), dtype=dt)
        local = torch.einsum("aji,aj->ai", pose.rot[bi, body], x - pose.pos[bi, body])
        depth = self.margin - torch.as_tensor(np.concatenate(dists), dtype=dt)
        return bi, body, local, depth, torch.as_tensor(np.concatenate(normals), dtype=dt)
