"""The paper's early stopping (appendix "Early Stopping Strategy"): after `delta_early = 150` epochs,
stop when the least-squares slope of the mean reward per epoch is `<= 1e-4` over each of the last
8, 32 and 64 epochs."""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence

import numpy as np


@dataclasses.dataclass(frozen=True)
class EarlyStopConfig:
    enabled: bool = True
    min_epochs: int = 150
    """`delta_early`: no stop before this many epochs."""
    windows: tuple[int, ...] = (8, 32, 64)
    threshold: float = 1e-4
    """`delta_slope` [reward per epoch]."""


def slope(values: Sequence[float]) -> float:
    """Least-squares slope of `values` against their index (`linregress(e, R)[0]`)."""
    y = np.asarray(values, dtype=np.float64)
    x = np.arange(len(y), dtype=np.float64)
    x -= x.mean()
    return float((x * (y - y.mean())).sum() / (x * x).sum()) if len(y) > 1 else 0.0


def should_stop(mean_rewards: Sequence[float], epoch: int, cfg: EarlyStopConfig = EarlyStopConfig()) -> bool:
    """`epoch >= delta_early` and every window's slope `<= threshold` (a window needs that many epochs)."""
    if not cfg.enabled or epoch < cfg.min_epochs or len(mean_rewards) < max(cfg.windows):
        return False
    return all(slope(mean_rewards[-w:]) <= cfg.threshold for w in cfg.windows)
