"""The four standard views (front, back, left, right) of a task scene, offscreen, around a point."""

from __future__ import annotations

import mujoco
import numpy as np
import numpy.typing as npt

from unibyd.errors import RenderError
from unibyd.sim.scene import Scene
from unibyd.viz.render import VIEWS


def render_scene_views(
    scene: Scene, data: mujoco.MjData, centre: npt.ArrayLike, size: int = 320, distance: float = 0.45
) -> dict[str, npt.NDArray[np.uint8]]:
    """RGB images (size, size, 3) of `scene` in state `data` from the four standard views, looking at
    `centre` (3,) [m] from `distance` [m]."""
    try:
        renderer = mujoco.Renderer(scene.model, size, size)
    except mujoco.FatalError as e:
        raise RenderError(
            f"offscreen rendering failed ({e}); set MUJOCO_GL=egl (or osmesa) before mujoco is imported"
        ) from None
    images = {}
    with renderer:
        for view, (azimuth, elevation) in VIEWS.items():
            cam = mujoco.MjvCamera()
            cam.lookat[:] = np.asarray(centre, dtype=np.float64)
            cam.distance = distance
            cam.azimuth, cam.elevation = azimuth, elevation
            renderer.update_scene(data, cam)
            images[view] = renderer.render().copy()
    return images
