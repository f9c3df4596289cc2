"""Every departure of the default trainer from the paper, each one named switch (`EXTENSIONS`).

An `Extension` lists the `TrainConfig` fields it touches and the paper's value of each (where the
paper is silent, its ancestor's: ManipTrans's code, `../shared/NOTES-peers.md`). `paper_form(cfg)`
sets them all to the paper's values: that is the `unibyd-paper` preset and the base of every method
named after the paper (`bench.methods`). `TrainConfig()` (the `unibyd` preset) is `unibyd-paper`
with every extension on; `without(cfg, name)` switches one back to the paper's. `active(cfg)` says
which are on. Why each exists and what it measurably does is in `docs/deviations.md`, one row each;
`why` here is its one-line summary.

Settings that are neither the paper's mechanism nor an extension (the scale of a CPU run: 64 envs,
schedules counted in trainer epochs; the expert's grip preload, which every method and the Retarget
baseline share) are listed in `docs/deviations.md` too, with the option that changes them.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Iterable
from typing import TYPE_CHECKING, Any

from unibyd.mdp.rewards import Term

if TYPE_CHECKING:
    from unibyd.rl.runner import TrainConfig


@dataclasses.dataclass(frozen=True)
class Extension:
    """One named departure from the paper: `paper` maps each dotted `TrainConfig` field path to the
    paper's value; the default config holds ours."""

    name: str
    ours: str
    """What the default does."""
    theirs: str
    """What the paper (or, where it is silent, ManipTrans's code) does."""
    why: str
    paper: dict[str, Any]


def get_path(cfg: Any, path: str) -> Any:
    """The value of a dotted field path (`env.shadow.gains.kp_cfg`) of nested dataclasses."""
    for part in path.split("."):
        cfg = getattr(cfg, part)
    return cfg


def set_path(cfg: Any, path: str, value: Any) -> Any:
    """A copy of the nested frozen dataclass `cfg` with the dotted field `path` set to `value`."""
    head, _, rest = path.partition(".")
    if not rest:
        return dataclasses.replace(cfg, **{head: value})
    return dataclasses.replace(cfg, **{head: set_path(getattr(cfg, head), rest, value)})


def set_paths(cfg: Any, values: dict[str, Any]) -> Any:
    for path, value in values.items():
        cfg = set_path(cfg, path, value)
    return cfg


EXTENSIONS: dict[str, Extension] = {
    e.name: e
    for e in [
        Extension("bc", "behaviour cloning c_bc beta NLL(a^E) while the shadow engine acts",
                  "no behaviour-cloning loss", "lets the policy take over as beta fades", {"ppo.c_bc": 0.0}),
        Extension("action_reward", "reward beta exp(-5 mean|a^pi - a^E|) while the shadow engine acts",
                  "no action-imitation term", "the state terms hardly depend on the policy's action at beta ~ 1",
                  {"env.reward.action": Term(0.0, 5.0)}),
        Extension("policy_action", "PPO stores the policy's own sampled action",
                  "stores the executed (blended) action (the paper's algorithm)",
                  "the executed action carries no policy signal at beta = 1", {"env.shadow.stored_action": "executed"}),
        Extension("lookahead", "the observation holds the expert's targets 1, 2 and 3 frames ahead",
                  "1 frame ahead (ManipTrans's default)", "smoother tracking of fast segments",
                  {"env.obs.future": (1,)}),
        Extension("support_gains", "support gains Kp_cfg 1000, Kd_cfg 10",
                  "Kp_cfg 10, Kd_cfg 3", "the paper's gains leave the object 1.2 cm off the demo under the fingers",
                  {"env.shadow.gains.kp_cfg": 10.0, "env.shadow.gains.kd_cfg": 3.0}),
        Extension("gravity_compensation", "the support also cancels beta m g", "the PD alone",
                  "the paper's PD does not carry the object's weight",
                  {"env.shadow.gains.gravity_compensation": False}),
        Extension("support_decay", "support gains K floor^(1 - beta) (exponential in gain, floor 1e-3)",
                  "gains K beta (linear)", "at 1000 N/m the linear decay holds the object until beta ~ 0",
                  {"env.shadow.support_decay": "linear"}),
        Extension("kl_lr", "learning rate adapted to a KL target of 0.016 (rl_games's schedule)",
                  "fixed 5e-4 (the paper's table)", "at a fixed rate the policy fell apart at beta = 0",
                  {"ppo.kl_target": None}),
        Extension("explore_physical", "initial sigma per action from noise in physical units (0.05 / 0.03 / 0.1)",
                  "log-std -1 on every dimension (ManipTrans)", "sigma 0.37 is 7-10x the expert's median action",
                  {"network.init_log_std": -1.0}),
        Extension("clipped_log_prob", "log-probability of the action as executed (clipped to [-1, 1])",
                  "the plain Gaussian density", "samples beyond the bounds move the ratio without moving the hand",
                  {"network.clipped_log_prob": False}),
        Extension("joint_pos_reward", "0.5 exp(-5 mean|q - q^E|), the joint positions the main text names",
                  "no weight in the appendix (no term)", "the appendix gives joint positions no weight",
                  {"env.reward.joint_pos": Term(0.0, 5.0)}),
        Extension("power_fingers_only", "the power penalty over the finger joints", "over every joint, wrist included",
                  "the wrist's six actuators carry the hand and swamp every other term",
                  {"env.reward.power_wrist": True}),
        Extension("force_norms", "contact-force term on the sum of the fingertip force magnitudes",
                  "on the magnitude of their resultant", "the resultant of an opposing pinch is ~0",
                  {"env.reward.force_resultant": True}),
        Extension("tip_check_near", "fingertip test only where the expert's fingertip is within 10 cm of the object",
                  "at every frame", "a PD wrist lagging a fast release failed every episode 3 frames early",
                  {"env.termination.tip_check_near": math.inf}),
        Extension("expert_contact", "the expert 'has contact' within 3 cm (fingertip), 1 cm (its link), +-0.1 s",
                  "the demonstration's contact labels", "a link that brushes the object before the human touches",
                  {"env.termination.expert_touch": 0.0, "env.termination.expert_link": 0.0,
                   "env.termination.expert_touch_window": 0.0}),
        Extension("contact_regions", "N_contact counts hand regions (a finger, the palm) once each, fingers "
                  "within 5 mm included", "counts contact points", "one fingertip pressed flat has up to 4 points",
                  {"env.termination.contact_count": "points", "env.termination.contact_near": 0.0}),
        Extension("early_stop_plateau", "early stop when |slope| <= 1e-4 in every window (a plateau)",
                  "slope <= 1e-4 (a falling reward also stops)", "a collapsing run should not stop as converged",
                  {"early_stop.two_sided": False}),
    ]
}  # fmt: skip
"""The extensions, by name (the order of `docs/deviations.md`)."""


def _check(names: Iterable[str]) -> list[str]:
    names = list(names)
    unknown = [n for n in names if n not in EXTENSIONS]
    if unknown:
        raise ValueError(f"unknown extensions {unknown}; known: {', '.join(EXTENSIONS)}")
    return names


def without(cfg: TrainConfig, *names: str) -> TrainConfig:
    """`cfg` with the named extensions set back to the paper's values."""
    for n in _check(names):
        cfg = set_paths(cfg, EXTENSIONS[n].paper)
    return cfg


def paper_form(cfg: TrainConfig, keep: Iterable[str] = ()) -> TrainConfig:
    """`cfg` with every extension but those in `keep` set to the paper's values."""
    kept = set(_check(keep))
    return without(cfg, *(n for n in EXTENSIONS if n not in kept))


def active(cfg: TrainConfig) -> dict[str, bool]:
    """Extension name -> on (some field it touches differs from the paper's value)."""
    return {n: any(get_path(cfg, p) != v for p, v in e.paper.items()) for n, e in EXTENSIONS.items()}
