"""Fixtures for the trainer tests: the MDP tests' synthetic tasks, and tiny training settings."""

from __future__ import annotations

import dataclasses

import pytest

from tests.mdp.conftest import lift_gripper  # noqa: F401  (fixture)
from unibyd.rl.networks import NetworkConfig
from unibyd.rl.ppo import PPOConfig
from unibyd.rl.runner import TrainConfig

TINY = TrainConfig(
    num_envs=8,
    ppo=dataclasses.replace(PPOConfig(), horizon=8, minibatch=32, epochs=2),
    network=NetworkConfig(actor=(32, 32), critic=(32, 32)),
    nthread=1,
)

TINY_ARGS = [
    "--train.num-envs", "8", "--train.ppo.horizon", "8", "--train.ppo.minibatch", "32", "--train.ppo.epochs", "2",
    "--train.network.actor", "32", "32", "--train.network.critic", "32", "32", "--train.nthread", "1",
]  # fmt: skip


@pytest.fixture(scope="session")
def lift_file(tmp_path_factory):
    from unibyd.cli import main

    path = tmp_path_factory.mktemp("demo") / "lift.npz"
    main(["human", "synth", "lift", "--out", str(path), "--seed", "0"])
    return path
