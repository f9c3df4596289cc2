"""The offscreen renderer: its shadow map fits the picture (MuJoCo's 4096 default costs a CPU
renderer most of each frame) and the picture is the one the default map draws."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from unibyd.errors import RenderError
from unibyd.viz.renderer import offscreen_renderer, shadow_map_size

SCENE = """<mujoco><visual><quality shadowsize="4096"/></visual><worldbody>
<light pos="0.3 0.3 1" dir="-0.3 -0.3 -1" castshadow="true"/>
<geom type="plane" size="1 1 0.1" rgba="0.8 0.8 0.8 1"/>
<geom type="box" pos="0 0 0.1" size="0.05 0.05 0.05" rgba="0.8 0.2 0.2 1"/>
</worldbody></mujoco>"""


@pytest.mark.parametrize(
    ("size", "side"), [((320, 240), 512), ((100, 80), 512), ((640, 480), 1024), ((1280, 720), 2048), ((5000, 10), 4096)]
)
def test_shadow_map_is_the_power_of_two_at_or_above_the_longer_side(size: tuple[int, int], side: int) -> None:
    assert shadow_map_size(size) == side


def test_the_fitted_map_draws_the_default_maps_picture() -> None:
    model = mujoco.MjModel.from_xml_string(SCENE)
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    cam = mujoco.MjvCamera()
    cam.lookat[:], cam.distance, cam.azimuth, cam.elevation = (0, 0, 0.05), 0.8, 45, -40
    try:
        with mujoco.Renderer(model, 240, 320) as full:  # the 4096 map
            full.update_scene(data, cam)
            reference = full.render().astype(np.int16)
    except mujoco.FatalError:
        pytest.skip("no offscreen rendering here")
    with offscreen_renderer(model, (320, 240)) as fitted:
        assert model.vis.quality.shadowsize == 512
        fitted.update_scene(data, cam)
        picture = fitted.render().astype(np.int16)
    shadowed = reference.sum(axis=2) < 0.7 * reference.sum(axis=2).max()
    assert shadowed.mean() > 0.01  # the box casts a shadow on the plane
    assert np.abs(picture - reference).mean() < 1.0  # the same picture, shadow included


def test_a_renderer_that_cannot_start_says_how_to_get_one(monkeypatch: pytest.MonkeyPatch) -> None:
    def fail(*_: object) -> None:
        raise mujoco.FatalError("gladLoadGL error")

    monkeypatch.setattr(mujoco, "Renderer", fail)
    with pytest.raises(RenderError, match="MUJOCO_GL=egl"):
        offscreen_renderer(mujoco.MjModel.from_xml_string(SCENE), (64, 48))
