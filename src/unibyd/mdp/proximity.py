"""Distance from each fingertip's link to the object, for the contact count of the training's
failure test (`TerminationConfig.contact_near`).

MuJoCo reports a contact only where two geoms overlap, so a finger resting on the object a
millimetre off (where the retargeting's margin leaves it, `IKConfig.penetration_margin`) has no
contact, and a grasp that holds the object can show fewer contact regions than the expert's fingers
touch: on the synthetic two-hand `lift_large`, the expert's own actions, which carry the box through
the whole evaluation from frame 0, touch it with two thumbs for most of the lift (2 regions, N_min is
3). Counting a finger whose fingertip link is within a few millimetres as in contact (ManipTrans's
5 mm reading of "contact", `../shared/NOTES-peers.md`) makes that grasp count.

How: points on the collision surface of each fingertip link (`retarget.contact.hand_surface_points`,
`spacing` apart), moved by the link frames that the scene's sensors report, looked up in the object's
distance grid (`retarget.pipeline.object_sdf`, the one the retargeting uses and caches). The result
over-estimates the exact link-object distance by at most about the points' spacing (tested against
`mj_geomDistance`).
"""

from __future__ import annotations

import mujoco
import numpy as np
import torch
from torch import Tensor

from unibyd.human.objects import ObjectShape
from unibyd.retarget.contact import TorchSdf, hand_surface_points
from unibyd.sim.quat import quat_to_matrix
from unibyd.sim.scene import Scene
from unibyd.sim.tensors import SimTensors

SPACING = 0.003
"""Spacing of the fingertip links' surface points [m]."""
GRID_STEP = 0.003
"""Spacing of the object's distance grid [m] (the retargeting's `RetargetConfig.sdf_step`)."""


class TipProximity:
    """Fingertip-link-to-object distances of a scene's hands; `points[side]` (F, P, 3) in each link's
    frame, `valid[side]` (F, P) (links have different numbers of points)."""

    def __init__(self, scene: Scene, shape: ObjectShape, sdf: TorchSdf | None = None) -> None:
        if sdf is None:
            from unibyd.retarget.pipeline import object_sdf

            sdf = object_sdf(shape, GRID_STEP)
        self.sdf = TorchSdf(sdf.origin.float(), sdf.step, sdf.data.float())
        self.points: dict[str, Tensor] = {}
        self.valid: dict[str, Tensor] = {}
        for side, hand in scene.hands.items():
            body, local = hand_surface_points(hand, per_body=16, spacing=SPACING)
            tips = [local[body == b] for b in hand.model.site_bodyid[hand.fingertip_sites]]
            width = max((len(t) for t in tips), default=0)
            pts = np.zeros((len(tips), max(width, 1), 3))
            valid = np.zeros((len(tips), max(width, 1)), dtype=bool)
            for f, t in enumerate(tips):
                pts[f, : len(t)], valid[f, : len(t)] = t, True
            self.points[side] = torch.as_tensor(pts, dtype=torch.float32)
            self.valid[side] = torch.as_tensor(valid)

    def distance(self, sim: SimTensors, side: str) -> Tensor:
        """(N, F) [m]: each fingertip link's distance to the object (negative inside, +inf beyond the
        distance grid, a link without collision geoms +inf)."""
        h = sim.hands[side]
        return self.link_distance(side, h.tiplink_pos, h.tiplink_quat, sim.obj_pos, sim.obj_quat)

    def link_distance(
        self, side: str, link_pos: Tensor, link_quat: Tensor, obj_pos: Tensor, obj_quat: Tensor
    ) -> Tensor:
        """(N, F) [m] as `distance`, from the fingertip links' frames `link_pos` (N, F, 3), `link_quat`
        (N, F, 4) and the object's `obj_pos` (N, 3), `obj_quat` (N, 4) (w, x, y, z)."""
        dev = link_pos.device
        if self.sdf.data.device != dev:
            self.sdf = TorchSdf(self.sdf.origin.to(dev), self.sdf.step, self.sdf.data.to(dev))
            self.points = {k: v.to(dev) for k, v in self.points.items()}
            self.valid = {k: v.to(dev) for k, v in self.valid.items()}
        pts = self.points[side]  # (F, P, 3)
        world = link_pos[:, :, None] + torch.einsum("nfij,fpj->nfpi", quat_to_matrix(link_quat), pts)
        obj_rot = quat_to_matrix(obj_quat)  # (N, 3, 3)
        local = torch.einsum("nji,nfpj->nfpi", obj_rot, world - obj_pos[:, None, None])
        d, _ = self.sdf.query(local)  # (N, F, P)
        d = torch.where(self.valid[side], d, torch.full_like(d, float("inf")))
        return d.amin(-1)

    def kinematic_distance(self, scene: Scene, hand_qpos: dict[str, np.ndarray], obj_pos: np.ndarray,
                           obj_quat: np.ndarray) -> dict[str, Tensor]:  # fmt: skip
        """Per hand side (T, F) [m]: `distance` of the scene posed kinematically, frame by frame, with
        hand-model qpos (T, nq) per side and the object at `obj_pos` (T, 3), `obj_quat` (T, 4) (an
        expert's frames: no physics step)."""
        m = scene.model
        data = mujoco.MjData(m)
        links = {side: [m.body(f"{side}/{f.tip.body}").id for f in hand.morphology.fingers]
                 for side, hand in scene.hands.items()}  # fmt: skip
        n = len(obj_pos)
        pos = {side: np.zeros((n, len(b), 3)) for side, b in links.items()}
        quat = {side: np.zeros((n, len(b), 4)) for side, b in links.items()}
        for t in range(n):
            scene.set_pose(data, {side: q[t] for side, q in hand_qpos.items()}, obj_pos[t], obj_quat[t])
            mujoco.mj_kinematics(m, data)
            for side, b in links.items():
                pos[side][t], quat[side][t] = data.xpos[b], data.xquat[b]
        f32 = lambda x: torch.as_tensor(np.asarray(x), dtype=torch.float32)
        return {side: self.link_distance(side, f32(pos[side]), f32(quat[side]), f32(obj_pos), f32(obj_quat))
                for side in links}  # fmt: skip

    def near(self, sim: SimTensors, distance: float) -> dict[str, Tensor]:
        """Per hand side (N, F) bool: the fingertip link is within `distance` [m] of the object."""
        return {side: self.distance(sim, side) < distance for side in sim.hands}
