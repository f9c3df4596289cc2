"""Synthetic demonstrations: every task must look like real data to the same checks, and be physical.

Properties checked on every task (seed 0): constant bone lengths equal to the human ones, fingertips
of the grasping fingers within 5 mm of the surface while grasping, no keypoint more than 5 mm inside
the object or the table, the object at rest whenever no hand holds it, the object rigid in the frame
of a holding hand whenever it moves, and a clean validation.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from unibyd.errors import DemoError
from unibyd.human.demo import HumanDemo, load_demo
from unibyd.human.segment import ContactAnalysis, analyse_contacts
from unibyd.human.skeleton import BONE_LENGTHS, BONES, PALM_KEYPOINTS, TIPS, bone_lengths
from unibyd.human.synth import TASKS, synthesize
from unibyd.human.synth.hand import hand_keypoints
from unibyd.human.synth.motion import relative
from unibyd.human.synth.tasks import TABLE_HEIGHT
from unibyd.human.validate import validate_demo

TOL = 0.005  # m: the 5 mm


@pytest.fixture(scope="module")
def demos() -> dict[str, tuple[HumanDemo, ContactAnalysis]]:
    out = {}
    for name in TASKS:
        demo = synthesize(name, seed=0)
        out[name] = (demo, analyse_contacts(demo))
    return out


def test_task_list() -> None:
    assert {"lift", "move", "rotate", "pour"} <= set(TASKS)
    assert sum(t.hands == 2 for t in TASKS.values()) >= 6


@pytest.mark.parametrize("name", list(TASKS))
def test_bones_are_human_and_constant(demos, name: str) -> None:
    demo, _ = demos[name]
    finger_bones = [b for b, (parent, _child) in enumerate(BONES) if parent not in (0,)]
    for hand in demo.hands:
        lengths = bone_lengths(hand.joints)
        assert np.ptp(lengths, axis=0).max() < 1e-9
        np.testing.assert_allclose(lengths[0, finger_bones], BONE_LENGTHS[finger_bones], atol=1e-9)
        np.testing.assert_allclose(lengths[0, [3, 7, 11, 15, 19]], BONE_LENGTHS[[3, 7, 11, 15, 19]], atol=1e-9)


def _grasp_intervals(demo: HumanDemo, side: str) -> list[tuple[int, int]]:
    """[end of the closing, start of the opening) of each grasp of `side`, from the recorded phases."""
    phases = demo.meta["phases"]
    closes = [end for name, _s, end in phases if name == f"grasp_{side}"]
    opens = [start for name, start, _e in phases if name == f"release_{side}"]
    return list(zip(closes, opens, strict=True))


@pytest.mark.parametrize("name", list(TASKS))
def test_grasping_tips_on_the_surface(demos, name: str) -> None:
    demo, ana = demos[name]
    grasps = demo.meta["grasping_fingers"]
    for side in demo.sides:
        intervals = _grasp_intervals(demo, side)
        events = [g for g in grasps if g["side"] == side]
        assert len(intervals) == len(events) >= 1
        for (start, end), event in zip(intervals, events, strict=True):
            fingers = [["thumb", "index", "middle", "ring", "little"].index(f) for f in event["fingers"]]
            assert "thumb" in event["fingers"] and len(fingers) >= 2
            dist = ana.distance[side][start:end][:, fingers]
            assert np.abs(dist).max() <= TOL, f"{side} tips leave the surface: {np.abs(dist).max() * 1e3:.1f} mm"
            assert ana.held[side][start:end].mean() > 0.95


@pytest.mark.parametrize("name", list(TASKS))
def test_no_penetration(demos, name: str) -> None:
    demo, _ = demos[name]
    shape = demo.shape()
    from unibyd.human.rotations import to_local

    for hand in demo.hands:
        local = to_local(hand.joints, demo.obj_pos, demo.obj_quat)
        sd = shape.signed_distance(local)
        assert sd.min() >= -TOL, (
            f"{hand.side} keypoint {np.unravel_index(sd.argmin(), sd.shape)} inside by {-sd.min() * 1e3:.1f} mm"
        )
        assert hand.joints[..., 2].min() >= TABLE_HEIGHT - TOL, "a keypoint goes through the table"


@pytest.mark.parametrize("name", list(TASKS))
def test_object_moves_only_when_held_and_rigidly(demos, name: str) -> None:
    demo, ana = demos[name]
    step = np.linalg.norm(np.diff(demo.obj_pos, axis=0), axis=1)
    from unibyd.human.rotations import rotation

    r = rotation(demo.obj_quat)
    turn = (r[1:] * r[:-1].inv()).magnitude()
    moving = (step > 1e-9) | (turn > 1e-9)
    held = ana.held_any[1:] & ana.held_any[:-1]
    assert moving.any()
    assert not (moving & ~held).any(), "the object moves while no hand holds it"
    # the object is at rest on the table whenever no hand holds it
    free = ~ana.held_any
    np.testing.assert_allclose(demo.obj_pos[free, 2] - demo.obj_pos[0, 2], 0.0, atol=1e-9)
    # while it moves, it is fixed in the frame of some hand holding it
    for t in np.flatnonzero(moving):
        rigid = False
        for hand in demo.hands:
            a = relative(hand.wrist_pos[t], hand.wrist_quat[t], demo.obj_pos[t], demo.obj_quat[t])
            b = relative(hand.wrist_pos[t + 1], hand.wrist_quat[t + 1], demo.obj_pos[t + 1], demo.obj_quat[t + 1])
            rigid |= bool(np.allclose(a[0], b[0], atol=1e-9) and abs(abs(a[1] @ b[1]) - 1) < 1e-9)
        assert rigid, f"frame {t}: the object moves relative to every hand"


@pytest.mark.parametrize("name", list(TASKS))
def test_validates_like_real_data(demos, name: str, tmp_path: Path) -> None:
    demo, _ana = demos[name]
    back = load_demo(demo.save(tmp_path / f"{name}.npz"))
    problems, again = validate_demo(back)
    assert not problems, [p.message for p in problems]
    assert again is not None and again.window is not None and not again.impossible
    assert back.meta["task"] == name and back.source.startswith("unibyd.synth")


@pytest.mark.parametrize("name", ["handover_r2l", "handover_l2r"])
def test_handover_has_receiving_only_frames(demos, name: str) -> None:
    demo, ana = demos[name]
    giver, receiver = ("right", "left") if name.endswith("r2l") else ("left", "right")
    only_giver = ana.held[giver] & ~ana.held[receiver]
    both = ana.held[giver] & ana.held[receiver]
    only_receiver = ana.held[receiver] & ~ana.held[giver]
    assert only_giver.any() and both.any() and only_receiver.any()
    # in that order: giver alone, both, receiver alone
    assert np.flatnonzero(only_giver).max() < np.flatnonzero(both).min()
    assert np.flatnonzero(both).max() < np.flatnonzero(only_receiver).min()
    # the receiver carries the object away alone
    moving = np.linalg.norm(np.diff(demo.obj_pos, axis=0), axis=1) > 1e-9
    assert (moving & only_receiver[1:]).any()


def test_deterministic_for_a_seed() -> None:
    a, b, c = synthesize("move", seed=3), synthesize("move", seed=3), synthesize("move", seed=4)
    np.testing.assert_array_equal(a.hands[0].joints, b.hands[0].joints)
    np.testing.assert_array_equal(a.obj_pos, b.obj_pos)
    assert a.num_frames != c.num_frames or not np.allclose(a.obj_pos, c.obj_pos)


def test_left_hand_task_is_the_mirror_image() -> None:
    right, left = synthesize("pour", seed=1), synthesize("pour", seed=1, side="left")
    assert left.sides == ("left",) and left.meta["grasping_fingers"][0]["side"] == "left"
    np.testing.assert_allclose(left.hands[0].joints[..., 2], right.hands[0].joints[..., 2], atol=1e-12)
    assert not [p for p in validate_demo(left)[0] if p.severity == "error"]


def test_procedural_hand_limits() -> None:
    """The open hand is flat-ish and the fist closes every fingertip to the palm side (+x)."""
    open_tips = hand_keypoints([0, 0, 0, 0, 0, 0.3])[list(TIPS)]
    fist_tips = hand_keypoints([1, 1, 1, 1, 1, 1])[list(TIPS)]
    assert (open_tips[1:, 2] > 0.12).all()  # fingers extended along +z
    assert (fist_tips[1:, 2] < 0.07).all() and (fist_tips[:, 0] > 0).all()
    left = hand_keypoints([0.3, 0.5, 0.5, 0.5, 0.5, 0.5], "left")
    np.testing.assert_allclose(left, hand_keypoints([0.3, 0.5, 0.5, 0.5, 0.5, 0.5]) * [1, -1, 1])
    np.testing.assert_allclose(
        left[list(PALM_KEYPOINTS)][:, 1] * -1, hand_keypoints(np.zeros(6))[list(PALM_KEYPOINTS)][:, 1]
    )


def test_errors() -> None:
    with pytest.raises(DemoError, match="unknown synthetic task 'juggle'; valid: lift, move"):
        synthesize("juggle")
    with pytest.raises(DemoError, match=r"object 'teapot': mesh teapot\.stl or teapot\.obj not found"):
        synthesize("lift", obj="teapot")


def test_mesh_object(shared: Path) -> None:
    demo = synthesize("lift", obj="cubesmall", object_dirs=(str(shared / "assets" / "objects"),))
    problems, ana = validate_demo(demo, [shared / "assets" / "objects"])
    assert not problems and ana is not None and ana.window is not None


@pytest.mark.parametrize("name", [n for n, t in TASKS.items() if t.hands == 2])
def test_hands_do_not_pass_through_each_other(demos, name: str) -> None:
    demo, _ = demos[name]
    a, b = demo.hands
    gap = np.linalg.norm(a.joints[:, :, None] - b.joints[:, None], axis=-1).min()
    assert gap >= 0.012, f"joint centres of the two hands come {gap * 1e3:.1f} mm apart (fingers are ~16 mm thick)"


def test_the_source_names_a_non_default_object_and_a_left_hand(demos) -> None:
    """Demos that differ are named apart: the task's own object and the right hand add nothing."""
    lift, _ = demos["lift"]
    assert lift.source == "unibyd.synth:lift:seed=0" and lift.meta["object"] == "can"
    other = synthesize("lift", seed=0, obj="box", side="left")
    assert other.source == "unibyd.synth:lift:seed=0:object=box:side=left" and other.meta["object"] == "box"
    assert demos["lift_large"][0].source == "unibyd.synth:lift_large:seed=0"  # two hands: no side
