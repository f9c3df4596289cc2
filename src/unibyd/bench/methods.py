"""Benchmark methods: each is the trainer with documented mechanisms switched on or off.

**The paper's methods, exactly** (built on `rl.extensions.paper_form`: none of our extensions):

- `base`: the paper's observation and imitation reward; no shadow engine, no goal reward (so no
  annealing and no goal phase: the imitation phase's failure criteria throughout), no entropy bonus,
  no bound loss.
- Table 2's rungs, each `base` plus the paper's mechanisms it names (`LADDER`): `se` (+ the shadow
  engine: action blending and object support), `gr` (+ the goal reward with its annealing and the
  failure criteria's phases), `gr_lsc` (`gr` + entropy decay and bound loss); `se_gr` (`se` + the goal
  reward: the paper's Figure 5 "+SE+GR") and `unibyd-paper` (all four: UniBYD as the paper writes it).
  Table 2 lists +GR and +GR+LSC as "base with" their mechanisms, beside a separate UniBYD column,
  so they have no shadow engine.
- `only_rl`: no imitation at all (see `_only_rl`); `dexmachina`, `maniptrans`: the peers' baselines.

**Ours**: `unibyd` (the default `TrainConfig`: `unibyd-paper` plus every extension of
`rl.extensions.EXTENSIONS`) and `unibyd-without-<ext>` (one extension set back to the paper's: its
measured effect), and the appendix's ablations and sensitivity sweep, which are `unibyd` with one
setting changed: `no_bound`, `no_entropy`, `no_anneal`, `linear_support`, `lifted_contacts`,
`lifted_fixed`, `no_vmorph` (on the suite's `mixed hands` tasks: with one hand `v_morph` is a
constant), `t_decay_x0.5` ... `t_entropy_decay_x1.5` (relative to the budget's schedule).

`retarget` trains nothing: the expert's own actions in physics without support (the Retarget
baseline). `unibyd bench methods [--json]` prints every method's effective switches.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

from unibyd.mdp.rewards import RewardConfig, Term
from unibyd.rl.extensions import EXTENSIONS, get_path, paper_form, set_paths, without
from unibyd.rl.runner import TrainConfig


@dataclasses.dataclass(frozen=True)
class Method:
    name: str
    mechanism: str
    config: Callable[[TrainConfig], TrainConfig] | None  # None: no training (the Retarget baseline)
    imitator: bool = False
    """Two stages (ManipTrans): first a hand-only imitator (`base` on the task without its object) for
    a third of the budget, then `config` (a residual policy on it) for the rest (`bench.runner`)."""


SHADOW_FIELDS = ("env.shadow.enabled",)
"""The shadow engine's switch (action blending and object support, each on by default)."""
GOAL_FIELDS = ("curriculum.w_goal_max", "curriculum.w_goal_min", "curriculum.w_imi_min", "curriculum.failure_phase")
"""The goal reward with its annealing, and the failure criteria's phases that the annealing drives."""
LSC_FIELDS = ("curriculum.entropy_start", "ppo.c_bound")
"""Loss synergy and counterbalancing: the entropy bonus (decaying) and the bound loss."""


def _base(cfg: TrainConfig) -> TrainConfig:
    """The paper's `base` from a config: its extensions and all four mechanisms off."""
    c = paper_form(cfg)
    return set_paths(c, {"env.shadow.enabled": False, "curriculum.w_goal_max": 0.0, "curriculum.w_goal_min": 0.0,
                         "curriculum.w_imi_min": c.curriculum.w_imi_max, "curriculum.failure_phase": "imitation",
                         "curriculum.entropy_start": 0.0, "ppo.c_bound": 0.0})  # fmt: skip


def _with(fields: tuple[str, ...], cfg: TrainConfig, source: TrainConfig) -> TrainConfig:
    """`cfg` with `fields` taken from `source` (a mechanism switched on as the default has it)."""
    return set_paths(cfg, {f: get_path(source, f) for f in fields})


def _se(c: TrainConfig) -> TrainConfig:
    return _with(SHADOW_FIELDS, _base(c), c)


def _gr(c: TrainConfig) -> TrainConfig:
    return _with(GOAL_FIELDS, _base(c), c)


def _gr_lsc(c: TrainConfig) -> TrainConfig:
    return _with(LSC_FIELDS, _gr(c), c)


def _se_gr(c: TrainConfig) -> TrainConfig:
    return _with(GOAL_FIELDS, _se(c), c)


def _unibyd_paper(c: TrainConfig) -> TrainConfig:
    return _with(SHADOW_FIELDS, _gr_lsc(c), c)


LADDER: dict[str, tuple[str, tuple[str, ...]]] = {
    "se": ("base", SHADOW_FIELDS),
    "gr": ("base", GOAL_FIELDS),
    "gr_lsc": ("gr", LSC_FIELDS),
    "se_gr": ("se", GOAL_FIELDS),
    "unibyd-paper": ("gr_lsc", SHADOW_FIELDS),
}
"""Each rung of the paper's ladder: the rung below it and the only fields in which they differ."""


TIPS = ("tip_thumb", "tip_index", "tip_middle", "tip_ring", "tip_little")
HAND_TERMS = ("wrist_pos", "wrist_rot", "wrist_vel", "wrist_angvel", "joint_vel", "joint_pos", *TIPS)
"""The hand-imitation reward terms."""
OBJECT_TERMS = ("obj_pos", "obj_rot", "obj_vel", "obj_angvel")
"""The object-imitation reward terms."""


def _no_imitation_reward(r: RewardConfig) -> RewardConfig:
    """`r` with every imitation term at weight 0: hand, object, contact force, action imitation, and
    the power penalty (part of `R_imitation`, and alone a reward for ending episodes early)."""
    zero = {k: Term(0.0, getattr(r, k).sensitivity) for k in (*HAND_TERMS, *OBJECT_TERMS)}
    return dataclasses.replace(r, **zero, contact_force=0.0, power=0.0, action=Term(0.0, r.action.sensitivity))


def _only_rl(cfg: TrainConfig) -> TrainConfig:
    """Only-RL: the paper's UniBYD (`unibyd-paper`) with no imitation of any kind.

    The one learning signal left is the sparse goal reward `S_bonus` of a successful episode, at the
    fixed weight `w_goal_max` from the first epoch (with no imitation reward there is nothing to
    anneal from). No imitation reward term (hand, object, contact force, power), no action-imitation
    term, no behaviour cloning, no action blending, and the goal phase's failure criteria throughout
    (the object within `delta_pos S^3` / `delta_rot S^3` of the demonstration, enough contacts where
    the demonstration grasps; no fingertip test). What still comes from the demonstration is what
    defines the task: the object's path (the success test and the observation's object targets), the
    start states (the retargeted poses, as for every method), and the object support, a curriculum on
    the object (not the hand) that decays with `beta`. The observation is UniBYD's (it includes the
    expert's hand targets ahead, which no reward asks the policy to follow). The paper's Only RL
    ("UniBYD's reward settings without the imitation reward for robotic hand movement") keeps the
    object terms; this one does not (issue 41)."""
    c = _unibyd_paper(cfg)
    reward = _no_imitation_reward(c.env.reward)
    shadow = dataclasses.replace(c.env.shadow, blend=False)
    cur = dataclasses.replace(c.curriculum, anneal=False, w_imi_max=0.0, w_imi_min=0.0, failure_phase="goal")
    return dataclasses.replace(c, env=dataclasses.replace(c.env, reward=reward, shadow=shadow), curriculum=cur,
                               ppo=dataclasses.replace(c.ppo, c_bc=0.0))  # fmt: skip


def _dexmachina(cfg: TrainConfig) -> TrainConfig:
    """DexMachina-style (`../shared/NOTES-peers.md`; the paper's appendix: "we remove the dense
    imitation rewards ..., relying primarily on sparse goal rewards and auxiliary rewards"): `base`
    plus

    - the **sparse goal reward** `S_bonus` of a successful episode at the fixed weight `w_goal_max`
      from the first epoch (DexMachina anneals nothing), the goal phase's failure criteria throughout
      (no fingertip test: it imitates no hand);
    - a **virtual object controller**: the object support alone (no action blending), DexMachina's
      gains (kp 1000, kv 10 at the reference mass) with its 50 N force limit, held at full strength
      for the first fifth of `T_decay`, then decayed exponentially in gain to 0 at `T_decay`;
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
    gains = dataclasses.replace(c.env.shadow.gains, kp_cfg=1000.0, kd_cfg=10.0, max_force=50.0)
    shadow = dataclasses.replace(c.env.shadow, enabled=True, blend=False, support=True,
                                 support_decay="exponential", gains=gains)  # fmt: skip
    d = cfg.curriculum
    cur = dataclasses.replace(c.curriculum, t_hold=0.2 * c.curriculum.t_decay, anneal=False,
                              w_goal_max=d.w_goal_max, w_goal_min=d.w_goal_min, failure_phase="goal")  # fmt: skip
    return dataclasses.replace(c, env=dataclasses.replace(c.env, reward=reward, shadow=shadow), curriculum=cur)


def _maniptrans(cfg: TrainConfig) -> TrainConfig:
    """ManipTrans-style, its second stage (`../shared/NOTES-peers.md`): `base` (imitation reward only:
    no shadow engine, no goal reward; strict time alignment, as every method here) learning a
    **residual** on the hand-only imitator of its first stage (`TrainConfig.base_policy`, set by the
    runner), with ManipTrans's **gravity curriculum** (the object's weight from 0 to full) and
    **friction curriculum** (3x down to 1x) over 0.4 `T_decay` (60 epochs of 32 steps at the paper's
    150: ManipTrans's 1,920 steps), and its KL-adaptive learning rate (target 0.008)."""
    c = _base(cfg)
    ramp = 0.4 * cfg.curriculum.t_decay
    cur = dataclasses.replace(c.curriculum, t_gravity=ramp, friction_start=3.0, t_friction=ramp)
    return dataclasses.replace(c, curriculum=cur, ppo=dataclasses.replace(c.ppo, kl_target=0.008))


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


def _without(name: str) -> Method:
    e = EXTENSIONS[name]
    return Method(
        f"unibyd-without-{name}",
        f"UniBYD with the paper's {e.theirs} (extension {name} off)",
        lambda c: without(c, name),
    )


METHODS: dict[str, Method] = {
    m.name: m
    for m in [
        Method("retarget", "the expert's actions in physics, no support, no training", None),
        Method("base", "the paper's base: imitation reward only; no shadow engine, goal reward, entropy or bound loss",
               _base),
        Method("se", "base + shadow engine (action blending and decaying object support)", _se),
        Method("gr", "base + goal reward with its annealing and failure phases", _gr),
        Method("gr_lsc", "base + goal reward + entropy decay and bound loss", _gr_lsc),
        Method("se_gr", "base + shadow engine + goal reward (the paper's +SE+GR)", _se_gr),
        Method("unibyd-paper", "the paper's UniBYD: shadow engine + goal reward with annealing + entropy decay + "
               "bound loss, none of our extensions", _unibyd_paper),
        Method("unibyd", "UniBYD as this project trains it: unibyd-paper + every extension of docs/deviations.md",
               lambda c: c),
        Method("dexmachina", "DexMachina-style: sparse goal reward, decaying virtual object controller (support "
               "only, 50 N), product task reward exp(-20 d_pos) exp(-5 d_rot), small auxiliary wrist / fingertip / "
               "contact terms, no dense hand imitation", _dexmachina),
        Method("maniptrans", "ManipTrans-style: a residual policy on a hand-only imitator trained first (a third of "
               "the budget), imitation reward only, gravity (0 -> 1) and friction (3x -> 1x) curricula, no shadow "
               "engine, no goal reward", _maniptrans, imitator=True),
        Method("only_rl", "no imitation: the sparse goal reward alone (no imitation terms, no action blending, no "
               "behaviour cloning)", _only_rl),
        *(_without(n) for n in EXTENSIONS),
        Method("linear_support", "UniBYD with the paper's literal support decay (gains K beta, not exponential; "
               "the same as unibyd-without-support_decay)", lambda c: without(c, "support_decay")),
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
