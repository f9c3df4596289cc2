"""The four standard views (front, back, left, right) of a task scene, offscreen, around a point."""

from __future__ import annotations

import mujoco
import numpy as np
import numpy.typing as npt

from unibyd.sim.scene import Scene
from unibyd.viz.render import VIEWS
from unibyd.viz.renderer import offscreen_renderer


def render_scene_views(
    scene: Scene, data: mujoco.MjData, centre: npt.ArrayLike, size: int = 320, distance: float = 0.45
) -> dict[str, npt.NDArray[np.uint8]]:
    """RGB images (size, size, 3) of `scene` in state `data` from the four standard views, looking at
    `centre` (3,) [m] from `distance` [m]."""
    renderer = offscreen_renderer(scene.model, (size, size))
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
