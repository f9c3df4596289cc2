"""Benchmark methods: each is UniBYD's trainer with one documented mechanism switched on or off.

All share the environment, the hand, the early stopping and the evaluation (as in the paper); the
`mechanism` line is printed in the report. `retarget` trains nothing: the expert's own actions in
physics without support (the Retarget baseline).

`maniptrans` and `dexmachina` are the ManipTrans- and DexMachina-style baselines (`_maniptrans`,
`_dexmachina`); `t_decay_x0.5` ... `t_entropy_decay_x1.5` the appendix's +-50 % sensitivity sweep
(`SENSITIVITY`), relative to the budget's schedule; `no_vmorph` the `v_morph` ablation (on the suite's
`mixed hands` tasks: with one hand `v_morph` is a constant).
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
    imitator: bool = False
    """Two stages (ManipTrans): first a hand-only imitator (`base` on the task without its object) for
    a third of the budget, then `config` (a residual policy on it) for the rest (`bench.runner`)."""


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


OBJECT_TERMS = ("obj_pos", "obj_rot", "obj_vel", "obj_angvel")


def _dexmachina(cfg: TrainConfig) -> TrainConfig:
    """DexMachina-style (`../shared/NOTES-peers.md`): `base` plus

    - a **virtual object controller**: the object support alone (no action blending, no
      action-imitation reward, no behaviour cloning), DexMachina's gains (kp 1000, kv 10 at the
      reference mass) with its 50 N force limit, held at full strength for the first fifth of
      `T_decay`, then decayed exponentially in gain (`support_decay`) to 0 at `T_decay`;
    - the **task reward** `5 exp(-20 d_pos) exp(-5 d_rot)` instead of the object imitation terms;
    - **auxiliary** terms, small: wrist position and orientation and fingertips at weight 0.1 with
      DexMachina's sensitivities 3, 10, 20, the contact-force term at 0.5 (DexMachina matches contact
      positions instead: our fingertip force term stands in for it);
    - **no dense hand imitation**: no joint position / velocity or wrist velocity terms.

    Not reproduced: its dial-back of the gains when episodes collapse."""
    c = _base(cfg)
    r = c.env.reward
    zero = {k: Term(0.0, getattr(r, k).sensitivity) for k in (*HAND_TERMS, *OBJECT_TERMS)}
    aux = {"wrist_pos": Term(0.1, 3.0), "wrist_rot": Term(0.1, 10.0)} | {k: Term(0.1, 20.0) for k in TIPS}
    reward = dataclasses.replace(r, **(zero | aux), contact_force=0.5, task=5.0, task_pos=20.0, task_rot=5.0)
    gains = dataclasses.replace(cfg.env.shadow.gains, kp_cfg=1000.0, kd_cfg=10.0, max_force=50.0)
    shadow = dataclasses.replace(cfg.env.shadow, enabled=True, blend=False, support=True,
                                 support_decay="exponential", gains=gains)  # fmt: skip
    cur = dataclasses.replace(c.curriculum, t_hold=0.2 * c.curriculum.t_decay)
    return dataclasses.replace(c, env=dataclasses.replace(c.env, reward=reward, shadow=shadow), curriculum=cur)


def _maniptrans(cfg: TrainConfig) -> TrainConfig:
    """ManipTrans-style, its second stage (`../shared/NOTES-peers.md`): `base` (imitation reward only:
    no shadow engine, no goal reward; strict time alignment, as every method here) learning a
    **residual** on the hand-only imitator of its first stage (`TrainConfig.base_policy`, set by the
    runner), with ManipTrans's **gravity curriculum** (the object's weight from 0 to full) and
    **friction curriculum** (3x down to 1x) over 0.4 `T_decay` (60 epochs of 32 steps at the paper's
    150: ManipTrans's 1,920 steps)."""
    c = _base(cfg)
    ramp = 0.4 * cfg.curriculum.t_decay
    cur = dataclasses.replace(c.curriculum, t_gravity=ramp, friction_start=3.0, t_friction=ramp)
    return dataclasses.replace(c, curriculum=cur)


def _linear_support(cfg: TrainConfig) -> TrainConfig:
    shadow = dataclasses.replace(cfg.env.shadow, support_decay="linear")
    return dataclasses.replace(cfg, env=dataclasses.replace(cfg.env, shadow=shadow))


def _no_vmorph(cfg: TrainConfig) -> TrainConfig:
    obs = dataclasses.replace(cfg.env.obs, morph=False)
    return dataclasses.replace(cfg, env=dataclasses.replace(cfg.env, obs=obs))


def _lifted_contacts(cfg: TrainConfig) -> TrainConfig:
    term = dataclasses.replace(cfg.env.termination, contact_lifted=0.01)
    return dataclasses.replace(cfg, env=dataclasses.replace(cfg.env, termination=term))


def _no_anneal(cfg: TrainConfig) -> TrainConfig:
    c = cfg.curriculum
    return dataclasses.replace(cfg, curriculum=dataclasses.replace(c, anneal=False))


def _lifted_fixed(cfg: TrainConfig) -> TrainConfig:
    """`lifted_contacts` at `no_anneal`'s fixed weights: with `lifted_contacts` beside it, it tells
    the gate's effect from that of the weights it lets the annealing move."""
    return _no_anneal(_lifted_contacts(cfg))


SENSITIVITY = {"t_decay": "T_decay", "t_early": "T_early", "t_entropy_decay": "T_entropy_decay"}
"""The appendix's sensitivity sweep: each of these `CurriculumConfig` fields at 0.5x and 1.5x."""


def _scaled(field: str, factor: float) -> Method:
    def make(cfg: TrainConfig) -> TrainConfig:
        value = getattr(cfg.curriculum, field) * factor
        return dataclasses.replace(cfg, curriculum=dataclasses.replace(cfg.curriculum, **{field: value}))

    what = f"UniBYD with {SENSITIVITY[field]} x {factor:g} (the sensitivity sweep)"
    return Method(f"{field}_x{factor:g}", what, make)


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
        Method("dexmachina", "DexMachina-style: decaying virtual object controller (support only, 50 N), "
               "product task reward exp(-20 d_pos) exp(-5 d_rot), small auxiliary wrist / fingertip / contact "
               "terms, no dense hand imitation, no goal reward", _dexmachina),
        Method("maniptrans", "ManipTrans-style: a residual policy on a hand-only imitator trained first (a third of "
               "the budget), imitation reward only, gravity (0 -> 1) and friction (3x -> 1x) curricula, no shadow "
               "engine, no goal reward", _maniptrans, imitator=True),
        Method("only_rl", "UniBYD without the hand-imitation reward terms", _only_rl),
        Method("linear_support", "UniBYD with the paper's literal support decay (gains K beta, not exponential)",
               _linear_support),
        Method("no_bound", "UniBYD without the bound loss",
               lambda c: dataclasses.replace(c, ppo=dataclasses.replace(c.ppo, c_bound=0.0))),
        Method("no_entropy", "UniBYD without the entropy bonus",
               lambda c: dataclasses.replace(c, curriculum=dataclasses.replace(c.curriculum, entropy_start=0.0))),
        Method("no_anneal", "UniBYD with the goal reward at fixed weights from the start (no annealing)", _no_anneal),
        Method("lifted_contacts", "UniBYD with the goal phase's contact count only where the expert's object "
               "is more than 1 cm up (TerminationConfig.contact_lifted)", _lifted_contacts),
        Method("lifted_fixed", "lifted_contacts with the goal reward at fixed weights from the start (no annealing)",
               _lifted_fixed),
        Method("no_vmorph", "UniBYD without v_morph in the observation (zeros; for tasks mixing hands)", _no_vmorph),
        *(_scaled(field, factor) for field in SENSITIVITY for factor in (0.5, 1.5)),
    ]
}  # fmt: skip
