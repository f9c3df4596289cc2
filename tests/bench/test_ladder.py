"""The ablation ladder's steps differ only in the mechanism they name: +GR+LSC with its entropy
bonus off trains bit for bit like +GR while no action mean passes the bound (the bound loss then
adds exactly zero gradient), and with the bonus on it trains differently."""

from __future__ import annotations

import dataclasses

import torch

from tests.mdp.conftest import lift_gripper  # noqa: F401  (fixture)
from tests.rl.conftest import TINY as TINY_TRAIN
from unibyd.bench.runner import Budget, train_config
from unibyd.mdp.task import Task
from unibyd.rl.runner import TrainConfig, Trainer

BUDGET = Budget(max_epochs=3, max_minutes=None, num_envs=8, eval_every=0, trials=2, t_decay=1.0, select_trials=2)
"""`t_decay` = 1 epoch: the goal reward is on from the second epoch (`T_early` = 2/3)."""


def _config(method: str, entropy_decay: float | None = None, entropy_start: float | None = None) -> TrainConfig:
    cfg = train_config(method, 0, BUDGET)
    cur = cfg.curriculum
    if entropy_decay is not None:
        cur = dataclasses.replace(cur, t_entropy_decay=entropy_decay)
    if entropy_start is not None:
        cur = dataclasses.replace(cur, entropy_start=entropy_start)
    return dataclasses.replace(cfg, curriculum=cur, ppo=TINY_TRAIN.ppo, network=TINY_TRAIN.network, nthread=1,
                               keep_top=0)  # fmt: skip


def _train(task: Task, cfg: TrainConfig, run_dir) -> tuple[list[torch.Tensor], list[dict]]:
    trainer = Trainer([task], cfg, run_dir)
    logs = trainer.run(epochs=3, progress=False)
    return [p.detach().clone() for p in trainer.model.parameters()], logs


def test_gr_lsc_without_its_entropy_bonus_trains_exactly_like_gr(lift_gripper: Task, tmp_path) -> None:  # noqa: F811
    gr, gr_logs = _train(lift_gripper, _config("gr", entropy_decay=100.0), tmp_path / "gr")
    assert gr_logs[-1]["schedule/w_goal"] > 0 and gr_logs[0]["schedule/entropy"] == 0  # the goal reward acts
    quiet, quiet_logs = _train(lift_gripper, _config("gr_lsc", entropy_decay=100.0, entropy_start=0.0), tmp_path / "q")
    assert all(x["loss/bound"] == 0 for x in quiet_logs)  # the premise: no mean past the bound
    assert all(torch.equal(a, b) for a, b in zip(gr, quiet, strict=True))
    lsc, lsc_logs = _train(lift_gripper, _config("gr_lsc", entropy_decay=100.0), tmp_path / "lsc")
    assert lsc_logs[0]["schedule/entropy"] > 0
    assert not all(torch.equal(a, b) for a, b in zip(gr, lsc, strict=True))
