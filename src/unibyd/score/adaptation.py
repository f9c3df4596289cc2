"""AS as the paper defines it: the mean of the model's scores (10 asks) together with the human
volunteers' scores (0-10 each); missing (None) when there are no scores at all — never a stand-in."""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

AS_FILE = "as.json"


def adaptation_score(model: Sequence[float], human: Sequence[float]) -> float | None:
    """The mean of all model and human scores pooled; None when both are empty."""
    pooled = [*model, *human]
    return float(np.mean(pooled)) if pooled else None


def _mean(xs: Sequence[float]) -> float | None:
    return float(np.mean(xs)) if xs else None


def task_entry(task: str, item: str | None, frames: list[str], model_name: str | None,
               model: list[float], replies: list[str], human: list[float]) -> dict[str, Any]:  # fmt: skip
    """One task's AS record (as written to `as.json`)."""
    return {
        "task": task, "item": item, "frames": frames,
        "model": {"name": model_name, "scores": model, "replies": replies, "mean": _mean(model)},
        "human": {"scores": human, "raters": len(human), "mean": _mean(human)},
        "AS": adaptation_score(model, human),
    }  # fmt: skip


def read_as(run_dir: Path) -> float | None:
    """A run's AS (the mean over its tasks that have one) from `RUN/as.json`; None without one."""
    path = run_dir / AS_FILE
    if not path.exists():
        return None
    try:
        tasks = json.loads(path.read_text())["tasks"]
    except (ValueError, KeyError):
        return None
    values = [t["AS"] for t in tasks if t.get("AS") is not None]
    return float(np.mean(values)) if values else None
