"""The benchmark: its suite, a resumable sweep, and the report's numbers (the methods: test_methods)."""

from __future__ import annotations

import dataclasses
import json
import os
from pathlib import Path

import numpy as np
import pytest
import torch

from tests.conftest import shared_dir
from unibyd.bench.curves import curve_series
from unibyd.bench.report import group_table, load_rows, task_table, write_report
from unibyd.bench.runner import Budget, Paths, entry_path, run_sweep, task_budget
from unibyd.bench.suite import GRAB_CATEGORIES, GROUP_HANDS, TaskSpec, full_suite, select, tier_tasks
from unibyd.errors import BenchError

TINY = Budget(max_epochs=2, max_minutes=None, num_envs=4, eval_every=1, trials=2, t_decay=1.0, select_trials=2)
LIFT = TaskSpec("lift", "synth:lift", "parallel_gripper", "2-finger")


def test_full_suite_has_the_papers_groups_and_categories() -> None:
    tasks = full_suite()
    for group, least in (("2-finger", 8), ("3-finger", 8), ("5-finger", 8), ("5-finger two hands", 6)):
        cats = {t.category + t.demo for t in tasks if t.group == group}
        assert len(cats) >= least, group
    assert {t.group for t in tier_tasks("dev")} == {"2-finger", "3-finger", "5-finger", "5-finger two hands"}
    assert all(t.synthetic and "/" not in t.hand for t in tier_tasks("smoke"))  # no files needed
    one_hand = [t for t in select(tasks, hands=("inspire",)) if t.group != "mixed hands"]
    assert [t.hand for t in one_hand] == [GROUP_HANDS["5-finger"][0]] * len(GRAB_CATEGORIES)
    mixed = select(tasks, groups=("mixed hands",))
    assert mixed and all(len(t.hands) >= 2 for t in mixed)
    assert mixed[0].name == "lift/parallel_gripper+three_finger"
    pair = select(mixed, hands=("panda_gripper_glb.urdf+inspire",))
    assert [t.name for t in pair] == ["cubesmall_lift/panda_gripper_glb+inspire_hand_right"]
    budget = task_budget(Budget(max_minutes=30.0), pair[0])  # the full tier's default budget
    assert (budget.max_epochs, budget.max_minutes) == (1200, 120.0)  # the Inspire's epochs, for two hands


def test_grab_sequences_of_the_suite_exist() -> None:
    root = shared_dir()
    if root is None:
        pytest.skip("needs ../shared")
    for seq in GRAB_CATEGORIES.values():
        assert (root / "data" / "grab_s1" / f"{seq}.npz").exists(), seq
    for group in ("2-finger", "3-finger", "5-finger", "4-finger"):
        for hand in GROUP_HANDS[group]:
            assert "/" not in hand or (root / "assets" / "hands" / hand).exists(), hand


def test_sweep_writes_one_json_per_entry_resumes_and_reports(tmp_path: Path) -> None:
    heard: list[str] = []
    rows = run_sweep(
        [LIFT], ["retarget", "base"], 1, tmp_path, TINY, Paths(), progress=lambda r: heard.append(r["method"])
    )
    assert [r["method"] for r in rows] == ["retarget", "base"] == heard
    files = [entry_path(tmp_path, LIFT, m, 0) for m in ("retarget", "base")]
    assert all(f.exists() for f in files)
    trained = json.loads(files[1].read_text())
    assert trained["epochs"] == TINY.max_epochs and trained["trials"] == TINY.trials
    assert trained["env_steps"] == TINY.max_epochs * TINY.num_envs * 32  # horizon 32
    assert len(trained["curve"]) == TINY.max_epochs  # evaluated every epoch
    assert json.loads(files[0].read_text())["epochs"] == 0  # the Retarget baseline trains nothing
    stamps = [f.stat().st_mtime_ns for f in files]
    again = run_sweep(
        [LIFT], ["retarget", "base"], 1, tmp_path, TINY, Paths(), progress=lambda r: heard.append(r["method"])
    )
    assert [f.stat().st_mtime_ns for f in files] == stamps and again == rows  # skipped, same content
    assert heard == ["retarget", "base"]  # entries read back are not reported as run (the bar's rate)
    text = write_report(tmp_path).read_text()
    assert "| retarget |" in text and "| base |" in text and (tmp_path / "results.csv").exists()
    with pytest.raises(BenchError, match="unknown methods"):
        run_sweep([LIFT], ["nope"], 1, tmp_path, TINY, Paths())
    with pytest.raises(BenchError, match="--data"):
        run_sweep([TaskSpec("lift", "grab:cubesmall_lift", "parallel_gripper", "2-finger")], ["base"], 1,
                  tmp_path, TINY, Paths())  # fmt: skip


def test_curves_count_a_two_stage_entrys_imitator_first_and_keep_episode_length() -> None:
    """ManipTrans's residual curve starts where its imitator stopped, as its `steps_to_sr` does; a
    check without an ended episode (or an older JSON) has no length."""
    curve = [{"samples": 2048.0, "time/elapsed": 30.0, "eval/SR": 0.25, "episode/length": 12.5},
             {"samples": 4096.0, "time/elapsed": 90.0, "eval/SR": 1.0}]  # fmt: skip
    two_stage = curve_series({"curve": curve, "imitator_env_steps": 1000.0, "imitator_minutes": 2.0})
    assert two_stage["steps"] == [3048.0, 5096.0] and two_stage["minutes"] == [2.5, 3.5]
    assert two_stage["SR"] == [25.0, 100.0] and two_stage["length"][0] == 12.5
    assert np.isnan(two_stage["length"][1])
    one_stage = curve_series({"curve": curve})
    assert one_stage["steps"] == [2048.0, 4096.0] and one_stage["minutes"] == [0.5, 1.5]
    assert curve_series({"curve": None}) == {"steps": [], "minutes": [], "SR": [], "length": []}


def test_a_tiers_task_budget_and_the_command_lines_override(tmp_path: Path) -> None:
    """The dev Panda, Inspire and two-hand tasks have their own minutes (and epochs), the others the tier's; given
    ones win; a sweep trains each entry with its task's budget."""
    tier = Budget(max_minutes=30.0)
    dev = {t.group: t for t in tier_tasks("dev")}
    got = {g: (task_budget(tier, t).max_minutes, task_budget(tier, t).max_epochs) for g, t in dev.items()}
    assert got == {"2-finger": (60.0, 750), "3-finger": (30.0, 500), "5-finger": (50.0, 1200),
                   "5-finger two hands": (60.0, 500)}  # fmt: skip
    over = task_budget(tier, dev["5-finger"], max_minutes=5.0, max_epochs=7)
    assert (over.max_minutes, over.max_epochs, over.num_envs) == (5.0, 7, tier.num_envs)
    longer = dataclasses.replace(LIFT, hand="three_finger", max_epochs=3)  # another entry
    rows = run_sweep([LIFT, longer], ["base"], 1, tmp_path / "a", lambda t: task_budget(TINY, t), Paths())
    assert sorted(r["epochs"] for r in rows) == [TINY.max_epochs, 3]


def test_group_table_is_the_mean_over_tasks_then_over_seeds(tmp_path: Path) -> None:
    """Two seeds x two tasks of one group: per seed the task mean, then mean and std over seeds."""
    sr = {(0, "a"): 1.0, (0, "b"): 0.5, (1, "a"): 0.0, (1, "b"): 0.5}
    for (seed, task), value in sr.items():
        row = {"task": task, "group": "g", "method": "unibyd", "seed": seed, "SR": value, "PE_cm": 1.0 + seed,
               "OE_deg": 10.0, "steps_to_sr": 1000.0 if value >= 0.8 else None, "mechanism": "m"}  # fmt: skip
        path = tmp_path / "runs" / task / "unibyd" / f"seed{seed}.json"
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps(row))
    header, body = group_table(load_rows(tmp_path))
    assert header[1:4] == ["g SR [%]", "g PE [cm]", "g OE [deg]"]
    per_seed = [75.0, 25.0]  # seed 0: (100 + 50) / 2, seed 1: (0 + 50) / 2
    assert body[0][1] == f"{np.mean(per_seed):.1f} ± {np.std(per_seed):.1f}" == "50.0 ± 25.0"
    assert body[0][2] == "1.50 ± 0.50"  # PE at 0.01 cm
    assert body[0][4] == "1e+03 (1/4 runs)"
    # per task: SR at 2 cm beside SR, `—` where an entry has none (these rows have none)
    header, body = task_table(load_rows(tmp_path))
    assert header[3:6] == ["SR [%]", "SR at 2 cm [%]", "PE [cm]"] and body[0][4] == "—"
    for seed, value in ((0, 1.0), (1, 0.5)):
        path = tmp_path / "runs" / "a" / "unibyd" / f"seed{seed}.json"
        budget = {"epochs": 500 * (seed + 1), "train_minutes": 10.0 * (seed + 1)}
        path.write_text(json.dumps(json.loads(path.read_text()) | {"SR_2cm": value} | budget))
    _, body = task_table(load_rows(tmp_path))
    assert body[0][:5] == ["a", "unibyd", "2", "50.0 ± 50.0", "75.0 ± 25.0"]  # task a: SR 1.0 and 0.0
    assert header[-2:] == ["epochs", "train [min]"] and body[0][-2:] == ["750", "15.0"] and body[1][-1] == "—"


def test_reports_follow_the_papers_group_order_and_put_a_demo_across_hands_together(tmp_path: Path) -> None:
    """Groups in Table 1's order (2-, 3-, 5-finger, two hands) whatever order the runs came in; in the
    per-task table one demonstration's hands are side by side, in group order, methods in registry order."""
    runs = [("lift/barrett", "lift", "3-finger", "base"), ("pour/panda", "pour", "2-finger", "base"),
            ("lift/panda", "lift", "2-finger", "unibyd"), ("lift/panda", "lift", "2-finger", "base"),
            ("lift/two", "lift", "5-finger two hands", "base")]  # fmt: skip
    for task, demo, group, method in runs:
        row = {"task": task, "demo": demo, "group": group, "method": method, "seed": 0, "SR": 1.0, "PE_cm": 1.0,
               "OE_deg": 10.0, "steps_to_sr": None, "mechanism": "m"}  # fmt: skip
        path = tmp_path / "runs" / task.replace("/", "__") / method / "seed0.json"
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps(row))
    header, _ = group_table(load_rows(tmp_path))
    assert [h.removesuffix(" SR [%]") for h in header if h.endswith("SR [%]")] == [
        "2-finger", "3-finger", "5-finger two hands"]  # fmt: skip
    _, body = task_table(load_rows(tmp_path))
    assert [(r[0], r[1]) for r in body] == [("lift/panda", "base"), ("lift/panda", "unibyd"), ("lift/barrett", "base"),
                                            ("lift/two", "base"), ("pour/panda", "base")]  # fmt: skip


def test_reports_show_as_where_it_was_computed(tmp_path: Path) -> None:
    """AS comes from `unibyd score`'s `as.json` in an entry's run folder; entries without one show `—`."""
    for seed, scores in ((0, [6.0, 8.0]), (1, None)):
        row = {"task": "a", "group": "g", "method": "unibyd", "seed": seed, "SR": 1.0, "PE_cm": 1.0,
               "OE_deg": 10.0, "steps_to_sr": None, "mechanism": "m"}  # fmt: skip
        path = tmp_path / "runs" / "a" / "unibyd" / f"seed{seed}.json"
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps(row))
        if scores is not None:
            run = path.with_suffix("")
            run.mkdir()
            (run / "as.json").write_text(json.dumps({"tasks": [{"task": "a", "AS": float(np.mean(scores))}]}))
    header, body = group_table(load_rows(tmp_path))
    assert header[-1] == "AS (0-10)" and body[0][-1] == "7.0 (1/2 runs)"
    (tmp_path / "runs" / "a" / "unibyd" / "seed0" / "as.json").unlink()
    assert group_table(load_rows(tmp_path))[1][0][-1] == "—"


def test_the_ray_executor_runs_each_entry_as_a_ray_task(tmp_path: Path) -> None:
    """`--executor ray` on a local Ray instance: the same JSONs as the local executor, each entry run by
    a Ray worker process; entries already done are read, not sent again."""
    ray = pytest.importorskip("ray")
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    try:
        rows = run_sweep([LIFT], ["retarget", "base"], 1, tmp_path, TINY, Paths(), executor="ray")
        assert sorted(r["method"] for r in rows) == ["base", "retarget"]
        assert all(not r["worker"].endswith(f":{os.getpid()}") for r in rows)  # run by Ray's workers
        files = [entry_path(tmp_path, LIFT, m, 0) for m in ("retarget", "base")]
        assert all(f.exists() for f in files)
        trained = json.loads(files[1].read_text())
        assert trained["epochs"] == TINY.max_epochs and trained["trials"] == TINY.trials
        assert trained["env_steps"] == TINY.max_epochs * TINY.num_envs * 32
        stamps = [f.stat().st_mtime_ns for f in files]
        again = run_sweep([LIFT], ["retarget", "base"], 1, tmp_path, TINY, Paths(), executor="ray")
        assert [f.stat().st_mtime_ns for f in files] == stamps and sorted(map(json.dumps, again)) == sorted(
            map(json.dumps, rows)
        )
    finally:
        ray.shutdown()


def test_maniptrans_trains_a_hand_only_imitator_then_a_residual_on_it(tmp_path: Path) -> None:
    budget = dataclasses.replace(TINY, max_epochs=3, eval_every=0)
    (row,) = run_sweep([LIFT], ["maniptrans"], 1, tmp_path, budget, Paths())
    run = entry_path(tmp_path, LIFT, "maniptrans", 0).with_suffix("")
    first = json.loads((run / "imitator" / "config.json").read_text())
    assert first["inputs"]["hand_only"] and first["task"].endswith("/hand_only")
    second = json.loads((run / "config.json").read_text())
    assert second["resolved"]["base_policy"] == str(run / "imitator" / "checkpoint.pt")
    assert second["resolved"]["curriculum"]["friction_start"] == 3.0
    # a third of the epochs for the imitator, the rest for the residual; both count
    assert row["imitator_env_steps"] == 1 * budget.num_envs * 32 and row["epochs"] == 2
    assert row["env_steps"] == 3 * budget.num_envs * 32
    state = torch.load(run / "checkpoint.pt", weights_only=False)
    assert any(k.startswith("base.") for k in state["model"])  # the residual model holds its base


def test_the_vmorph_ablation_trains_one_policy_across_hands_without_the_descriptor(tmp_path: Path) -> None:
    from unibyd.bench.suite import MIXED

    task = MIXED[0]  # the synthetic lift on the built-in gripper and three-finger hand
    budget = dataclasses.replace(TINY, max_epochs=1, eval_every=0)
    rows = run_sweep([task], ["retarget", "no_vmorph"], 1, tmp_path, budget, Paths())
    assert [r["task"] for r in rows] == [task.name] * 2
    info = json.loads((entry_path(tmp_path, task, "no_vmorph", 0).with_suffix("") / "config.json").read_text())
    assert info["task"] == "lift/parallel_gripper_right + lift/three_finger_right"
    assert info["resolved"]["env"]["obs"]["morph"] is False
    for row in rows:  # each hand's figures kept; the entry's are their means
        hands = row["per_hand"]
        assert [h["task"] for h in hands] == ["lift/parallel_gripper_right", "lift/three_finger_right"]
        for key in ("SR", "PE_cm", "OE_deg", "lasted"):
            assert row[key] == pytest.approx(sum(h[key] for h in hands) / 2)


def test_report_videos_show_the_policy_at_each_snapshot_epoch(tmp_path: Path) -> None:
    """`unibyd bench report --videos`: the paper's epoch figure from the snapshots a budget keeps."""
    import imageio.v3 as iio

    budget = dataclasses.replace(TINY, snapshots=(1, 2), eval_every=0)
    run_sweep([LIFT], ["base"], 1, tmp_path, budget, Paths())
    run = entry_path(tmp_path, LIFT, "base", 0).with_suffix("")
    assert sorted(p.name for p in (run / "snapshots").iterdir()) == ["epoch1.pt", "epoch2.pt"]
    assert torch.load(run / "snapshots" / "epoch1.pt", weights_only=False)["epoch"] == 1
    text = write_report(tmp_path, videos=True).read_text()
    png = tmp_path / "figures" / "lift__parallel_gripper__base__seed0_epochs.png"
    assert str(png.relative_to(tmp_path)) in text
    assert iio.imread(png).shape == (2 * 240, 4 * 320, 3)  # a row per epoch, four moments each
    gif = iio.imread(png.with_suffix(".gif"))
    assert gif.shape[0] >= 2 and gif.shape[2] == 2 * 320  # the two epochs side by side
    labels = png.with_suffix(".txt").read_text().splitlines()
    assert [x.split(":")[0] for x in labels] == ["epoch 1", "epoch 2"]
