"""The propose -> validate -> retarget -> judge loop with its rule-based roles."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from tests.retarget.conftest import hand
from unibyd.human.synth.tasks import synthesize
from unibyd.retarget.loop import LoopContext, RuleJudge, RuleValidator, Trial, rule_candidates
from unibyd.retarget.mapping import default_mapping
from unibyd.retarget.pipeline import RetargetConfig, retarget_demo


def _trial(h, **kw) -> Trial:
    f = h.morphology.n_fingers
    base = dict(
        mapping=default_mapping(h), frames=np.arange(4), tip_err=np.full((4, f), 0.005), penetration=0.001,
        table_penetration=0.0, tip_distance=np.zeros((4, f)), human_contact=np.ones((4, f), bool),
        qpos=np.zeros((4, h.model.nq)),
        tip_normal=np.tile(np.array([[1.0, 0, 0], [-1.0, 0, 0], [-1.0, 0, 0]])[:f], (4, 1, 1)),
    )  # fmt: skip
    base.update(kw)
    return Trial(**base)  # type: ignore[arg-type]


@pytest.fixture(scope="module")
def ctx():
    demo = synthesize("lift", seed=0)
    return LoopContext(demo, "right", "lift", ("thumb", "index"))


def test_rule_judge_applies_the_papers_three_criteria(ctx) -> None:
    h = hand("three_finger")
    judge = RuleJudge()
    assert judge.judge(_trial(h), h, ctx).verdict == "ACCEPT"
    v = judge.judge(_trial(h, penetration=0.009), h, ctx)
    assert v.verdict == "REGENERATE" and v.failed_criteria == ("Visual Quality",) and "9.0 mm" in v.reasoning_summary
    assert judge.judge(_trial(h, tip_err=np.full((4, 3), 0.04)), h, ctx).failed_criteria == (
        "Embodied Appropriateness",
    )
    # only the thumb touches: the hand does not use the fingers the human grasps with (and nothing opposes it)
    far = np.zeros((4, 3))
    far[:, 1:] = 0.05
    v = judge.judge(_trial(h, tip_distance=far), h, ctx)
    assert set(v.failed_criteria) == {"Embodied Appropriateness", "Grasp Stability"}
    # all fingertips touch but press the same way: resting, not opposing
    same = np.tile(np.array([1.0, 0.0, 0.0]), (4, 3, 1))
    assert judge.judge(_trial(h, tip_normal=same), h, ctx).failed_criteria == ("Grasp Stability",)


def test_rule_validator_kinematic_and_feasibility(ctx) -> None:
    h = hand("five_finger_dexterous")
    good = default_mapping(h)
    assert RuleValidator().validate(good, h, ctx, None).verdict == "GO"
    links = list(good.links)
    links[0] = dataclasses.replace(links[0], human=(2,))  # thumb tip -> thumb MCP
    bad = dataclasses.replace(good, links=tuple(links))
    v = RuleValidator().validate(bad, h, ctx, None)
    assert v.verdict == "REGENERATE" and v.failed_check_type == "Kinematic"
    v = RuleValidator().validate(good, h, ctx, _trial(h, penetration=0.02, tip_normal=np.zeros((4, 5, 3))))
    assert v.failed_check_type == "Feasibility" and "20.0 mm" in v.reasoning_chain
    v = RuleValidator().validate(good, h, ctx, _trial(h, tip_err=np.full((4, 5), 0.05), tip_normal=np.zeros((4, 5, 3))))
    assert v.failed_check_type == "Feasibility" and "unreachable" in v.reasoning_chain


def test_candidates_cover_finger_assignments_and_virtual_fingers() -> None:
    three = rule_candidates(hand("three_finger"))
    assert three[0].note == "default" and len(three) == 12  # 4 x 3 assignments of two fingers
    assert len({c.to_json() for c in three}) == len(three)
    grip = rule_candidates(hand("parallel_gripper"))
    assert [c.note for c in grip][1:] == [
        "virtual finger index",
        "virtual finger middle",
        "virtual finger index+middle+ring",
    ]


def test_loop_runs_inside_retargeting_and_reports_rounds() -> None:
    demo = synthesize("lift", seed=0)
    _, report = retarget_demo(demo, {"right": hand("five_finger_dexterous")}, RetargetConfig(fps=15.0))
    r = report.hands[0]
    assert r.accepted is True and r.rounds[0]["verdict"]["verdict"] == "ACCEPT"
    _, report = retarget_demo(demo, {"right": hand("five_finger_dexterous")}, RetargetConfig(fps=15.0, search=False))
    assert report.hands[0].accepted is None and report.hands[0].rounds == []


def test_a_trials_first_frames_are_what_solving_them_alone_gives() -> None:
    """The loop solves its sample frames once and shows the validator the first two: with the
    smoothing off each frame is solved on its own, so they match a solve of those two frames alone."""
    from unibyd.human.prepare import prepare_demo
    from unibyd.human.segment import analyse_contacts
    from unibyd.retarget.loop import run_trial, sample_frames, solve_trial

    h = hand("three_finger")
    demo = prepare_demo(synthesize("lift", seed=0), fps=30.0)
    shape = demo.shape()
    analysis = analyse_contacts(demo, shape)
    frames = sample_frames(analysis.held["right"], 12)
    mapping = default_mapping(h)
    cfg = RetargetConfig(fps=30.0)
    first = solve_trial(demo, "right", h, shape, mapping, frames, cfg, analysis.contact["right"]).trial(slice(0, 2))
    alone = run_trial(demo, "right", h, shape, mapping, frames[:2], cfg, analysis.contact["right"])
    assert len(frames) == 12 and list(first.frames) == list(alone.frames) == list(frames[:2])
    assert np.array_equal(first.qpos, alone.qpos) and np.array_equal(first.tip_err, alone.tip_err)  # bit for bit
    assert (first.penetration, first.table_penetration) == (alone.penetration, alone.table_penetration)
