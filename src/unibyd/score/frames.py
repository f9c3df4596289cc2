"""Four sequential frames of a rollout (the AS input): the policy's nominal evaluation trial (unperturbed) in physics,
rendered offscreen from one fixed camera close to the expert object's path, at the start, one third,
two thirds and the end of the episode."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import numpy.typing as npt

from unibyd.mdp.task import Task
from unibyd.viz.render import save_png
from unibyd.viz.rollout_frames import render_rollout_frames

N_FRAMES = 4


def moments(steps: int, n: int = N_FRAMES) -> np.ndarray:
    """`n` evenly spaced step indices (n,) over an episode of `steps` control steps (first and last included)."""
    if steps < 1:
        raise ValueError("an empty rollout has no frames to score")
    return np.linspace(0, steps - 1, n).round().astype(int)


def render_frames(
    task: Task, qpos: np.ndarray, size: tuple[int, int] = (512, 384), n: int = N_FRAMES
) -> list[npt.NDArray[np.uint8]]:
    """RGB images (H, W, 3) of the scene at `n` moments of a rollout `qpos` (K, nq)."""
    return render_rollout_frames(task, qpos, moments(len(qpos), n), size)


def save_frames(frames: list[npt.NDArray[np.uint8]], folder: Path) -> list[Path]:
    """Write `frame_1.png` ... into `folder` (atomically); returns the paths."""
    from PIL import Image

    return [save_png(Image.fromarray(f), folder / f"frame_{k + 1}.png") for k, f in enumerate(frames)]
