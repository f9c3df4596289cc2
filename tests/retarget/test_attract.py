"""The IK's pull of a finger the human touches the object with onto the object's surface."""

from __future__ import annotations

import numpy as np
import torch

from tests.retarget.conftest import gripper_at_home, hand
from unibyd.human.objects import ObjectGeometry, ObjectShape
from unibyd.human.skeleton import FINGERS
from unibyd.retarget.contact import SdfGrid
from unibyd.retarget.ik import Contact, IKConfig, solve
from unibyd.retarget.mapping import default_mapping
from unibyd.retarget.pipeline import attract_bodies

HALF = 0.02  # box half size [m]
GAP = 0.010  # initial distance of the jaw from the box face [m]


def _problem():
    """The built-in gripper at its home pose (keypoint targets: its own sites, exact), and a box whose
    -x face is `GAP` beyond the first jaw's farthest +x collision point."""
    h, kin, mapping, sid, sites, body, local, jaw, pts = gripper_at_home()
    m = h.model
    targets = np.repeat(sites[None], 3, axis=0)
    obj = np.array([pts[:, 0].max() + GAP + HALF, pts[:, 1].mean(), pts[:, 2].mean()])
    shape = ObjectShape(ObjectGeometry("box", kind="box", size=(HALF, HALF, HALF)))
    attract = torch.zeros((3, m.nbody), dtype=torch.bool)
    attract[:, jaw] = True
    contact = Contact(
        sdf=SdfGrid.build(shape, step=0.002).torch(), obj_pos=torch.tensor(obj).repeat(3, 1),
        obj_rot=torch.eye(3, dtype=torch.float64).repeat(3, 1, 1), table=None, body=torch.as_tensor(body),
        local=torch.as_tensor(local), radius=float(np.sqrt(3) * HALF), attract=attract,
    )  # fmt: skip
    return h, kin, mapping, sid, targets, contact, jaw, obj


def _jaw_gap(h, kin, res, contact, jaw, obj) -> np.ndarray:
    """Per frame: the jaw's collision points' smallest distance to the box [m] (exact box distance)."""
    pose = kin.forward(torch.tensor(res.p), torch.tensor(res.rot), torch.tensor(res.q))
    sel = contact.body == jaw
    x = pose.pos[:, jaw, None] + torch.einsum("bij,pj->bpi", pose.rot[:, jaw], contact.local[sel])
    q = np.abs(x.numpy() - obj) - HALF
    dist = np.linalg.norm(np.maximum(q, 0), axis=-1) + np.minimum(q.max(axis=-1), 0)
    return dist.min(axis=1)


def test_touching_finger_is_pulled_to_the_margin_and_not_inside() -> None:
    h, kin, mapping, sid, targets, contact, jaw, obj = _problem()
    m = h.model
    gaps = {}
    for w in (0.0, 300.0):
        cfg = IKConfig(smooth_weight=0.0, attract_weight=w, max_iters=40, contact_iters=40)
        init = np.ones(len(sid))
        res = solve(kin, m.site_bodyid[sid], m.site_pos[sid], mapping.weights(), targets, init, cfg, contact)
        gaps[w] = _jaw_gap(h, kin, res, contact, jaw, obj)
    margin = IKConfig().penetration_margin
    np.testing.assert_allclose(gaps[0.0], GAP, atol=1e-3)  # no pull: the keypoints hold it where it was
    # the pull balances the keypoints: within 1.5 mm of the margin, never through the surface
    assert np.all(gaps[300.0] < margin + 1.5e-3), gaps[300.0]
    assert np.all(gaps[300.0] > 0.0), gaps[300.0]


def test_a_finger_beyond_reach_is_left_alone() -> None:
    h, kin, mapping, sid, targets, contact, jaw, obj = _problem()
    m = h.model
    cfg = IKConfig(smooth_weight=0.0, attract_weight=300.0, attract_reach=GAP / 2)
    res = solve(kin, m.site_bodyid[sid], m.site_pos[sid], mapping.weights(), targets, np.ones(len(sid)), cfg, contact)
    np.testing.assert_allclose(_jaw_gap(h, kin, res, contact, jaw, obj), GAP, atol=1e-3)


def test_attracted_links_follow_the_mapped_human_fingers() -> None:
    h = hand("parallel_gripper")
    mapping = default_mapping(h)
    contact = np.zeros((4, 5), dtype=bool)
    contact[1, FINGERS.index("thumb")] = True
    contact[2, FINGERS.index("middle")] = True  # the jaw opposite the thumb follows index + middle
    contact[3, FINGERS.index("ring")] = True  # no gripper link follows the ring finger
    att = attract_bodies(h, mapping, contact).numpy()
    fingers = {f.role: h.model.body(f.tip.body).id for f in h.morphology.fingers}
    thumb = fingers.pop("thumb")
    (other,) = fingers.values()
    assert att.sum(axis=1).tolist() == [0, 1, 1, 0]
    assert att[1, thumb] and att[2, other]
