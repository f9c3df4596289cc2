"""Pictures of a simulated rollout of a task: its scene at chosen control steps, from one fixed
camera close to the expert object's path (AS frames, the epoch figure of the benchmark)."""

from __future__ import annotations

import mujoco
import numpy as np
import numpy.typing as npt

from unibyd.mdp.task import Task
from unibyd.viz.demo_video import path_camera
from unibyd.viz.renderer import offscreen_renderer


def task_camera(task: Task) -> mujoco.MjvCamera:
    """The fixed camera: 120 deg azimuth, 25 deg down, closer than a replay video's."""
    path = task.expert.obj_pos
    extent = float(np.linalg.norm(path.max(axis=0) - path.min(axis=0)))
    return path_camera(path, 120.0, -25.0, distance=0.35 + 1.2 * extent)


def render_rollout_frames(
    task: Task, qpos: np.ndarray, steps: npt.ArrayLike, size: tuple[int, int] = (512, 384)
) -> list[npt.NDArray[np.uint8]]:
    """RGB images (H, W, 3) of the scene at rows `steps` of a rollout's qpos (K, nq)."""
    model = task.scene.model
    model.vis.global_.offwidth, model.vis.global_.offheight = max(size[0], 640), max(size[1], 480)
    data = mujoco.MjData(model)
    cam = task_camera(task)
    out = []
    with offscreen_renderer(model, size) as renderer:
        for t in np.asarray(steps, dtype=np.int64):
            data.qpos[:] = qpos[int(t)]
            mujoco.mj_kinematics(model, data)
            renderer.update_scene(data, cam)
            out.append(renderer.render().copy())
    return out
