"""The expert checks: a sound expert passes its own training test at β = 1; one whose fingertips
cannot reach their targets is flagged; the table and summary read the rows as given."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from unibyd.bench.experts import check_table, check_task, summary_line
from unibyd.bench.runner import Budget, train_config
from unibyd.hands.load import load_hand
from unibyd.mdp.task import Task


@pytest.fixture(scope="module")
def tasks() -> tuple[Task, Task]:
    """The synthetic lift on the parallel gripper, and the same with fingertip targets 12 cm above
    where the expert's joints put the fingertips from the middle of the window on (an expert that
    does not reach its own targets, as the Inspire's on the GRAB inspect)."""
    from unibyd.human.prepare import prepare_demo
    from unibyd.human.synth import synthesize
    from unibyd.retarget.pipeline import RetargetConfig, retarget_demo
    from unibyd.sim.table import table_of

    demo = synthesize("lift", seed=0)
    hands = {"right": load_hand("parallel_gripper")}
    expert, _ = retarget_demo(demo, hands, RetargetConfig(fps=30.0))
    prepared = prepare_demo(demo, fps=30.0, side="right")
    shape = prepared.shape()
    table = table_of(prepared, shape)
    half = expert.num_steps // 2
    eh = expert.hands[0]
    tips, near = eh.fingertips.copy(), eh.tip_distance.copy()
    tips[half:, :, 2] += 0.12  # targets the hand's joints do not reach: its fingertips stay 12 cm below
    near[half:] = 0.0  # and at the object, where the fingertip test applies
    broken = dataclasses.replace(expert, hands=(dataclasses.replace(eh, fingertips=tips, tip_distance=near),))
    return Task.build("lift", hands, expert, shape, table), Task.build("jump", hands, broken, shape, table)


def test_a_sound_expert_passes_its_training_test_and_a_jumping_path_is_flagged(tasks: tuple[Task, Task]) -> None:
    cfg = train_config("unibyd", 0, Budget())
    sound, jump = (check_task(t, cfg, stride=12) for t in tasks)
    assert sound["verdict"] == "ok" and sound["train"]["success"] >= 0.9
    assert sound["goal"]["within"] >= 0.9  # with full support the object stays within 3 cm / 30 deg
    assert sound["replay"]["success"] < sound["goal"]["within"]  # unsupported, the actions lose it more often
    c = cfg.env.termination
    last_start = sound["frames"] - 1 - c.t_stable - (c.t_min + c.t_stable)  # every episode can fail
    assert sound["starts"] == len(range(0, last_start + 1, 12)) and sound["stride"] == 12
    few = check_task(tasks[0], cfg, stride=1, max_starts=10)  # the stride widens to keep 10 starts at most
    assert few["stride"] == -(-(last_start + 1) // 10) and few["starts"] <= 10
    assert jump["verdict"] == "expert fails its training test" and jump["train"]["success"] <= 0.5
    assert next(iter(jump["train"]["failures"])) == "fingertip"  # the fingertip test ends them
    assert jump["goal"]["within"] >= 0.9  # the goal phase's test has no fingertip term: the object still follows


def test_the_table_and_summary_read_the_rows() -> None:
    def check(success: float, failures: dict[str, float]) -> dict:
        return {"success": success, "within": success, "lasted": 0.5, "failures": failures}

    rows = [
        {"task": "a/x", "group": "2-finger", "frames": 100, "starts": 10, "goal": check(0.9, {"object": 0.1}),
         "replay": check(0.25, {}), "train": check(0.8, {"fingertip": 0.2}) | {"lasted": 0.95}, "verdict": "ok"},
        {"task": "b/y", "group": "3-finger", "frames": 50, "starts": 4, "goal": check(0.0, {"too_few_contacts": 1.0}),
         "replay": check(0.0, {}), "train": check(0.0, {"object": 0.75, "fingertip": 0.5, "runaway": 0.25}),
         "verdict": "expert fails its training test"},
    ]  # fmt: skip
    header, body = check_table(rows)
    assert len(header) == len(body[0]) == 11
    assert body[0][4:] == ["80", "95", "fingertip 20", "90", "object 10", "25", "ok"]
    assert body[1][8] == "too_few_contacts 100"
    assert body[1][6] == "object 75, fingertip 50"  # the two most frequent causes
    assert summary_line([*rows, rows[1] | {"group": "mixed hands"}]) == (
        "1 of 2 tasks: the expert fails its own training test at β = 1 (mean success 40 %): b/y"
    )
    assert np.isclose(float(body[1][4]), 0.0)
