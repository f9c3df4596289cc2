"""`unibyd eval` on a trained run: the JSON and markdown summaries, the report with its training
curves, and a rollout video that shows the same episode the evaluation's trial 0 runs."""

from __future__ import annotations

import json

import imageio.v3 as iio
import numpy as np
import pytest
import torch

from tests.rl.conftest import TINY, TINY_ARGS
from unibyd.mdp.env import TaskVecEnv
from unibyd.mdp.task import Task
from unibyd.rl.evaluate import EvalConfig, evaluate, from_frames, rollout_qpos
from unibyd.rl.networks import ActorCritic


def test_eval_writes_summaries_report_and_video(lift_file, tmp_path) -> None:
    from unibyd.cli import main

    run = tmp_path / "run"
    main(["train", "--demo", str(lift_file), "--hand", "parallel_gripper", "--fps", "30", "--run", str(run),
          "--quiet", *TINY_ARGS, "--train.max-epochs", "2", "--train.eval-every", "1", "--train.eval-trials", "2",
          "--train.select-trials", "2"])  # fmt: skip
    video = tmp_path / "rollout.gif"
    main(["eval", "--run", str(run), "--trials", "3", "--video", str(video)])
    summary = json.loads((run / "eval.json").read_text())
    assert summary["trials"] == 3 and summary["tasks"][0]["video"] == str(video)
    assert summary["checkpoint"] == "last" and summary["epoch"] == 2 and summary["eval_config"]["trials"] == 3
    assert summary["SR"] == summary["tasks"][0]["SR"] and summary["SR"] * 3 == round(summary["SR"] * 3)
    assert (run / "curves.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    report = (run / "report.md").read_text()
    assert "Trained 2 epochs" in report and "curves.png" in report and "rollout.gif" in report
    assert iio.imread(video).shape[0] >= 1
    # a quick evaluation over fewer trials does not replace eval.json or report.md: it goes beside them
    main(["eval", "--run", str(run), "--trials", "2", "--from-frames", "20"])
    assert json.loads((run / "eval.json").read_text())["trials"] == 3 and (run / "report.md").read_text() == report
    summary = json.loads((run / "eval_trials2.json").read_text())
    ff = summary["tasks"][0]["from_frames"]
    window = ff["policy"]["remaining"][0]
    assert summary["trials"] == 2 and ff["policy"]["starts"] == ff["expert"]["starts"] == list(range(0, window, 20))
    assert (run / "from_frames.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "Started every 20 frames" in (run / "eval_trials2.md").read_text()
    main(["eval", "--run", str(run), "--trials", "2", "--from-frames", "20", "--replace"])
    assert json.loads((run / "eval.json").read_text())["trials"] == 2
    assert "from_frames.png" in (run / "report.md").read_text()


def test_rollout_is_the_evaluation_trial_zero(lift_gripper: Task) -> None:
    torch.manual_seed(0)
    probe = TaskVecEnv([lift_gripper], 1, nthread=1)
    model = ActorCritic(probe.obs_size, probe.action_size, probe.layout.norm_mask, TINY.network)
    qpos, ok = rollout_qpos(model, probe)
    result = evaluate(model, lambda n: TaskVecEnv([lift_gripper], n, nthread=1), EvalConfig.nominal(1))
    assert len(qpos) + 1 == result.lengths[0]  # every step but the last (the env resets at once)
    assert ok == bool(result.successes[0])
    assert qpos.shape[1] == lift_gripper.scene.model.nq and torch.isfinite(torch.as_tensor(qpos)).all()


def test_one_policy_across_two_hands(lift_file, tmp_path) -> None:
    """`--also HAND` adds the same demonstration retargeted to another hand: one policy, both tasks in
    every epoch's batch, evaluated per task."""
    from unibyd.cli import main

    run = tmp_path / "run"
    main(["train", "--demo", str(lift_file), "--hand", "parallel_gripper", "--also", "three_finger", "--fps", "30",
          "--run", str(run), "--quiet", *TINY_ARGS, "--train.max-epochs", "1", "--train.eval-every", "0"])  # fmt: skip
    info = json.loads((run / "config.json").read_text())
    assert info["task"] == "lift/parallel_gripper_right + lift/three_finger_right"
    samples = torch.load(run / "checkpoint.pt", weights_only=False)["curriculum"]["samples"]
    assert samples == 2 * 8 * 8  # 8 envs per task, horizon 8
    main(["eval", "--run", str(run), "--trials", "2", "--checkpoint", "last"])
    summary = json.loads((run / "eval.json").read_text())
    assert [r["task"] for r in summary["tasks"]] == ["lift/parallel_gripper_right", "lift/three_finger_right"]
    assert summary["SR"] == sum(r["SR"] for r in summary["tasks"]) / 2
    assert "| mean |" in (run / "eval.md").read_text()


def test_lasted_is_the_share_of_the_window_before_each_trial_ended(lift_gripper: Task) -> None:
    """`lasted`: a success runs the whole window from frame 0 (every one of its steps); a policy that
    fails at once lasts a few steps of it."""
    factory = lambda n: TaskVecEnv([lift_gripper], n, nthread=1)
    expert = evaluate(None, factory, EvalConfig(trials=4))  # the Retarget replay: the expert's actions
    window = lift_gripper.num_frames - 1
    assert expert.window == window
    assert all(n == window for n, ok in zip(expert.lengths, expert.successes, strict=True) if ok)
    assert expert.as_dict()["lasted"] == pytest.approx(float(np.mean(np.minimum(expert.lengths, window))) / window)
    torch.manual_seed(0)
    probe = factory(1)
    model = ActorCritic(probe.obs_size, probe.action_size, probe.layout.norm_mask, TINY.network)
    untrained = evaluate(model, factory, EvalConfig(trials=2))
    assert not untrained.successes.any() and 0.0 < untrained.lasted < expert.lasted


def test_from_frames_starts_in_the_experts_state_at_every_kth_frame(lift_gripper: Task) -> None:
    """`from_frames`: one unperturbed episode from each k-th frame; frame 0's is the evaluation's
    trial 0; no episode outlasts the window; a success lasts exactly the steps left; batching does
    not change an episode."""
    factory = lambda n: TaskVecEnv([lift_gripper], n, nthread=1)
    window = lift_gripper.num_frames - 1
    torch.manual_seed(0)
    probe = factory(1)
    model = ActorCritic(probe.obs_size, probe.action_size, probe.layout.norm_mask, TINY.network)
    for who in (None, model):
        res = from_frames(who, factory, every=7)
        assert res.starts.tolist() == list(range(0, window, 7))
        assert (res.remaining == window - res.starts).all()
        assert (res.lengths >= 1).all() and (res.lengths <= res.remaining).all()
        assert (res.lengths[res.successes] == res.remaining[res.successes]).all()
        trial0 = evaluate(who, factory, EvalConfig.nominal(1))
        assert res.lengths[0] == trial0.lengths[0] and res.successes[0] == trial0.successes[0]
        again = from_frames(who, factory, every=7, batch=3)
        assert (again.lengths == res.lengths).all() and (again.successes == res.successes).all()
    expert, untrained = from_frames(None, factory, every=7), from_frames(model, factory, every=7)
    assert expert.successes.sum() > untrained.successes.sum()  # the expert's actions carry the box to the end
    with pytest.raises(ValueError, match="positive"):
        from_frames(None, factory, every=0)
