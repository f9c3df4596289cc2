"""Videos of a physics replay: the expert's kinematic trajectory (left) beside the simulated hand and
object (right), from the same fixed camera."""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np

from unibyd.hands.spec import HandModel
from unibyd.human.objects import ObjectShape
from unibyd.retarget.expert import ExpertTrajectory
from unibyd.sim.scene import Scene
from unibyd.sim.table import Table
from unibyd.viz.demo_video import path_camera, sampled_frames, write_media
from unibyd.viz.expert_video import render_expert_frames
from unibyd.viz.renderer import offscreen_renderer


def save_replay_media(
    scene: Scene,
    qpos: np.ndarray,
    expert: ExpertTrajectory,
    hands: dict[str, HandModel],
    shape: ObjectShape | None,
    table: Table | None,
    path: Path | str,
    fps: float = 20.0,
    size: tuple[int, int] = (400, 300),
    max_frames: int = 300,
) -> Path:
    """Write a simulated episode as a GIF / MP4 sampled at about `fps` (whole, in at most `max_frames`;
    real time): expert (left), physics (right).
    `qpos` (K, nq): the scene's qpos after each of K control steps from frame 0 (step k shows expert
    frame k + 1), e.g. `ReplayResult.qpos` or `rl.evaluate.rollout_qpos`."""
    idx, rate = sampled_frames(len(qpos), expert.fps, fps, max_frames)
    left = render_expert_frames(expert, hands, shape, table, idx + 1, size)
    model = scene.model
    model.vis.global_.offwidth, model.vis.global_.offheight = max(size[0], 640), max(size[1], 480)
    data = mujoco.MjData(model)
    cam = path_camera(expert.obj_pos[idx + 1], 120.0, -25.0)
    right = []
    with offscreen_renderer(model, size) as renderer:
        for t in idx:
            data.qpos[:] = qpos[t]
            mujoco.mj_kinematics(model, data)
            renderer.update_scene(data, cam)
            right.append(renderer.render().copy())
    return write_media([np.concatenate([a, b], axis=1) for a, b in zip(left, right, strict=True)], path, rate)
