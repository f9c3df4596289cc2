"""Offscreen frame cost with MuJoCo's default 4096 shadow map against `viz.renderer.shadow_map_size`.

Renders frames of the synthetic pour (the demo's picture and GIF scene) and a built-in hand's
picture, at each size, with each shadow map, and prints ms per frame, the ratio and how much the
images differ (mean and 99th percentile absolute pixel difference, 0-255).

usage: MUJOCO_GL=egl python benchmarks/render_speed.py [--frames 10]
"""

from __future__ import annotations

import argparse
import time

import mujoco
import numpy as np


def frame_ms(model: mujoco.MjModel, data: mujoco.MjData, cam: mujoco.MjvCamera, size: tuple[int, int],
             shadow: int, frames: int) -> tuple[float, np.ndarray]:  # fmt: skip
    """Mean ms per frame (one warm-up frame first) and the last image."""
    model.vis.quality.shadowsize = shadow  # read when the renderer's context is made
    with mujoco.Renderer(model, size[1], size[0]) as renderer:
        renderer.update_scene(data, cam)
        img = renderer.render()
        t = time.perf_counter()
        for _ in range(frames):
            renderer.update_scene(data, cam)
            img = renderer.render()
        return 1e3 * (time.perf_counter() - t) / frames, img.copy()


def main() -> None:
    from unibyd.hands.load import load_hand
    from unibyd.human.synth import synthesize
    from unibyd.viz import demo_video, render
    from unibyd.viz.renderer import shadow_map_size

    ap = argparse.ArgumentParser()
    ap.add_argument("--frames", type=int, default=10)
    args = ap.parse_args()
    demo = synthesize("pour", seed=0)
    hand = load_hand("five_finger_dexterous")
    scenes = {}
    for size in ((320, 240), (480, 360)):
        model = demo_video._scene(demo, demo.shape(), size)
        data = mujoco.MjData(model)
        mujoco.mj_forward(model, data)
        scenes[f"pour {size[0]}x{size[1]}"] = (model, data, demo_video.path_camera(demo.obj_pos, 120, -25), size)
    model = render._marked_model(hand)
    data = mujoco.MjData(model)
    data.qpos[:] = hand.home_qpos()
    mujoco.mj_forward(model, data)
    cam = mujoco.MjvCamera()
    cam.lookat[:], cam.distance, cam.azimuth, cam.elevation = data.xpos[1], 0.5, 150, -30
    scenes["hand picture 360x360"] = (model, data, cam, (360, 360))
    print(f"{'scene':22s} {'4096 map [ms]':>13s} {'fitted [ms]':>11s} {'map':>5s} {'x faster':>8s} "
          f"{'|diff| mean':>11s} {'p99':>5s}")  # fmt: skip
    for name, (model, data, cam, size) in scenes.items():
        fitted = shadow_map_size(size)
        slow, a = frame_ms(model, data, cam, size, 4096, args.frames)
        fast, b = frame_ms(model, data, cam, size, fitted, args.frames)
        diff = np.abs(a.astype(np.int16) - b.astype(np.int16))
        print(f"{name:22s} {slow:13.1f} {fast:11.1f} {fitted:5d} {slow / fast:8.1f} {diff.mean():11.2f} "
              f"{np.percentile(diff, 99):5.0f}")  # fmt: skip


if __name__ == "__main__":
    main()
