"""The offscreen renderer every picture and video of the project is drawn with."""

from __future__ import annotations

import mujoco

from unibyd.errors import RenderError


def shadow_map_size(size: tuple[int, int]) -> int:
    """Side [px] of the shadow map for images of `size` (width, height): the power of two at or
    above the longer side, at least 512 and at most MuJoCo's default 4096.

    MuJoCo's default 4096 x 4096 map is drawn every frame; on a CPU renderer (Mesa llvmpipe, the
    headless case) it is most of the frame's cost (`benchmarks/render_speed.py` prints the ratio
    per scene and how much the images differ: not a pixel at the demo's sizes)."""
    longest = max(size)
    side = 512
    while side < longest and side < 4096:
        side *= 2
    return side


def offscreen_renderer(model: mujoco.MjModel, size: tuple[int, int]) -> mujoco.Renderer:
    """A `mujoco.Renderer` of `size` (width, height) with a shadow map fit for it
    (`shadow_map_size`, set in `model.vis`, which no simulation reads), or a `RenderError` saying
    how to get one."""
    model.vis.quality.shadowsize = min(int(model.vis.quality.shadowsize), shadow_map_size(size))
    try:
        return mujoco.Renderer(model, size[1], size[0])
    except mujoco.FatalError as e:
        raise RenderError(
            f"offscreen rendering failed ({e}); set MUJOCO_GL=egl (or osmesa) before importing mujoco"
        ) from None
