"""The contact-weighted virtual finger, the judge's fingertip-link distance and the grip's `near` gate."""

from __future__ import annotations

import mujoco
import numpy as np

from tests.retarget.conftest import hand
from unibyd.human.objects import ObjectGeometry, ObjectShape
from unibyd.human.skeleton import FINGER_KEYPOINTS
from unibyd.retarget.loop import tip_link_distance
from unibyd.retarget.mapping import default_mapping
from unibyd.retarget.pipeline import RetargetConfig, object_sdf, retarget_demo
from unibyd.retarget.targets import (
    grasp_distance,
    human_targets,
    surface_targets,
    thumb_opposition,
    virtual_finger_weights,
)


def test_weights_follow_the_formula() -> None:
    """w_g ∝ exp(-(d_g - d_min) / (tau + d_min)), negative distances counted as 0."""
    w = virtual_finger_weights(np.array([[0.003, 0.058], [0.5, 0.55], [-0.004, 0.0]]), 0.01)
    e = np.exp(-0.055 / 0.013)
    np.testing.assert_allclose(w[0], [1 / (1 + e), e / (1 + e)], rtol=1e-12)
    e = np.exp(-0.05 / 0.51)  # far from the object: close to the plain mean
    np.testing.assert_allclose(w[1], [1 / (1 + e), e / (1 + e)], rtol=1e-12)
    np.testing.assert_allclose(w[2], [0.5, 0.5], rtol=1e-12)


def test_gripper_jaw_follows_the_finger_that_touches() -> None:
    """A 2-finger gripper's jaw follows index + middle; with the index at the object and the middle
    5 cm off, its target is (almost) the index tip, and the plain mean without distances."""
    gripper = hand("parallel_gripper")
    mapping = default_mapping(gripper)
    joints = np.random.default_rng(0).normal(size=(3, 21, 3))
    dist = np.tile([0.0, 0.002, 0.052, 0.08, 0.09], (3, 1))  # thumb, index, middle, ring, little
    jaw = next(i for i, lk in enumerate(mapping.links) if len(lk.human) == 2 and lk.site.startswith("tip_"))
    index_tip, middle_tip = FINGER_KEYPOINTS["index"][-1], FINGER_KEYPOINTS["middle"][-1]
    _, raw = human_targets(mapping, joints, 1.0, "tips", dist, 0.01)
    w = np.exp(-0.05 / 0.012)
    expect = (joints[:, index_tip] + w * joints[:, middle_tip]) / (1 + w)
    np.testing.assert_allclose(raw[:, jaw], expect, rtol=1e-12)
    _, plain = human_targets(mapping, joints, 1.0, "tips")
    np.testing.assert_allclose(plain[:, jaw], (joints[:, index_tip] + joints[:, middle_tip]) / 2, rtol=1e-12)


def test_tip_link_distance_moves_with_the_jaw() -> None:
    """Opening a jaw by 1 cm moves its link 1 cm further from a box between the jaws; the two jaws'
    nearest normals oppose; the jaw face is nearer than the tip site's own distance."""
    gripper = hand("parallel_gripper")
    half = 0.02
    box = ObjectShape(ObjectGeometry(name="box", kind="box", size=(half,) * 3))
    sdf = object_sdf(box, 0.002)
    m = gripper.model
    data = mujoco.MjData(m)
    q = gripper.home_qpos()
    q[3] = np.pi  # fingers point down
    q[6:] = 0.03
    data.qpos[:] = q
    mujoco.mj_kinematics(m, data)
    tips = data.site_xpos[gripper.fingertip_sites]
    centre = tips.mean(axis=0) + np.array([0.0, 0.0, half - 0.01])  # tips 1 cm below the box top
    pos, quat = np.tile(centre, (2, 1)), np.tile([1.0, 0.0, 0.0, 0.0], (2, 1))
    qs = np.stack([q, q])
    qs[1, 6:] += 0.01
    dist, normal = tip_link_distance(gripper, qs, sdf, pos, quat)
    np.testing.assert_allclose(dist[1] - dist[0], 0.01, atol=1.5e-3)
    assert float(normal[0, 0] @ normal[0, 1]) < -0.9
    site = box.signed_distance(tips - centre)
    assert np.all(dist[0] <= site + 1e-3)


def test_grab_pinch_keeps_the_panda_jaw_on_the_cube(grab, object_dirs, shared_hand) -> None:
    """GRAB `cubesmall_lift` starts with a thumb + index pinch (middle tip ~58 mm off the cube) that
    lifts the cube: with the contact-weighted virtual finger the Panda's jaw stays at the cube there
    (the mean of index and middle left it up to 34 mm off), and the loop accepts the default mapping."""
    demo, panda = grab("cubesmall_lift"), shared_hand("panda")
    far = {}
    for vf in ("contact", "mean"):
        cfg = RetargetConfig(fps=30.0, virtual_finger=vf, search=vf == "contact")
        expert, report = retarget_demo(demo, {"right": panda}, cfg, object_dirs=object_dirs)
        eh = expert.hand("right")
        pinch = np.all(eh.contacts[:45], axis=1)  # the first grasp (frames 15-45 at 30 Hz)
        far[vf] = float(eh.tip_distance[:45][pinch].max())
        if vf == "contact":
            assert report.hands[0].accepted and "default" in report.hands[0].mapping
    assert far["contact"] < 0.02 < 0.03 < far["mean"]  # measured: mean 34 mm


BOX = ObjectShape(ObjectGeometry(name="box", kind="box", size=(0.02,) * 3))  # the GRAB small cube's size


def test_surface_normals_of_a_box_and_a_sphere() -> None:
    pts = np.array([[0.025, 0.003, -0.004], [0.001, -0.015, 0.0], [0.0, 0.0, -0.03]])
    d, n = BOX.surface_normals(pts)
    np.testing.assert_allclose(d, [0.005, -0.005, 0.01], atol=1e-12)
    np.testing.assert_allclose(n, [[1, 0, 0], [0, -1, 0], [0, 0, -1]], atol=1e-9)
    ball = ObjectShape(ObjectGeometry(name="ball", kind="sphere", size=(0.03,)))
    p = np.array([[0.01, 0.02, -0.02]])
    d, n = ball.surface_normals(p)
    np.testing.assert_allclose(d, [0.03 - 0.03], atol=1e-12)
    np.testing.assert_allclose(n, p / np.linalg.norm(p), atol=1e-4)  # central differences, h = 1 mm


def test_opposition_to_the_thumb_and_the_grasp_distance() -> None:
    """GRAB `cubesmall_lift` at frame 160 (30 Hz), cube frame [mm]: the thumb on the -z face, the index
    on the +x face 1 mm off, the middle on the +z face 3 mm off. Opposition is 1 / 0 for middle /
    index; with `vf_opposition` 2 cm the index counts 1 cm farther, so a jaw following index + middle
    follows the middle (by distance alone: the index)."""
    tips = 1e-3 * np.array([[[15, 12, -25], [21, 6, 2], [10, 11, 23], [3, 13, 21], [-34, 10, 5]]], dtype=float)
    sdf = object_sdf(BOX, 0.002)
    o = thumb_opposition(sdf, tips, near=0.02)
    np.testing.assert_allclose(o[0, :3], [-1.0, 0.0, 1.0], atol=1e-3)  # the thumb opposes itself: -1
    far = tips.copy()
    far[0, 0] = [0.0, 0.0, -0.05]  # thumb 3 cm below the cube: no grasp, nothing penalised
    np.testing.assert_allclose(thumb_opposition(sdf, far, near=0.02), 1.0)
    dist = BOX.signed_distance(tips)
    d = grasp_distance(sdf, tips, dist, RetargetConfig(vf_opposition=0.02))
    np.testing.assert_allclose(d[0, 1:3], [0.001 + 0.01, 0.003], atol=1e-5)
    w_opp = virtual_finger_weights(d[:, 1:3], 0.01)[0]
    w_dist = virtual_finger_weights(grasp_distance(sdf, tips, dist, RetargetConfig(vf_opposition=0.0))[:, 1:3], 0.01)[0]
    assert w_opp[1] > 0.6 > w_opp[0] and w_dist[0] > 0.5 > w_dist[1]


def test_fingertip_targets_inside_the_object_move_onto_its_surface() -> None:
    """Inside points move along the normal of their nearest face onto it; outside points stay; the
    object's pose is applied (cube turned 90 deg about z and moved). The object's distance grid (what
    the IK's penetration terms see) gives distance and normal."""
    quat = np.array([[np.cos(np.pi / 4), 0.0, 0.0, np.sin(np.pi / 4)]])
    pos = np.array([[0.5, -0.2, 1.0]])
    from unibyd.human.rotations import to_world

    local = np.array([[[0.014, 0.009, 0.016], [0.0, 0.0, -0.03], [0.019, 0.0, 0.0]]])
    out = surface_targets(object_sdf(BOX, 0.002), to_world(local, pos, quat), pos, quat)
    want = np.array([[[0.014, 0.009, 0.02], [0.0, 0.0, -0.03], [0.02, 0.0, 0.0]]])
    np.testing.assert_allclose(out, to_world(want, pos, quat), atol=2e-4)  # the 2 mm distance grid


def test_grab_grasps_put_the_panda_jaws_on_opposite_faces(grab, object_dirs, shared_hand) -> None:
    """GRAB `cubesmall_lift` at 30 Hz: in the frames where both jaws' human fingers touch the cube, the
    jaws' nearest surface normals oppose (the jaws squeeze two opposite faces) in more frames with the
    opposition-weighted virtual finger and surface targets than by distance alone, where the jaw
    followed the index onto a face beside the thumb's (measured: 54 % of the frames against 46 %)."""
    demo, panda = grab("cubesmall_lift"), shared_hand("panda")
    share = {}
    for opposed in (True, False):
        cfg = RetargetConfig(fps=30.0, search=False, vf_opposition=0.02 if opposed else 0.0, surface_tips=opposed)
        expert, _ = retarget_demo(demo, {"right": panda}, cfg, object_dirs=object_dirs)
        eh = expert.hand("right")
        sdf = object_sdf(demo.shape(object_dirs), cfg.sdf_step)
        held = np.all(eh.contacts, axis=1)
        _, normal = tip_link_distance(panda, eh.qpos[held], sdf, expert.obj_pos[held], expert.obj_quat[held])
        share[opposed] = float(np.mean(np.einsum("ti,ti->t", normal[:, 0], normal[:, 1]) < -0.9))
    print(share)
    assert share[True] > share[False] + 0.05
