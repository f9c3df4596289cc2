"""Side-by-side videos of a retargeting: the human demonstration (left) and the robot hand(s)
following the expert trajectory in the task scene (right), from the same camera."""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np
import numpy.typing as npt

from unibyd.errors import RenderError
from unibyd.hands.spec import HandModel
from unibyd.human.demo import HumanDemo
from unibyd.human.objects import ObjectShape
from unibyd.retarget.expert import ExpertTrajectory
from unibyd.sim.scene import build_scene
from unibyd.sim.table import Table, table_of
from unibyd.viz.demo_video import path_camera, render_demo_frames, sampled_frames, write_media
from unibyd.viz.renderer import offscreen_renderer


def render_expert_frames(
    expert: ExpertTrajectory,
    hands: dict[str, HandModel],
    shape: ObjectShape | None,
    table: Table | None,
    frames: npt.ArrayLike,
    size: tuple[int, int] = (480, 360),
    azimuth: float = 120.0,
    elevation: float = -25.0,
) -> list[npt.NDArray[np.uint8]]:
    """RGB images (H, W, 3) of the robot hand(s) of `expert` at the given steps, camera framed on
    the object's path as `render_demo_frames` frames it."""
    idx = np.asarray(frames, dtype=np.int64)
    scene = build_scene(hands, shape, table, expert.obj_pos[0])
    model = scene.model
    model.vis.global_.offwidth, model.vis.global_.offheight = max(size[0], 640), max(size[1], 480)
    data = mujoco.MjData(model)
    cam = path_camera(expert.obj_pos[idx], azimuth, elevation)
    renderer = offscreen_renderer(model, size)
    images = []
    with renderer:
        for t in idx:
            angle = None if expert.obj_angle is None else expert.obj_angle[t]
            scene.set_pose(
                data, {h.side: h.qpos[t] for h in expert.hands}, expert.obj_pos[t], expert.obj_quat[t], angle
            )
            mujoco.mj_kinematics(model, data)
            renderer.update_scene(data, cam)
            images.append(renderer.render().copy())
    return images


def save_expert_media(
    expert: ExpertTrajectory,
    demo: HumanDemo,
    hands: dict[str, HandModel],
    shape: ObjectShape | None,
    path: Path | str,
    fps: float = 20.0,
    size: tuple[int, int] = (400, 300),
    max_frames: int = 300,
) -> Path:
    """Human keypoints (left) and robot (right) side by side as a GIF / MP4 (or a PNG strip of six
    moments), sampled at `fps`. `demo` is the prepared demo the expert was computed from (same steps)."""
    if demo.num_frames != expert.num_steps:
        raise RenderError(
            f"the demo has {demo.num_frames} frames but the expert {expert.num_steps} steps; pass the prepared demo"
        )
    path = Path(path)
    rate = fps
    if path.suffix.lower() == ".png":
        idx = np.linspace(0, expert.num_steps - 1, 6).round().astype(np.int64)
    else:
        idx, rate = sampled_frames(expert.num_steps, expert.fps, fps, max_frames)
    human = render_demo_frames(demo, shape, idx, size, None) if shape is not None else []
    robot = render_expert_frames(expert, hands, shape, table_of(demo, shape), idx, size)
    pairs = [np.concatenate([a, b], axis=1) for a, b in zip(human, robot, strict=True)] if human else robot
    if path.suffix.lower() == ".png":
        import imageio.v3 as iio

        from unibyd.fileio import atomic_write

        strip = np.concatenate([np.concatenate(pairs[:3], axis=1), np.concatenate(pairs[3:], axis=1)], axis=0)
        return atomic_write(path, iio.imwrite("<bytes>", strip, extension=".png"))
    return write_media(pairs, path, rate)
