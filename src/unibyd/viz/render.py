"""Offscreen pictures of hands (MuJoCo's renderer; `MUJOCO_GL=egl` works without a display)."""

from __future__ import annotations

import io
from pathlib import Path

import mujoco
import numpy as np
import numpy.typing as npt
from PIL import Image, ImageDraw

from unibyd.fileio import atomic_write
from unibyd.hands.build import ROLE_COLOURS
from unibyd.hands.spec import HandModel
from unibyd.sim.compile import compile_spec
from unibyd.viz.renderer import offscreen_renderer

VIEWS: dict[str, tuple[float, float]] = {
    "front": (0.0, -20.0),
    "left": (90.0, -20.0),
    "back": (180.0, -20.0),
    "right": (270.0, -20.0),
}


def _marked_model(hand: HandModel) -> mujoco.MjModel:
    """The hand with a coloured marker sphere at every fingertip and two lights."""
    spec = hand.spec.copy()
    for f in hand.morphology.fingers:
        colour = ROLE_COLOURS.get(f.role, (0.5, 0.5, 0.5, 1.0))
        spec.body(f.tip.body).add_geom(
            type=mujoco.mjtGeom.mjGEOM_SPHERE,
            size=[0.007, 0, 0],
            pos=list(f.tip.local_pos),
            rgba=list(colour),
            contype=0,
            conaffinity=0,
            mass=0,
            density=0,
        )
    for pos in ([0.5, 0.5, 1.0], [-0.5, -0.5, 0.8]):
        spec.worldbody.add_light(pos=pos, dir=list(-np.array(pos)), diffuse=[0.6, 0.6, 0.6])
    spec.visual.global_.offwidth = 1024
    spec.visual.global_.offheight = 1024
    return compile_spec(spec)


def render_views(
    hand: HandModel, size: int = 360, qpos: npt.NDArray[np.float64] | None = None
) -> dict[str, npt.NDArray[np.uint8]]:
    """RGB images (size, size, 3) of the hand from the four standard views, fingertips marked."""
    model = _marked_model(hand)
    data = mujoco.MjData(model)
    data.qpos[:] = hand.home_qpos() if qpos is None else qpos
    mujoco.mj_forward(model, data)
    hand_geoms = [g for g in range(model.ngeom) if model.geom_bodyid[g] > 0]
    points = data.geom_xpos[hand_geoms]
    centre = 0.5 * (points.min(axis=0) + points.max(axis=0))
    radius = float(np.linalg.norm(points.max(axis=0) - points.min(axis=0))) / 2 + 0.03
    images = {}
    with offscreen_renderer(model, (size, size)) as renderer:
        for view, (azimuth, elevation) in VIEWS.items():
            cam = mujoco.MjvCamera()
            cam.lookat[:] = centre
            cam.distance = 2.6 * radius
            cam.azimuth, cam.elevation = azimuth, elevation
            renderer.update_scene(data, cam)
            images[view] = renderer.render().copy()
    return images


def save_hand_picture(
    hand: HandModel, path: Path, size: int = 360, views: dict[str, npt.NDArray[np.uint8]] | None = None
) -> Path:
    """A 2x2 picture (front, left / back, right) with a legend of fingertip roles; written atomically."""
    views = render_views(hand, size) if views is None else views
    size = views["front"].shape[0]
    grid = np.concatenate(
        [
            np.concatenate([views["front"], views["left"]], axis=1),
            np.concatenate([views["back"], views["right"]], axis=1),
        ],
        axis=0,
    )
    img = Image.fromarray(grid)
    draw = ImageDraw.Draw(img)
    morph = hand.morphology
    draw.text(
        (8, 6), f"{hand.name} ({hand.side})  v_morph = {[int(x) for x in morph.descriptor]}", fill=(255, 255, 255)
    )
    for i, f in enumerate(morph.fingers):
        colour = tuple(int(255 * c) for c in ROLE_COLOURS.get(f.role, (0.5, 0.5, 0.5, 1.0))[:3])
        draw.rectangle((8, 24 + 14 * i, 18, 34 + 14 * i), fill=colour)
        draw.text((24, 22 + 14 * i), f.role, fill=(255, 255, 255))
    for i, view in enumerate(("front", "left", "back", "right")):
        draw.text(((i % 2) * size + size - 60, (i // 2) * size + size - 16), view, fill=(200, 200, 200))
    return save_png(img, path)


def save_contact_sheet(fronts: list[tuple[HandModel, npt.NDArray[np.uint8]]], path: Path, columns: int = 4) -> Path:
    """Front views (from `render_views`) of several hands on one labelled grid; written atomically."""
    tiles = []
    for hand, front in fronts:
        tile = Image.fromarray(front)
        draw = ImageDraw.Draw(tile)
        draw.text((6, 6), hand.name, fill=(255, 255, 255))
        draw.text((6, 20), f"v_morph {[int(x) for x in hand.morphology.descriptor]}", fill=(200, 200, 200))
        tiles.append(np.asarray(tile))
    blank = np.zeros_like(tiles[0])
    tiles += [blank] * (-len(tiles) % columns)
    rows = [np.concatenate(tiles[i : i + columns], axis=1) for i in range(0, len(tiles), columns)]
    return save_png(Image.fromarray(np.concatenate(rows, axis=0)), path)


def save_png(img: Image.Image, path: Path) -> Path:
    """Write `img` as a PNG file at `path`, atomically."""
    buf = io.BytesIO()
    img.save(buf, format="PNG")
    return atomic_write(path, buf.getvalue())
