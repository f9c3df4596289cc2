"""MuJoCo's contacts as IK rows (`retarget.collide`) and the repair stage that uses them."""

from __future__ import annotations

import numpy as np
import torch

from tests.retarget.conftest import gripper_at_home, nudged
from unibyd.human.objects import ObjectGeometry, ObjectShape
from unibyd.retarget.collide import MjContacts
from unibyd.retarget.contact import SdfGrid
from unibyd.retarget.ik import Contact, IKConfig, solve
from unibyd.retarget.kinematics import HandKinematics
from unibyd.sim.scene import build_scene

THIN = 0.0005  # half thickness of the plate [m]
MARGIN = IKConfig().penetration_margin


def _problem():
    """The built-in gripper at its home pose (keypoint targets: its own sites) and a 1 mm plate
    through the middle of its first jaw, parallel to the jaw's x face, between two rows of the jaw's
    collision points (which therefore stay outside the plate and see it only within the margin)."""
    h, kin, mapping, sid, sites, body, local, _, pts = gripper_at_home()
    targets = sites[None]
    xs = np.unique(np.round(pts[:, 0], 6))
    gaps = np.diff(xs)
    i = int(np.argmax(gaps[1:-1])) + 1  # the widest gap between two inner rows of points
    obj = np.array([0.5 * (xs[i] + xs[i + 1]), pts[:, 1].mean(), pts[:, 2].mean()])
    shape = ObjectShape(ObjectGeometry("plate", kind="box", size=(THIN, 0.05, 0.05)))
    scene = build_scene({"right": h}, shape, None, obj)
    collide = MjContacts(scene, "right", kin, obj[None], np.array([[1.0, 0, 0, 0]]), MARGIN)
    contact = Contact(
        sdf=SdfGrid.build(shape, step=0.001, pad=0.01, max_cells=160).torch(), obj_pos=torch.tensor(obj)[None],
        obj_rot=torch.eye(3, dtype=torch.float64)[None], table=None, body=torch.as_tensor(body),
        local=torch.as_tensor(local), radius=float(np.linalg.norm([THIN, 0.05, 0.05])), collide=collide,
    )  # fmt: skip
    return h, kin, mapping, sid, targets, contact, float(gaps[i])


def _home(kin: HandKinematics):
    p, rot = torch.tensor(kin.root_pos0)[None], torch.eye(3, dtype=torch.float64)[None]
    q = kin.clamp(torch.zeros((1, kin.nv), dtype=torch.float64))
    return p, rot, q


def test_contact_rows_predict_mujocos_distance_change() -> None:
    """Each row's `normal . (Jv + (Jw x lever))` is the derivative of MuJoCo's contact distance (by
    finite differences of the wrist position, wrist rotation and joints; the same contact followed
    by its point on the body, as the symmetric jaw has several equally deep ones)."""
    _, kin, _, _, _, contact, _ = _problem()
    collide = contact.collide
    assert collide is not None
    p, rot, q = _home(kin)
    frame = torch.tensor([0])
    pose = kin.forward(p, rot, q)
    bi, body, local, depth, normal = collide.rows(pose, frame)
    assert len(bi) and float(depth.max()) > MARGIN + 0.003  # MuJoCo sees the plate deep in the jaw
    k = int(torch.argmax(depth))
    b = int(body[k])
    jv, jw = kin.body_jacobians(pose, q, torch.tensor([0]), torch.tensor([b]))
    lever = pose.rot[0, b] @ local[k]
    row = torch.cat([normal[k], torch.linalg.cross(lever, normal[k])]) @ torch.cat([jv[0], jw[0]])

    def deepest(pose) -> float:
        _, bb, ll, dd, _ = collide.rows(pose, frame)
        same = torch.argmin(torch.linalg.norm(ll - local[k], dim=-1) + 1.0 * (bb != b))
        return float(MARGIN - dd[same])

    eps = 1e-5
    base = deepest(pose)
    for i in range(6 + kin.nv):
        fd = (deepest(kin.forward(*nudged(p, rot, q, i, eps))) - base) / eps
        assert abs(float(row[i]) - fd) < 0.05 * max(1.0, abs(fd)), (i, float(row[i]), fd)


def test_repair_pushes_the_jaw_off_a_plate_its_points_straddle() -> None:
    h, kin, mapping, sid, targets, contact, gap = _problem()
    m = h.model
    assert gap > 2 * (THIN + MARGIN) - 0.001  # the points see less than the plate's MuJoCo depth
    collide = contact.collide
    assert collide is not None
    depth = {}
    for iters in (0, 25):
        cfg = IKConfig(smooth_weight=0.0, repair_iters=iters)
        res = solve(
            kin, m.site_bodyid[sid], m.site_pos[sid], mapping.weights(), targets, np.ones(len(sid)), cfg, contact
        )
        pose = kin.forward(torch.tensor(res.p), torch.tensor(res.rot), torch.tensor(res.q))
        depth[iters] = float(collide.depth(pose, torch.tensor([0]))[0])
        lo, hi = kin.lower.numpy(), kin.upper.numpy()
        assert np.all(res.q >= lo - 1e-9) and np.all(res.q <= hi + 1e-9)
    assert depth[0] > 0.003, depth  # the distance-field rows alone leave the plate deep in the jaw
    assert depth[25] < 0.001, depth  # MuJoCo's rows push the jaw off it
