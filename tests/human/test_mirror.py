"""Mirroring right <-> left: twice is the identity, once swaps sides and keeps every contact."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from unibyd.human.mirror import mirror_demo, quat_multiply
from unibyd.human.rotations import matrices, to_local
from unibyd.human.segment import analyse_contacts
from unibyd.human.validate import validate_demo


def test_quat_multiply_matches_matrices() -> None:
    rng = np.random.default_rng(0)
    a, b = rng.normal(size=(2, 50, 4))
    a /= np.linalg.norm(a, axis=1, keepdims=True)
    b /= np.linalg.norm(b, axis=1, keepdims=True)
    np.testing.assert_allclose(matrices(quat_multiply(a, b)), matrices(a) @ matrices(b), atol=1e-12)


def test_mirror_twice_is_identity(grab) -> None:
    demo = grab("mug_lift")
    twice = mirror_demo(mirror_demo(demo))
    assert twice.sides == demo.sides and twice.obj == demo.obj and twice.meta == demo.meta
    for a, b in zip(demo.hands, twice.hands, strict=True):
        np.testing.assert_allclose(b.joints, a.joints, atol=1e-12)
        np.testing.assert_allclose(b.wrist_quat, a.wrist_quat, atol=1e-12)  # sign included
    np.testing.assert_allclose(twice.obj_quat, demo.obj_quat, atol=1e-12)
    np.testing.assert_allclose(twice.table_quat, demo.table_quat, atol=1e-12)


def test_mirror_makes_a_valid_left_hand(grab, object_dirs: list[Path]) -> None:
    demo = grab("mug_lift").frames(slice(0, 1500))
    left = mirror_demo(demo)
    assert left.sides == ("left",) and left.meta["mirrored"] is True
    assert left.obj.scale == (-1.0, 1.0, 1.0) or -1.0 in left.obj.scale
    # the world x of everything is reflected about the object's start; heights are untouched
    np.testing.assert_allclose(left.obj_pos[:, 0], 2 * demo.obj_pos[0, 0] - demo.obj_pos[:, 0])
    np.testing.assert_allclose(left.hands[0].joints[..., 2], demo.hands[0].joints[..., 2])
    # in the wrist frame the keypoints are reflected across the palm's y axis (thumb to -y)
    h0, h1 = demo.hands[0], left.hands[0]
    local0 = to_local(h0.joints, h0.wrist_pos, h0.wrist_quat)
    local1 = to_local(h1.joints, h1.wrist_pos, h1.wrist_quat)
    np.testing.assert_allclose(local1, local0 * [1, -1, 1], atol=1e-9)
    # the same contacts: the fingertip-surface distances of the mirrored mesh are the original ones
    ana0 = analyse_contacts(demo, demo.shape(object_dirs))
    ana1 = analyse_contacts(left, left.shape(object_dirs))
    np.testing.assert_allclose(ana1.distance["left"], ana0.distance["right"], atol=1e-9)
    assert ana1.window == ana0.window
    assert not [p for p in validate_demo(left, object_dirs)[0] if p.severity == "error"]
