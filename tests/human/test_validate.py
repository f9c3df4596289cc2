"""Validation on real GRAB files and on corrupted copies: each defect is rejected with its own message."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from unibyd.errors import DemoError
from unibyd.human.demo import HumanDemo
from unibyd.human.objects import ObjectGeometry
from unibyd.human.validate import check_demo, validate_demo

# one or two sequences of each kind of action; the benchmark script `human_grab_stats.py` runs all 142
CLEAN = ["apple_lift", "cup_pour_1", "banana_peel_1", "hammer_use_1", "wineglass_drink_2", "cubesmall_inspect_1"]


def _codes(demo: HumanDemo, dirs: list[Path]) -> list[str]:
    return [p.code for p in validate_demo(demo, dirs)[0] if p.severity == "error"]


@pytest.mark.parametrize("name", CLEAN)
def test_grab_sequences_pass(grab, object_dirs: list[Path], name: str) -> None:
    analysis = check_demo(grab(name), object_dirs)
    assert analysis.window is not None


def _with_hand(demo: HumanDemo, **arrays: np.ndarray) -> HumanDemo:
    return dataclasses.replace(demo, hands=(dataclasses.replace(demo.hands[0], **arrays),))


def test_scrambled_wrist_quaternion(grab, object_dirs: list[Path]) -> None:
    demo = grab("apple_lift")
    bad = _with_hand(demo, wrist_quat=demo.hands[0].wrist_quat[:, [1, 2, 3, 0]])
    with pytest.raises(DemoError, match=r"right wrist_quat is stored in x, y, z, w order"):
        check_demo(bad, object_dirs)


@pytest.mark.parametrize("name", ["knife_lift", "mug_lift", "apple_lift"])
def test_scrambled_object_quaternion(grab, object_dirs: list[Path], name: str) -> None:
    demo = grab(name)
    bad = dataclasses.replace(demo, obj_quat=demo.obj_quat[:, [1, 2, 3, 0]])
    with pytest.raises(DemoError, match=r"obj_quat is stored in x, y, z, w order"):
        check_demo(bad, object_dirs)


def test_stretched_bone(grab, object_dirs: list[Path]) -> None:
    demo = grab("apple_lift")
    joints = demo.hands[0].joints.copy()
    # the index fingertip drifts 6 mm further along its last bone in the second half
    bone = joints[:, 8] - joints[:, 7]
    joints[demo.num_frames // 2 :, 8] += (
        0.006 * (bone / np.linalg.norm(bone, axis=1, keepdims=True))[demo.num_frames // 2 :]
    )
    with pytest.raises(DemoError, match=r"right bone index_dip-index_tip changes length by \d\.\d mm"):
        check_demo(_with_hand(demo, joints=joints), object_dirs)


def test_non_unit_quaternion(grab, object_dirs: list[Path]) -> None:
    demo = grab("apple_lift")
    quat = demo.obj_quat.copy()
    quat[100:110] *= 1.1
    with pytest.raises(DemoError, match=r"obj_quat is not a unit quaternion in 10 frames \(frame 100: norm 1\.1000\)"):
        check_demo(dataclasses.replace(demo, obj_quat=quat), object_dirs)


def test_teleporting_object(grab, object_dirs: list[Path]) -> None:
    demo = grab("apple_lift")
    pos = demo.obj_pos.copy()
    pos[500:] += [0.3, 0.0, 0.0]  # a 30 cm jump between two frames: 36 m/s at 120 Hz
    with pytest.raises(DemoError, match=r"the object reach \d+\.\d m/s at frame \d+"):
        check_demo(dataclasses.replace(demo, obj_pos=pos), object_dirs)


def test_missing_mesh(grab, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("XDG_DATA_HOME", str(tmp_path))
    monkeypatch.delenv("UNIBYD_OBJECT_PATH", raising=False)
    demo = dataclasses.replace(grab("apple_lift"), obj=ObjectGeometry("pineapple"))
    problems, analysis = validate_demo(demo, [tmp_path])
    assert analysis is None and [p.code for p in problems] == ["object_missing"]
    with pytest.raises(DemoError, match=r"object 'pineapple': mesh pineapple.stl or pineapple.obj not found"):
        check_demo(demo, [tmp_path])


def test_object_sunk_into_table(grab, object_dirs: list[Path]) -> None:
    demo = grab("apple_lift")
    pos = demo.obj_pos.copy()
    pos[200:, 2] -= 0.05  # after resting on the table, the object drops 5 cm into it
    assert _codes(dataclasses.replace(demo, obj_pos=pos), object_dirs) == ["object_in_table"]
    # all of it 5 cm low: it never was on the table, which is said, not rejected (a door knob is like that)
    problems, _ = validate_demo(dataclasses.replace(demo, obj_pos=demo.obj_pos - [0, 0, 0.05]), object_dirs)
    assert "object_below_table" in [p.code for p in problems if p.severity == "warning"]


def test_fixed_object_below_the_table_is_valid(grab, object_dirs: list[Path]) -> None:
    problems, _ = validate_demo(grab("doorknob_use_1"), object_dirs)
    assert [p.code for p in problems if p.severity == "error"] == []
    assert "object_below_table" in [p.code for p in problems]


def test_object_handed_below_the_table_edge_is_valid(grab, object_dirs: list[Path]) -> None:
    """cubemedium_pass_1 hands the cube to someone beside the table, 18 cm below its top."""
    problems, _ = validate_demo(grab("cubemedium_pass_1"), object_dirs)
    assert [p.code for p in problems if p.severity == "error"] == []
