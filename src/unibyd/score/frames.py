"""Four sequential frames of a rollout (the AS input): the policy's evaluation trial 0 in physics,
rendered offscreen from one fixed camera close to the expert object's path, at the start, one third,
two thirds and the end of the episode."""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np
import numpy.typing as npt

from unibyd.mdp.task import Task
from unibyd.viz.demo_video import offscreen_renderer, path_camera
from unibyd.viz.render import save_png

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
    model = task.scene.model
    model.vis.global_.offwidth, model.vis.global_.offheight = max(size[0], 640), max(size[1], 480)
    data = mujoco.MjData(model)
    path = task.expert.obj_pos
    extent = float(np.linalg.norm(path.max(axis=0) - path.min(axis=0)))
    cam = path_camera(path, 120.0, -25.0, distance=0.35 + 1.2 * extent)  # closer than a replay video's
    out = []
    with offscreen_renderer(model, size) as renderer:
        for t in moments(len(qpos), n):
            data.qpos[:] = qpos[t]
            mujoco.mj_kinematics(model, data)
            renderer.update_scene(data, cam)
            out.append(renderer.render().copy())
    return out


def save_frames(frames: list[npt.NDArray[np.uint8]], folder: Path) -> list[Path]:
    """Write `frame_1.png` ... into `folder` (atomically); returns the paths."""
    from PIL import Image

    return [save_png(Image.fromarray(f), folder / f"frame_{k + 1}.png") for k, f in enumerate(frames)]
