"""Benchmark methods: each is UniBYD's trainer with one documented mechanism switched on or off.

All share the environment, the hand, the early stopping and the evaluation (as in the paper); the
`mechanism` line is printed in the report. `retarget` trains nothing: the expert's own actions in
physics without support (the Retarget baseline).

Not here yet (issue 8): the ManipTrans-style residual policy on a hand-only imitator with its
gravity / friction curricula, and the DexMachina-style virtual object controller with its product
reward; `v_morph` ablation (needs a mixed-hand run) and the +-50 % sensitivity sweeps.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

from unibyd.mdp.rewards import RewardConfig, Term
from unibyd.rl.cli import method_config
from unibyd.rl.runner import TrainConfig


@dataclasses.dataclass(frozen=True)
class Method:
    name: str
    mechanism: str
    config: Callable[[TrainConfig], TrainConfig] | None  # None: no training (the Retarget baseline)


def _base(cfg: TrainConfig) -> TrainConfig:
    return method_config(cfg, "base")


def _with_shadow(cfg: TrainConfig, base: TrainConfig) -> TrainConfig:
    return dataclasses.replace(cfg, env=dataclasses.replace(cfg.env, shadow=base.env.shadow))


def _with_goal(cfg: TrainConfig, base: TrainConfig) -> TrainConfig:
    c = base.curriculum
    cur = dataclasses.replace(cfg.curriculum, w_goal_max=c.w_goal_max, w_goal_min=c.w_goal_min, w_imi_min=c.w_imi_min)
    return dataclasses.replace(cfg, curriculum=cur)


def _with_lsc(cfg: TrainConfig, base: TrainConfig) -> TrainConfig:
    cur = dataclasses.replace(cfg.curriculum, entropy_start=base.curriculum.entropy_start)
    return dataclasses.replace(cfg, curriculum=cur, ppo=dataclasses.replace(cfg.ppo, c_bound=base.ppo.c_bound))


TIPS = ("tip_thumb", "tip_index", "tip_middle", "tip_ring", "tip_little")
HAND_TERMS = ("wrist_pos", "wrist_rot", "wrist_vel", "wrist_angvel", "joint_vel", "joint_pos", *TIPS)
"""The hand-imitation reward terms (Only-RL drops them)."""


def _only_rl(cfg: TrainConfig) -> TrainConfig:
    reward: RewardConfig = cfg.env.reward
    zero = {k: Term(0.0, getattr(reward, k).sensitivity) for k in HAND_TERMS}
    return dataclasses.replace(cfg, env=dataclasses.replace(cfg.env, reward=dataclasses.replace(reward, **zero)))


def _no_anneal(cfg: TrainConfig) -> TrainConfig:
    c = cfg.curriculum
    return dataclasses.replace(cfg, curriculum=dataclasses.replace(c, anneal=False))


METHODS: dict[str, Method] = {
    m.name: m
    for m in [
        Method("retarget", "the expert's actions in physics, no support, no training", None),
        Method("base", "imitation reward only: no shadow engine, goal reward, entropy or bound loss", _base),
        Method("se", "base + shadow engine (action blending and decaying object support)",
               lambda c: _with_shadow(_base(c), c)),
        Method("gr", "base + goal reward with dynamic annealing", lambda c: _with_goal(_base(c), c)),
        Method("gr_lsc", "base + goal reward + entropy decay and bound loss",
               lambda c: _with_lsc(_with_goal(_base(c), c), c)),
        Method("unibyd", "shadow engine + goal reward with annealing + entropy decay + bound loss", lambda c: c),
        Method("only_rl", "UniBYD without the hand-imitation reward terms", _only_rl),
        Method("no_bound", "UniBYD without the bound loss",
               lambda c: dataclasses.replace(c, ppo=dataclasses.replace(c.ppo, c_bound=0.0))),
        Method("no_entropy", "UniBYD without the entropy bonus",
               lambda c: dataclasses.replace(c, curriculum=dataclasses.replace(c.curriculum, entropy_start=0.0))),
        Method("no_anneal", "UniBYD with the goal reward at fixed weights from the start (no annealing)", _no_anneal),
    ]
}  # fmt: skip
