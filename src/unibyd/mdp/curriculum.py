"""The training schedule: shadow-engine share `beta`, reward weights, tightening scale `S`, entropy
coefficient, and the recent success rate that drives them (paper: "Dynamic Reward Annealing",
"Hybrid Markov-based Shadow Engine", "Success and Failure Criteria", "Entropy Regularization").

Each formula is one function below. `Curriculum` holds the counters and the success window, is
advanced by the trainer once per epoch (`end_epoch`), and is saved with checkpoints (`state_dict`).

**What the schedules count** (`CurriculumConfig.unit`). The paper's epochs are 4,096 envs x 32 steps
= 131,072 samples. A CPU run has far fewer envs, so an "epoch" there is far fewer samples and far
fewer gradient steps:

- `unit = "epoch"` (default): `T_decay`, `T_early`, `T_entropy_decay` count the trainer's own epochs
  (policy updates), and the tightening clock `t` of `S(t)` counts per-env control steps, `t = 32 e`
  (an epoch is one horizon of steps in every env). A schedule then spans the same number of policy
  updates as in the paper, on less data per update: 150 epochs of 64 envs are 307k samples, not 19.7M.
- `unit = "samples"`: the schedules run on `e = samples / samples_per_epoch` (paper epochs, default
  131,072 samples) and `t = samples / ref_envs` (per-env steps of a 4,096-env run): the same data
  per phase as the paper, at the cost of 64x more epochs with 64 envs.

**Tightening scale** `S(t) = (2 e)^(-t / T_tighten) (1 - S_final) + S_final`: the paper's `(e * 2)`
reads as Euler's number times two, as in ManipTrans's code (`../shared/NOTES-peers.md`); with
`T_tighten = 3200` per-env steps, `S` has fallen to 0.82 after 100 epochs of 32 steps.
"""

from __future__ import annotations

import collections
import dataclasses
import math
from typing import Any, Literal

REF_SAMPLES_PER_EPOCH = 4096 * 32
"""Samples in one of the paper's epochs (4,096 envs x horizon 32)."""


@dataclasses.dataclass(frozen=True)
class CurriculumConfig:
    """Schedule constants (the paper's values; the paper gives no `T_entropy_decay` and no `T_tighten`)."""

    t_decay: float = 150.0
    """Epochs over which the shadow engine (action blending and object support) fades out."""
    t_gravity: float = 0.0
    """Epochs over which the object's gravity ramps from 0 to 1 (ManipTrans: its first 1,920 steps,
    60 epochs of 32); 0: full gravity from the start (UniBYD)."""
    friction_start: float = 1.0
    """Factor on the object's friction at epoch 0, down linearly to 1 over `t_friction` epochs
    (ManipTrans: 3); 1: none (UniBYD)."""
    t_friction: float = 0.0
    """Epochs of the friction curriculum (0: none)."""
    t_hold: float = 0.0
    """Epochs at `beta = 1` before the fade starts (the paper: 0; DexMachina holds its virtual
    controller's gains for a waiting period); the fade still ends at `t_decay`."""
    t_early: float = 100.0
    """Earliest epoch at which the goal reward may start (before `t_decay`)."""
    t_entropy_decay: float = 150.0
    """Epochs over which the entropy coefficient decays to 0 (not in the paper: set to `t_decay`)."""
    entropy_start: float = 5e-4
    """Initial entropy coefficient `c_start`."""
    delta_sr: float = 0.8
    """Recent success rate above which the transition may start before `t_decay`."""
    delta_min: float = 0.2
    """Minimal competence: below it the imitation weight does not decay."""
    gamma_scale: float = 2.0
    """Speed of the transition factor `f`."""
    anneal: bool = True
    """Reward annealing: the piecewise `w_imi`, `w_goal` (the paper). False (an ablation): fixed
    `w_imi_max`, `w_goal_max` from epoch 0 (the failure phases still follow the schedule)."""
    failure_phase: Literal["schedule", "imitation", "goal"] = "schedule"
    """Which training failure criteria apply (appendix "Success and Failure Criteria"): `schedule`
    (the paper's, tied to the annealing's phases: the imitation phase's fingertip and unintended-contact
    tests while `in_imitation_phase`, the contact count after it), `imitation` (the imitation phase's
    throughout: the paper's `base`, which has no goal phase) or `goal` (the goal phase's throughout:
    Only-RL and DexMachina-style, which imitate no hand)."""
    w_imi_max: float = 1.0
    """`w_imi` in the imitation phase, where the annealing starts (the paper: 1.0)."""
    w_imi_min: float = 0.2
    """Floor of `w_imi` as the annealing shifts to the goal (the paper: 0.2)."""
    w_goal_max: float = 3.0
    """`w_goal` the annealing shifts to (the paper: 3.0)."""
    w_goal_min: float = 0.2
    """Floor of `w_goal` once the goal phase starts (the paper: 0.2)."""
    window: int = 100
    """`M`: training episodes in the recent success rate."""
    t_tighten: float = 3200.0
    """Tightening period of `S(t)` [per-env control steps] (ManipTrans's value)."""
    s_final: float = 0.7
    """`S(t)`'s final factor on the failure thresholds (ManipTrans's value)."""
    unit: Literal["epoch", "samples"] = "epoch"
    """What the schedules count; see the module docstring."""
    samples_per_epoch: int = REF_SAMPLES_PER_EPOCH
    """With `unit = "samples"`: samples per schedule epoch."""
    ref_envs: int = 4096
    """With `unit = "samples"`: envs of the reference run (per-env steps = samples / ref_envs)."""
    horizon: int = 32
    """With `unit = "epoch"`: per-env control steps per epoch (the PPO horizon)."""


def shadow_beta(e: float, t_decay: float, t_hold: float = 0.0) -> float:
    """`beta = max(0, 1 - e / T_decay)`: the expert's share of the executed action and of the support
    gains; with a hold, 1 until `t_hold`, then linearly to 0 at `t_decay`."""
    if t_decay <= 0:
        return 0.0
    if t_hold <= 0:
        return max(0.0, 1.0 - e / t_decay)
    return min(1.0, max(0.0, 1.0 - (e - t_hold) / max(t_decay - t_hold, 1e-9)))


def transition_factor(sr: float, delta_min: float, gamma_scale: float) -> float:
    """`f = max(0, min(1, (SR - delta_min) gamma_scale))`."""
    return max(0.0, min(1.0, (sr - delta_min) * gamma_scale))


def in_imitation_phase(e: float, sr: float, cfg: CurriculumConfig) -> bool:
    """The paper's first case: `e <= T_decay and (e <= T_early or SR <= delta_SR)`."""
    return e <= cfg.t_decay and (e <= cfg.t_early or sr <= cfg.delta_sr)


def reward_weights(e: float, sr: float, cfg: CurriculumConfig) -> tuple[float, float]:
    """`(w_imi, w_goal)` of the paper's piecewise formulas at epoch `e` and recent success rate `sr`
    (`cfg.anneal` False: the fixed maxima)."""
    if not cfg.anneal:
        return cfg.w_imi_max, cfg.w_goal_max
    if in_imitation_phase(e, sr, cfg):
        return cfg.w_imi_max, 0.0
    f = transition_factor(sr, cfg.delta_min, cfg.gamma_scale)
    return max(cfg.w_imi_min, cfg.w_imi_max * (1.0 - f)), max(cfg.w_goal_min, cfg.w_goal_max * f)


def tighten_scale(t: float, t_tighten: float, s_final: float) -> float:
    """`S(t) = (2 e)^(-t / T_tighten) (1 - S_final) + S_final` (`e` Euler's number, `t` per-env steps)."""
    return (2.0 * math.e) ** (-t / t_tighten) * (1.0 - s_final) + s_final


def entropy_coef(e: float, c_start: float, t_entropy_decay: float) -> float:
    """`c_entropy = max(0, c_start (1 - e / T_entropy_decay))`."""
    return max(0.0, c_start * (1.0 - e / t_entropy_decay)) if t_entropy_decay > 0 else 0.0


@dataclasses.dataclass(frozen=True)
class Schedule:
    """What the environment and the loss use during one epoch."""

    beta: float
    """Expert share of the executed action and of the object support gains, in [0, 1]."""
    w_imi: float
    w_goal: float
    scale: float
    """`S(t)`, the tightening factor of the training failure thresholds."""
    strict: bool
    """Imitation-phase failure criteria (fingertips, unintended contacts) instead of the contact count."""
    entropy: float
    training: bool = True
    """False: the evaluation protocol (policy alone, frame-0 starts, the fixed PE/OE test)."""
    gravity: float = 1.0
    """Share of the object's weight that acts on it (ManipTrans's gravity curriculum; 1: all)."""
    friction: float = 1.0
    """Factor on the object's friction (ManipTrans's friction curriculum; 1: as built)."""

    @classmethod
    def evaluation(cls) -> Schedule:
        """The policy alone: no blending, no support, the fixed success test."""
        return cls(beta=0.0, w_imi=1.0, w_goal=0.0, scale=1.0, strict=False, entropy=0.0, training=False)


class Curriculum:
    """Counters (epochs, samples), the success window, and the schedule they imply."""

    def __init__(self, cfg: CurriculumConfig = CurriculumConfig()) -> None:
        self.cfg = cfg
        self.epochs = 0
        self.samples = 0
        self.outcomes: collections.deque[bool] = collections.deque(maxlen=cfg.window)

    @property
    def progress(self) -> float:
        """`e`, the schedules' epoch (the trainer's epochs or paper-epochs of samples)."""
        if self.cfg.unit == "samples":
            return self.samples / self.cfg.samples_per_epoch
        return float(self.epochs)

    @property
    def env_steps(self) -> float:
        """`t` of `S(t)`: per-env control steps since the start of training."""
        if self.cfg.unit == "samples":
            return self.samples / self.cfg.ref_envs
        return float(self.epochs * self.cfg.horizon)

    @property
    def success_rate(self) -> float:
        """`SR` over the last `M` training episodes (0 before any episode ended)."""
        return sum(self.outcomes) / len(self.outcomes) if self.outcomes else 0.0

    def record(self, successes: Any) -> None:
        """Add the outcomes (iterable of bool) of episodes that just ended, oldest first."""
        self.outcomes.extend(bool(s) for s in successes)

    def end_epoch(self, samples: int) -> None:
        """Advance by one epoch of `samples` env steps (all envs together)."""
        self.epochs += 1
        self.samples += int(samples)

    def schedule(self) -> Schedule:
        e, sr, c = self.progress, self.success_rate, self.cfg
        w_imi, w_goal = reward_weights(e, sr, c)
        return Schedule(
            beta=shadow_beta(e, c.t_decay, c.t_hold),
            w_imi=w_imi,
            w_goal=w_goal,
            scale=tighten_scale(self.env_steps, c.t_tighten, c.s_final),
            strict=in_imitation_phase(e, sr, c) if c.failure_phase == "schedule" else c.failure_phase == "imitation",
            entropy=entropy_coef(e, c.entropy_start, c.t_entropy_decay),
            gravity=min(1.0, e / c.t_gravity) if c.t_gravity > 0 else 1.0,
            friction=c.friction_start + (1.0 - c.friction_start) * min(1.0, e / c.t_friction)
            if c.t_friction > 0
            else 1.0,
        )

    def state_dict(self) -> dict[str, Any]:
        return {"epochs": self.epochs, "samples": self.samples, "outcomes": list(self.outcomes)}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.epochs = int(state["epochs"])
        self.samples = int(state["samples"])
        self.outcomes = collections.deque((bool(x) for x in state["outcomes"]), maxlen=self.cfg.window)
