"""The trainer: an epoch runs and logs every term, a checkpoint restores exactly, a killed run
resumes the same curriculum, `base` switches the paper's mechanisms off, configs round-trip."""

from __future__ import annotations

import dataclasses
import json
import os
import signal
import subprocess
import sys
import time

import pytest
import torch

from tests.rl.conftest import TINY, TINY_ARGS
from unibyd.config_io import from_dict, to_json_dict
from unibyd.mdp.env import TaskVecEnv
from unibyd.mdp.task import Task
from unibyd.rl.cli import Train, method_config
from unibyd.rl.networks import ActorCritic
from unibyd.rl.ppo import PPOConfig, ppo_update
from unibyd.rl.runner import TrainConfig, Trainer
from unibyd.rl.select_best import CANDIDATES, SELECT_SEED, SELECTION, Candidates, score


def test_epochs_log_every_term_and_the_schedule(lift_gripper: Task, tmp_path) -> None:
    trainer = Trainer([lift_gripper], TINY, tmp_path)
    logs = trainer.run(epochs=2, progress=False)
    assert trainer.epoch == 2 and trainer.curriculum.samples == 2 * 8 * 8
    keys = set(logs[-1])
    assert {"reward/obj_pos", "reward/tip_thumb", "reward/action", "reward/goal", "schedule/beta", "schedule/w_imi",
            "schedule/w_goal", "schedule/entropy", "schedule/scale", "sr_window", "fps", "loss/bound"} <= keys  # fmt: skip
    lines = (tmp_path / "metrics.jsonl").read_text().splitlines()
    assert [json.loads(x)["epoch"] for x in lines] == [1, 2]
    assert logs[-1]["schedule/beta"] == pytest.approx(1 - 1 / 150)  # beta of the epoch just collected
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    tb = EventAccumulator(str(tmp_path / "tb"))
    tb.Reload()
    for key in ("reward/obj_pos", "schedule/beta", "schedule/w_imi", "schedule/w_goal", "schedule/entropy",
                "sr_window", "reward/total", "fps"):  # fmt: skip
        points = tb.Scalars(key)
        assert [p.step for p in points] == [64, 128]  # x axis: env steps
        assert points[-1].value == pytest.approx(logs[-1][key], rel=1e-6)


def test_a_seed_reproduces_the_run_bit_for_bit(lift_gripper: Task, tmp_path) -> None:
    """Same task, config and seed: identical parameters and logged metrics (wall-clock figures
    aside); another seed: different ones. (A run is chaotic in its inputs, docs/train.md: a 1e-12
    change to the expert's targets shows in the metrics' 2nd digit within 25 epochs.)"""

    def train(seed: int, name: str) -> tuple[list[torch.Tensor], list[dict]]:
        trainer = Trainer([lift_gripper], dataclasses.replace(TINY, seed=seed), tmp_path / name)
        logs = trainer.run(epochs=2, progress=False)
        clocked = ("fps", "time/", "minutes")
        kept = [{k: v for k, v in x.items() if not any(c in k for c in clocked)} for x in logs]
        return [p.detach().clone() for p in trainer.model.parameters()], kept

    (pa, la), (pb, lb), (pc, _) = train(3, "a"), train(3, "b"), train(4, "c")
    assert all(torch.equal(x, y) for x, y in zip(pa, pb, strict=True)) and la == lb
    assert not all(torch.equal(x, y) for x, y in zip(pa, pc, strict=True))


def test_a_time_budget_stops_the_run_and_checkpoints(lift_gripper: Task, tmp_path) -> None:
    """`max_minutes`: the run stops at the first epoch whose summed training time reaches it (0: after
    one epoch, however many epochs were asked) and writes its checkpoint."""
    trainer = Trainer([lift_gripper], dataclasses.replace(TINY, max_minutes=0.0), tmp_path)
    trainer.run(epochs=5, progress=False)
    assert trainer.epoch == 1
    assert torch.load(tmp_path / "checkpoint.pt", weights_only=False)["epoch"] == 1


def test_periodic_evaluation_keeps_the_best_policy(lift_gripper: Task, tmp_path) -> None:
    """`keep_top` 0: `best.pt` is the first highest periodic SR, no selection."""
    cfg = dataclasses.replace(TINY, eval_every=1, eval_trials=2, keep_top=0)
    logs = Trainer([lift_gripper], cfg, tmp_path).run(epochs=2, progress=False)
    assert {"eval/SR", "eval/SR_2cm", "eval/PE_cm", "eval/OE_deg"} <= set(logs[0])
    assert (tmp_path / "best.pt").exists()
    assert torch.load(tmp_path / "best.pt", weights_only=False)["best_sr"] == logs[-1]["eval/best_SR"]
    assert not (tmp_path / SELECTION).exists() and not (tmp_path / CANDIDATES).exists()


def test_candidates_keep_the_top_scores_earlier_on_ties() -> None:
    c = Candidates(2)
    assert c.offer((0.5, 0.5, -2.0), 10) == (True, [])
    assert c.offer((1.0, 1.0, -1.0), 20) == (True, [])
    assert c.offer((0.8, 0.9, -1.0), 30) == (True, [10])
    assert c.offer((0.8, 0.9, -1.0), 40) == (False, [40])  # ties the lowest kept: the earlier stays
    assert c.offer((1.0, 1.0, -0.5), 50) == (True, [30])  # same SR and lasted, lower PE
    assert [e for _, e in c.entries] == [50, 20]
    assert Candidates.from_list(2, json.loads(json.dumps(c.to_list()))) == c
    assert Candidates(0).offer((1.0, 1.0, 0.0), 1) == (False, [])


def test_the_best_checkpoint_is_chosen_by_re_evaluating_the_candidates(lift_gripper: Task, tmp_path) -> None:
    """The top-2 periodic checks (by SR, lasted, PE from the log) stay as candidates; the selection
    scores them and the last checkpoint on its own trials, and `best.pt` is the highest of those
    scores, which evaluating `best.pt` again reproduces."""
    from unibyd.rl.evaluate import EvalConfig, evaluate

    cfg = dataclasses.replace(TINY, eval_every=1, eval_trials=2, keep_top=2, select_trials=4)
    trainer = Trainer([lift_gripper], cfg, tmp_path)
    logs = trainer.run(epochs=4, progress=False)
    ranked = sorted(logs, key=lambda m: (score(m, "eval/"), -m["epoch"]), reverse=True)
    top = sorted(m["epoch"] for m in ranked[:2])
    assert sorted(int(p.stem.removeprefix("epoch")) for p in (tmp_path / CANDIDATES).iterdir()) == top
    sel = json.loads((tmp_path / SELECTION).read_text())
    rows = sel["candidates"]
    assert [r["epoch"] for r in rows] == sorted({*top, 4}) and sel["trials"] == 4
    chosen = max(rows, key=lambda r: (score(r), r["epoch"]))
    assert sel["chosen"] == chosen["epoch"]
    assert (tmp_path / "best.pt").read_bytes() == (tmp_path / chosen["file"] if chosen["file"] == "checkpoint.pt"
                                                   else tmp_path / CANDIDATES / chosen["file"]).read_bytes()  # fmt: skip
    best = torch.load(tmp_path / "best.pt", weights_only=False)
    assert best["epoch"] == chosen["epoch"]
    trainer.model.load_state_dict(best["model"])
    again = evaluate(trainer.model, lambda n: TaskVecEnv([lift_gripper], n, trainer.env.cfg, nthread=1),
                     EvalConfig(trials=4, seed=SELECT_SEED, stream="validation")).as_dict()  # fmt: skip
    assert score(again) == score(chosen)
    # resumed when finished (a bench entry killed in its final evaluation): the selection stands as it is
    written = (tmp_path / SELECTION).read_bytes()
    resumed = Trainer([lift_gripper], cfg, tmp_path)
    resumed.load()
    resumed.evaluate_policy = lambda cfg: pytest.fail(f"a finished selection was re-evaluated ({cfg.trials} trials)")
    resumed.run(epochs=0, progress=False)
    assert (tmp_path / SELECTION).read_bytes() == written
    # one epoch more: a new last checkpoint, so a new selection
    resumed = Trainer([lift_gripper], cfg, tmp_path)
    resumed.load()
    resumed.run(epochs=1, progress=False)
    assert 5 in [r["epoch"] for r in json.loads((tmp_path / SELECTION).read_text())["candidates"]]


def test_checkpoint_restores_model_optimiser_and_curriculum(lift_gripper: Task, tmp_path) -> None:
    a = Trainer([lift_gripper], TINY, tmp_path)
    a.run(epochs=2, progress=False)
    b = Trainer([lift_gripper], dataclasses.replace(TINY, seed=7), tmp_path / "other")
    b.load(tmp_path / "checkpoint.pt")
    for pa, pb in zip(a.model.state_dict().values(), b.model.state_dict().values(), strict=True):
        assert torch.equal(pa, pb)
    assert b.curriculum.state_dict() == a.curriculum.state_dict() and b.epoch == 2
    sa, sb = a.optimiser.state_dict(), b.optimiser.state_dict()
    assert sa["state"].keys() == sb["state"].keys() and len(sa["state"]) > 0
    for k, state in sa["state"].items():  # Adam's moments and step counts, value for value
        assert state.keys() == sb["state"][k].keys()
        assert all(torch.equal(torch.as_tensor(v), torch.as_tensor(sb["state"][k][n])) for n, v in state.items())
    assert [g["lr"] for g in sa["param_groups"]] == [g["lr"] for g in sb["param_groups"]]


def test_a_killed_run_resumes_its_curriculum(lift_file, tmp_path) -> None:
    run = tmp_path / "run"
    base = ["train", "--demo", str(lift_file), "--hand", "parallel_gripper", "--fps", "30", "--run", str(run),
            "--quiet", "--no-cache", *TINY_ARGS, "--train.checkpoint-every", "1"]  # fmt: skip
    proc = subprocess.Popen([sys.executable, "-m", "unibyd.cli", *base, "--train.max-epochs", "1000"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)  # fmt: skip
    deadline = time.time() + 120
    while time.time() < deadline:
        metrics = run / "metrics.jsonl"
        if metrics.exists() and len(metrics.read_text().splitlines()) >= 3:
            break
        time.sleep(0.2)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    saved = torch.load(run / "checkpoint.pt", weights_only=False)
    e = saved["epoch"]
    assert e >= 2
    from unibyd.cli import main

    main([*base, "--resume", "--train.max-epochs", str(e + 2)])
    final = torch.load(run / "checkpoint.pt", weights_only=False)
    assert final["epoch"] == e + 2
    assert final["curriculum"]["samples"] == (e + 2) * 8 * 8
    epochs = [json.loads(x)["epoch"] for x in (run / "metrics.jsonl").read_text().splitlines()]
    assert epochs == list(range(1, e + 3))  # lines logged after the checkpoint by the killed run are dropped


def test_a_run_folder_is_not_overwritten(lift_file, tmp_path) -> None:
    (tmp_path / "checkpoint.pt").write_bytes(b"x")
    from unibyd.cli import main

    with pytest.raises(SystemExit, match="already holds a run"):
        main(["train", "--demo", str(lift_file), "--hand", "parallel_gripper", "--fps", "30", "--run", str(tmp_path),
              "--quiet", *TINY_ARGS])  # fmt: skip


def test_base_switches_the_paper_mechanisms_off() -> None:
    cfg = method_config(TrainConfig(), "base")
    assert not cfg.env.shadow.enabled and cfg.ppo.c_bound == 0.0
    c = cfg.curriculum
    assert (c.w_goal_max, c.w_goal_min, c.entropy_start) == (0.0, 0.0, 0.0) and c.w_imi_min == c.w_imi_max
    assert method_config(TrainConfig(), "unibyd") == TrainConfig()


def test_configs_round_trip_through_json(lift_file) -> None:
    t = Train(demo=lift_file, hand="parallel_gripper", train=TINY)
    back = from_dict(Train, json.loads(json.dumps(to_json_dict(t))))
    assert back == t


def _sampled_batch(n: int) -> tuple[ActorCritic, torch.Tensor, torch.Tensor, dict[str, torch.Tensor]]:
    """A 4-in / 2-out policy, n observations, its means there and a PPO batch of its own samples
    with zero advantages, values and returns (tests set what they need)."""
    torch.manual_seed(0)
    model = ActorCritic(4, 2, torch.ones(4, dtype=torch.bool))
    obs = torch.randn(n, 4)
    with torch.no_grad():
        dist, mu0 = model.distribution(obs)
        actions = dist.sample()
    batch = {"obs": obs, "actions": actions, "log_probs": dist.log_prob(actions).sum(-1), "values": torch.zeros(n),
             "advantages": torch.zeros(n), "returns": torch.zeros(n), "mu": mu0,
             "log_std": model.log_std.detach().expand_as(mu0).clone()}  # fmt: skip
    return model, obs, mu0, batch


def test_ppo_update_moves_the_mean_towards_advantaged_actions() -> None:
    model, obs, mu0, batch = _sampled_batch(256)
    actions = batch["actions"]
    batch["advantages"] = actions[:, 0] - actions[:, 0].mean()  # larger first action component is better
    opt = torch.optim.Adam(model.parameters(), lr=1e-3)
    stats = ppo_update(model, opt, batch, PPOConfig(minibatch=64, epochs=3, kl_target=None), 0.0,
                       torch.Generator().manual_seed(0))  # fmt: skip
    with torch.no_grad():
        _, mu1 = model.distribution(obs)
    assert float((mu1 - mu0)[:, 0].mean()) > 0.01 and abs(float((mu1 - mu0)[:, 1].mean())) < 0.01
    assert stats["clip_frac"] > 0  # lr 1e-3 over 3 passes moves some ratios past 1 +- 0.2
    fresh, obs, _, same = _sampled_batch(256)
    same["advantages"] = batch["advantages"]
    with torch.no_grad():  # the stored log-probabilities as the model computes them (of the clipped action)
        same["log_probs"] = fresh.log_prob(fresh.distribution(obs)[0], same["actions"]).sum(-1)
    still = ppo_update(fresh, torch.optim.Adam(fresh.parameters(), lr=0.0), same, PPOConfig(minibatch=64, epochs=1,
                       kl_target=None), 0.0, torch.Generator().manual_seed(0))  # fmt: skip
    assert still["kl"] < 1e-12 and still["clip_frac"] == 0.0  # lr 0: nothing moves, no ratio is clipped


def test_behaviour_cloning_term_pulls_the_mean_to_the_expert() -> None:
    model, obs, mu0, batch = _sampled_batch(128)
    expert = torch.full((128, 2), 0.5)
    batch |= {"expert": expert, "mask": torch.tensor([[1.0, 0.0]]).expand(128, 2)}
    opt = torch.optim.Adam(model.parameters(), lr=1e-3)
    ppo_update(model, opt, batch, PPOConfig(minibatch=64, epochs=10, normalise_advantages=False), 0.0,
               torch.Generator().manual_seed(0), bc_coef=1.0)  # fmt: skip
    with torch.no_grad():
        _, mu1 = model.distribution(obs)
    before, after = (mu0 - expert)[:, 0].abs().mean(), (mu1 - expert)[:, 0].abs().mean()
    assert after < 0.5 * before  # the masked-out dimension is not cloned
    assert (mu1 - expert)[:, 1].abs().mean() > 0.8 * (mu0 - expert)[:, 1].abs().mean()


def test_a_checkpoint_of_another_model_is_refused_clearly(lift_gripper: Task, tmp_path) -> None:
    from unibyd.rl.networks import CheckpointError

    a = Trainer([lift_gripper], TINY, tmp_path)
    a.save()
    wider = dataclasses.replace(TINY, network=dataclasses.replace(TINY.network, actor=(64, 64)))
    with pytest.raises(CheckpointError, match="does not fit this model"):
        Trainer([lift_gripper], wider, tmp_path).load()
