"""The shadow engine's settings (paper, "Hybrid Markov-based Shadow Engine"): the executed action
`Δa_exec = (1 - beta) Δa^π + beta Δa^E` (`actions.blend`) and the object support with gains
`K^start beta` (`sim.support`), both with `beta = max(0, 1 - e / T_decay)` (`curriculum.shadow_beta`),
so both vanish together at `e >= T_decay`.

**Which action PPO stores** (`stored_action`). The paper's algorithm stores the executed action
(`"executed"`); its text says the reward at `beta = 1` is computed from the policy's
predicted action while the simulator follows the expert. The two do not agree, and the choice
matters for the gradient: PPO's surrogate moves the policy's mean along `A (a_stored - mu) / sigma^2`.

- `"executed"`: `a_stored - mu = (1 - beta) sigma eps + beta (a^E - mu)`. The second part does not
  depend on the sampled noise `eps`, so against advantages that average zero it carries no signal;
  the signal about the policy's own action is the first part, scaled by `(1 - beta)`: none at
  `beta = 1` (epoch 0), growing linearly as the shadow engine fades (measured in
  `tests/mdp/test_shadow.py`).
- `"policy"`: the policy's own sample, `a_stored - mu = sigma eps`, with the reward's action-imitation
  term (`rewards.action_reward`) depending on it: full signal at every `beta` (a contextual bandit at
  `beta = 1`, the paper's "discrete pointwise learning"), but the stored action is not the one that
  moved the simulator, so the state-based terms credit it for the expert's share of the motion.

The default is `"policy"`. Measured (synthetic gripper lift, 64 envs, per-dimension sigma 0.03-0.1,
fixed lr 5e-4): with `"executed"` the expert's actions lie several sigma into the policy's tail, the
ratios swing, 90 % of them are clipped and the KL per epoch reaches 100-1,300 before the shadow
engine has faded (training SR 0.08 at beta 0.77); with `"policy"` the same run keeps SR 1.0 down to
beta 0.35 (KL 0.05-0.4). At sigma 0.37 the gap is the same in kind (SR 0.02 against 0.36-0.60 at
beta 0.5).
"""

from __future__ import annotations

import dataclasses
from typing import Literal

from unibyd.sim.support import SupportConfig


@dataclasses.dataclass(frozen=True)
class ShadowConfig:
    """The shadow engine of a training run."""

    enabled: bool = True
    """Blend the expert's action and support the object while beta > 0 (off: the paper's `base`)."""
    support: bool = True
    """The object support part (off: action blending only)."""
    blend: bool = True
    """The action-blending part (off: object support only, DexMachina's virtual object controller;
    no action-imitation reward and no behaviour cloning then either)."""
    stored_action: Literal["executed", "policy"] = "policy"
    """The action PPO stores and updates on (see the module docstring)."""
    gains: SupportConfig = SupportConfig()
    """Object support gains (mass-normalised PD, `sim.support`)."""
    support_decay: Literal["linear", "exponential"] = "exponential"
    """How the support's share follows `beta` (`support_share`): `exponential` (default: gains
    `K floor^(1 - beta)`, evenly spread in log-gain, as DexMachina decays its virtual controller) or
    `linear` (the paper's literal `K beta`; the bench method `linear_support`). Why not the paper's:
    see `support_share` and docs/train.md ("The support's decay")."""
    support_floor: float = 1e-3
    """With `exponential`: the share as `beta -> 0+` (0 at `beta = 0`)."""


def support_share(beta: float, cfg: ShadowConfig) -> float:
    """The support's share of its full gains (and of the gravity compensation) at `beta`.

    Why not always `beta`: the support's gains are strong (1,000 N/m at the 38 g reference mass:
    26,400 /s^2, `sim.support`), so under the linear schedule a 1 cm deviation still meets 1.9 g of
    restoring acceleration at `beta = 0.07`: the object stays held until the last few epochs and the
    hand-over is a cliff at `beta -> 0` (measured, GRAB cubesmall_lift / Panda: training SR 0.63 at
    beta 0.07, 0.0 at beta 0). With `exponential` and floor 1e-3, 1 cm meets 0.85 g at beta 0.5 and
    0.15 g at beta 0.25: the object falls where the policy's grasp does not hold it while the action
    blend still keeps the hand on the expert's path — the paper's "late hybrid stage", in which "the
    expert action ... can no longer fully mask the accumulated errors"."""
    if beta <= 0.0:
        return 0.0
    if cfg.support_decay == "linear":
        return beta
    return cfg.support_floor ** (1.0 - beta)
