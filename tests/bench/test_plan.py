"""`unibyd bench --dry-run`: the entries to run, each one's estimate from the folder's finished
entries (hand-computed here), and what the inputs lack."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import pytest

from unibyd.bench.plan import RETARGET_SECONDS, SECONDS_PER_EPOCH, estimate, missing_inputs
from unibyd.bench.runner import Budget, Paths, entry_path
from unibyd.bench.suite import TaskSpec

LIFT = TaskSpec("lift", "synth:lift", "parallel_gripper", "2-finger")
POUR = TaskSpec("pour", "synth:pour", "three_finger", "3-finger")
GRAB = TaskSpec("lift", "grab:cubesmall_lift", "panda_gripper/panda_gripper_glb.urdf", "2-finger")


def _finish(out: Path, task: TaskSpec, method: str, seed: int, seconds: float, epochs: int) -> None:
    path = entry_path(out, task, method, seed)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps({"protocol": 2, "task": task.name, "method": method, "seed": seed,
                                "seconds": seconds, "epochs": epochs}))  # fmt: skip


def test_estimates_come_from_the_finished_entries(tmp_path: Path) -> None:
    budget = Budget(max_epochs=100, max_minutes=None)
    assert [p.seconds for p in estimate([(LIFT, "unibyd", 0, budget), (LIFT, "retarget", 0, budget)], tmp_path,
                                        "smoke")] == [100 * SECONDS_PER_EPOCH["smoke"], RETARGET_SECONDS]  # fmt: skip
    _finish(tmp_path, LIFT, "unibyd", 0, seconds=300.0, epochs=100)  # 3 s per epoch on LIFT
    _finish(tmp_path, LIFT, "base", 0, seconds=100.0, epochs=100)  # 1 s per epoch: the median is 2 s
    _finish(tmp_path, POUR, "unibyd", 0, seconds=900.0, epochs=100)  # 9 s per epoch on POUR
    _finish(tmp_path, LIFT, "retarget", 0, seconds=30.0, epochs=0)
    capped = dataclasses.replace(budget, max_minutes=1.0)
    jobs = [(LIFT, "unibyd", 1, budget), (POUR, "base", 1, budget), (GRAB, "se", 0, budget),
            (LIFT, "gr", 1, capped), (LIFT, "retarget", 1, budget)]  # fmt: skip
    got = estimate(jobs, tmp_path, "smoke")
    assert [p.seconds for p in got] == [200.0, 900.0, 300.0, 60.0, 30.0]  # GRAB: the median of 3, 1, 9 s
    assert [p.basis for p in got] == ["2 finished on this task", "1 finished on this task", "3 finished entries",
                                      "2 finished on this task", "1 finished replays"]  # fmt: skip


def test_missing_inputs_are_named(tmp_path: Path) -> None:
    assert missing_inputs([LIFT], Paths()) == []
    assert missing_inputs([GRAB], Paths()) == [
        "cubesmall_lift/panda_gripper_glb: needs GRAB data (--data DIR with cubesmall_lift.npz)",
        "cubesmall_lift/panda_gripper_glb: needs the robot hands folder (--hands-dir DIR with "
        "panda_gripper/panda_gripper_glb.urdf)",
    ]
    assert missing_inputs([GRAB], Paths(tmp_path, tmp_path)) == [
        f"cubesmall_lift/panda_gripper_glb: no {tmp_path / 'cubesmall_lift.npz'}",
        f"cubesmall_lift/panda_gripper_glb: no {tmp_path / 'panda_gripper/panda_gripper_glb.urdf'}",
    ]


def test_the_dry_run_lists_what_is_left_and_runs_nothing(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from unibyd.bench.suite import tier_tasks
    from unibyd.cli import main

    smoke = tier_tasks("smoke")[0]
    _finish(tmp_path, smoke, "unibyd", 0, seconds=720.0, epochs=100)  # 7.2 s per epoch: 3 x 720 s = 0.6 h
    main(["bench", "--tier", "smoke", "--out", str(tmp_path), "--methods", "unibyd", "base", "--seeds", "2",
          "--workers", "2", "--dry-run"])  # fmt: skip
    out = capsys.readouterr().out
    assert "3 entries to run, 1 finished" in out and "about 0.3 h with 2 worker(s) (0.6 entry-hours)" in out
    assert sorted(p.name for p in (tmp_path / "runs").rglob("*")) == sorted(
        ["lift__parallel_gripper", "unibyd", "seed0.json"]
    )
