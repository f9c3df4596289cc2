"""Data-parallel PPO with two gloo processes on the CPU: after N updates every rank holds identical
parameters and statistics, equal to one process updating on the concatenated batch (each minibatch
the union of the ranks' minibatches); and `unibyd train` under two processes trains one model with
one writer."""

from __future__ import annotations

import dataclasses
import json
import os
import socket
import subprocess
import sys
from pathlib import Path

import pytest
import torch
import torch.multiprocessing as mp

from unibyd.rl.distributed import Collective, Local
from unibyd.rl.networks import ActorCritic, NetworkConfig
from unibyd.rl.ppo import PPOConfig, ppo_update

OBS, ACT, B, UPDATES = 12, 4, 64, 3
CFG = dataclasses.replace(PPOConfig(), minibatch=16, epochs=2, kl_target=0.01, c_bound=0.1)


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _model() -> ActorCritic:
    torch.manual_seed(0)
    return ActorCritic(OBS, ACT, torch.ones(OBS, dtype=torch.bool), NetworkConfig(actor=(32,), critic=(32,)))


def _batch(rank: int, update: int) -> dict[str, torch.Tensor]:
    g = torch.Generator().manual_seed(1000 * update + rank)
    r = lambda *s: torch.randn(*s, generator=g)
    mu = r(B, ACT) * 0.3
    return {"obs": r(B, OBS) * 2 + 1, "actions": mu + 0.3 * r(B, ACT), "mu": mu, "log_std": torch.full((B, ACT), -1.0),
            "log_probs": r(B) - 3, "values": r(B), "advantages": r(B), "returns": r(B),
            "mask": torch.ones(B, ACT), "expert": r(B, ACT)}  # fmt: skip


def _train(model: ActorCritic, batches: list[dict[str, torch.Tensor]], comm: Local, shards: int) -> None:
    opt = torch.optim.Adam(model.parameters(), lr=CFG.lr)
    gen = torch.Generator().manual_seed(7)
    cfg = dataclasses.replace(CFG, minibatch=CFG.minibatch * shards)
    for batch in batches:
        model.value_normaliser.update(batch["returns"][:, None], comm)
        ppo_update(model, opt, batch, cfg, 1e-3, gen, comm, bc_coef=0.05, shards=shards)
        model.normaliser.update(batch["obs"], comm)


def _worker(rank: int, port: int, out: str) -> None:
    import torch.distributed as dist

    dist.init_process_group("gloo", init_method=f"tcp://127.0.0.1:{port}", rank=rank, world_size=2)
    torch.set_num_threads(1)
    model = _model()
    _train(model, [_batch(rank, u) for u in range(UPDATES)], Collective(), shards=1)
    torch.save(model.state_dict(), Path(out) / f"rank{rank}.pt")
    Collective().close()


def test_two_ranks_equal_one_process_on_the_concatenated_batch(tmp_path) -> None:
    mp.spawn(_worker, args=(_free_port(), str(tmp_path)), nprocs=2)  # type: ignore[attr-defined]
    ranks = [torch.load(tmp_path / f"rank{r}.pt") for r in range(2)]
    for k in ranks[0]:
        assert torch.equal(ranks[0][k], ranks[1][k]), f"ranks differ in {k}"
    single = _model()
    batches = [{k: torch.cat([_batch(0, u)[k], _batch(1, u)[k]]) for k in _batch(0, u)} for u in range(UPDATES)]
    _train(single, batches, Local(), shards=2)
    start = _model().state_dict()
    for k, v in single.state_dict().items():
        assert torch.allclose(ranks[0][k].double(), v.double(), atol=2e-5, rtol=1e-5), f"{k} differs from one process"
        if k.startswith("actor") and v.dtype.is_floating_point:
            assert not torch.equal(v, start[k])  # the updates did something
    assert float(ranks[0]["normaliser.count"]) == 2 * B * UPDATES


def test_train_under_torchrun_has_one_writer(lift_file, tmp_path) -> None:
    """`torchrun --nproc-per-node 2 -m unibyd.cli -- train ...` (the `--` keeps torchrun from reading
    `--run` as its `--run-path`): one config, one metrics log, one checkpoint,
    and the curriculum counts both processes' samples."""
    pytest.importorskip("torch.distributed.run")
    from tests.rl.conftest import TINY_ARGS

    run = tmp_path / "run"
    cmd = [sys.executable, "-m", "torch.distributed.run", "--nproc-per-node", "2", "--master-port", str(_free_port()),
           "-m", "unibyd.cli", "--", "train", "--demo", str(lift_file), "--hand", "parallel_gripper", "--fps", "30",
           "--run", str(run), "--quiet", *TINY_ARGS, "--train.max-epochs", "2", "--train.eval-every", "0"]  # fmt: skip
    env = dict(os.environ, OMP_NUM_THREADS="1")
    done = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr[-2000:]
    info = json.loads((run / "config.json").read_text())
    assert info["processes"] == 2
    state = torch.load(run / "checkpoint.pt", weights_only=False)
    assert state["epoch"] == 2 and state["curriculum"]["samples"] == 2 * 2 * 8 * 8  # 2 ranks x 2 epochs x 8 envs x 8
    assert len((run / "metrics.jsonl").read_text().splitlines()) == 2
