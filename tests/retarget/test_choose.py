"""Per-segment choice among IK solutions by physics (`retarget.choose`): the blend plan by hand, a
spoiled candidate never chosen, and the Barrett's GRAB lift held in more segments than either start."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from unibyd.hands.load import load_hand
from unibyd.retarget.choose import choose_per_segment, frame_plan
from unibyd.retarget.kinematics import HandKinematics


def test_frame_plan_by_hand() -> None:
    src, dst, f = frame_plan([(2, 4), (7, 9)], [0, 1], 11)
    assert src.tolist() == [0, 0, 0, 0, 0, 0, 0, 1, 1, 1, 1]
    assert dst.tolist() == [0, 0, 0, 0, 1, 1, 1, 1, 1, 1, 1]
    assert f.tolist() == pytest.approx([0, 0, 0, 0, 0.25, 0.5, 0.75, 0, 0, 0, 0])


def test_the_candidate_that_holds_is_chosen(monkeypatch: pytest.MonkeyPatch) -> None:
    """The synthetic gripper lift, and a copy 15 mm off along the wrist's y (the jaws miss the box).
    Replayed from the held segment's first frame to its end, the intact expert's box ends 78 mm off
    its path (it slips), the copy's 124 mm: with 10 cm as the tolerance the intact one holds, so the
    copy listed first loses the segment, and listed second it is never chosen; with 2 cm neither
    holds and the first is kept."""
    from tests.mdp.conftest import synthetic_task
    from unibyd.human.rotations import from_matrices
    from unibyd.retarget import choose
    from unibyd.retarget.outputs import pose_outputs
    from unibyd.retarget.refine import _apply

    task = synthetic_task("lift", "parallel_gripper")
    hand = load_hand("parallel_gripper")
    kin = HandKinematics(hand)
    eh, n = task.expert.hands[0], task.expert.num_steps
    off = np.zeros((n, 6 + kin.nv))
    off[:, 1] = 0.015
    p, rot, q = _apply(kin, eh, np.arange(n), off)
    qpos = kin.qpos(p, rot, q)
    ctrl, tips = pose_outputs(hand, qpos)
    moved = dataclasses.replace(eh, wrist_pos=p, wrist_quat=from_matrices(rot), qpos=qpos, ctrl=ctrl, fingertips=tips)
    spoiled = dataclasses.replace(task.expert, hands=(moved,))
    assert task.shape is not None
    hands = {"right": hand}
    kept, report = choose_per_segment([spoiled, task.expert], hands, task.shape, task.table, nthread=1)
    assert kept is spoiled and len(report) == 1 and report[0].chosen == 0
    assert report[0].error_mm[0] > report[0].error_mm[1] + 20.0 > 40.0  # measured: 124 against 78 mm
    monkeypatch.setattr(choose, "TOL", 0.1)
    chosen, report = choose_per_segment([spoiled, task.expert], hands, task.shape, task.table, nthread=1)
    assert report[0].chosen == 1
    assert np.allclose(chosen.hands[0].qpos, eh.qpos, atol=1e-9)  # one segment: intact throughout
    assert np.allclose(chosen.hands[0].ctrl, eh.ctrl, atol=1e-6)
    same, report2 = choose_per_segment([task.expert, spoiled], hands, task.shape, task.table, nthread=1)
    assert same is task.expert and report2[0].chosen == 0


def test_the_barretts_lift_holds_in_more_segments_than_either_start(grab, object_dirs, shared_hand) -> None:
    """GRAB `cubesmall_lift` at 30 Hz on the Barrett (own hinge levers, smoothness weight 10): from
    mid-range the IK's grasps hold 7 of the 12 held segments within 2 cm, from the home pose 2; the
    choice holds 8 (measured): it switches to the home start where only that one holds."""
    from unibyd.retarget.ik import IKConfig
    from unibyd.retarget.pipeline import RetargetConfig, retarget_demo

    cfg = RetargetConfig(fps=30.0, choose_starts=("home",), ik=IKConfig(hinge_lever=None, smooth_weight=10.0))
    expert, _ = retarget_demo(grab("cubesmall_lift"), {"right": shared_hand("barrett")}, cfg, object_dirs)
    chosen = expert.meta["chosen"]
    errors = np.array([c["error_mm"] for c in chosen])
    held = errors < 20.0
    assert len(chosen) == 12 and [c["chosen"] for c in chosen] == (~held[:, 0] & held[:, 1]).astype(int).tolist()
    assert held.any(axis=1).sum() > held.sum(axis=0).max() and {c["init"] for c in chosen} == {"mid", "home"}
