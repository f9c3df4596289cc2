"""The paper's early stopping (appendix "Early Stopping Strategy"): after `delta_early = 150` epochs,
stop when the least-squares slope of the mean reward per epoch is `<= 1e-4` over each of the last
8, 32 and 64 epochs.

**A falling reward is not a plateau** (`EarlyStopConfig.two_sided`, default): the slopes' magnitude
must be below the threshold. Read literally ("slope less than 1e-4"), any falling reward stops the
run, and the reward falls by design while the shadow engine fades and the imitation weight anneals:
measured (GRAB cubesmall_lift, Panda, defaults), the literal rule stopped UniBYD at epoch 150 —
the first epoch it may — while its training SR was climbing back (0.42 -> 0.63 over epochs 120-140),
and `base` at 188. The paper's intent is "a convergence plateau"."""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence

import numpy as np


@dataclasses.dataclass(frozen=True)
class EarlyStopConfig:
    """The paper's early stop: the mean reward's slopes over the last `windows` epochs all flat."""

    enabled: bool = True
    """Stop training early on a plateau (off: train the whole budget)."""
    min_epochs: int = 150
    """`delta_early`: no stop before this many epochs."""
    windows: tuple[int, ...] = (8, 32, 64)
    """Epochs over which each slope is fitted (the paper's `{8, 32, 64}`)."""
    threshold: float = 1e-4
    """`delta_slope` [reward per epoch]."""
    two_sided: bool = True
    """Require `|slope| <= threshold` (a plateau); False: the literal `slope <= threshold`."""


def slope(values: Sequence[float]) -> float:
    """Least-squares slope of `values` against their index (`linregress(e, R)[0]`)."""
    y = np.asarray(values, dtype=np.float64)
    x = np.arange(len(y), dtype=np.float64)
    x -= x.mean()
    return float((x * (y - y.mean())).sum() / (x * x).sum()) if len(y) > 1 else 0.0


def should_stop(mean_rewards: Sequence[float], epoch: int, cfg: EarlyStopConfig = EarlyStopConfig()) -> bool:
    """`epoch >= delta_early` and every window's slope `<= threshold` (in magnitude when `two_sided`;
    a window needs that many epochs)."""
    if not cfg.enabled or epoch < cfg.min_epochs or len(mean_rewards) < max(cfg.windows):
        return False
    slopes = [slope(mean_rewards[-w:]) for w in cfg.windows]
    return all((abs(k) if cfg.two_sided else k) <= cfg.threshold for k in slopes)
