"""Pictures and videos of human demonstrations: the table, the object, and each hand's skeleton.

The object is a mocap body of a small MuJoCo scene (its mesh, scaled and mirrored as the demo says,
or its primitive); the skeletons are drawn per frame as capsules and spheres added to the scene
(`mjv_connector`). Right hands are drawn orange, left hands blue; fingertips in contact are green.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from pathlib import Path

import mujoco
import numpy as np
import numpy.typing as npt

from unibyd.errors import RenderError
from unibyd.fileio import atomic_write
from unibyd.human.demo import HumanDemo, Side
from unibyd.human.objects import ObjectShape
from unibyd.human.rotations import from_matrices
from unibyd.human.skeleton import BONES, TIPS
from unibyd.sim.compile import compile_spec
from unibyd.viz.renderer import offscreen_renderer

HAND_COLOURS = {"right": (0.95, 0.55, 0.2, 1.0), "left": (0.25, 0.55, 0.95, 1.0)}
CONTACT_COLOUR = (0.2, 0.85, 0.3, 1.0)
VIDEO_SUFFIXES = (".gif", ".mp4")


def _scene(demo: HumanDemo, shape: ObjectShape, size: tuple[int, int]) -> mujoco.MjModel:
    spec = mujoco.MjSpec()
    spec.visual.global_.offwidth, spec.visual.global_.offheight = size
    spec.add_texture(
        name="sky",
        type=mujoco.mjtTexture.mjTEXTURE_SKYBOX,
        builtin=mujoco.mjtBuiltin.mjBUILTIN_GRADIENT,
        rgb1=[0.85, 0.88, 0.92],
        rgb2=[0.45, 0.5, 0.58],
        width=64,
        height=64,
    )
    world = spec.worldbody
    world.add_light(pos=[0.3, 0.6, 2.5], dir=[0, -0.2, -1], diffuse=[0.7, 0.7, 0.7])
    world.add_light(pos=[-0.6, -0.4, 2.0], dir=[0.3, 0.2, -1], diffuse=[0.3, 0.3, 0.3])
    top = float(demo.table_pos[2])
    world.add_geom(
        type=mujoco.mjtGeom.mjGEOM_BOX,
        size=[0.6, 0.45, 0.02],
        pos=[float(demo.obj_pos[0, 0]), float(demo.obj_pos[0, 1]), top - 0.02],
        rgba=[0.55, 0.45, 0.35, 1],
    )
    body = world.add_body(name="object", mocap=True)
    geom = shape.geometry
    colour = [0.75, 0.75, 0.8, 1.0]
    if geom.kind == "mesh":
        assert shape.mesh_path is not None
        spec.add_mesh(name="object", file=str(shape.mesh_path), scale=list(geom.scale))
        body.add_geom(type=mujoco.mjtGeom.mjGEOM_MESH, meshname="object", rgba=colour)
        if shape.child is not None and shape.child.mesh_path is not None:  # an articulated object's moving part
            spec.add_mesh(name="object_part", file=str(shape.child.mesh_path), scale=list(geom.scale))
            part = world.add_body(name="object_part", mocap=True)
            part.add_geom(type=mujoco.mjtGeom.mjGEOM_MESH, meshname="object_part", rgba=[0.7, 0.72, 0.85, 1.0])
    else:
        kinds = {
            "box": mujoco.mjtGeom.mjGEOM_BOX,
            "sphere": mujoco.mjtGeom.mjGEOM_SPHERE,
            "cylinder": mujoco.mjtGeom.mjGEOM_CYLINDER,
            "capsule": mujoco.mjtGeom.mjGEOM_CAPSULE,
        }
        body.add_geom(type=kinds[geom.kind], size=[*geom.size, 0, 0][:3], rgba=colour)
    try:
        return compile_spec(spec)
    except ValueError as e:
        raise RenderError(f"cannot build the scene of object {geom.name!r}: {e}") from None


def render_demo_frames(
    demo: HumanDemo,
    shape: ObjectShape,
    frames: npt.ArrayLike,
    size: tuple[int, int] = (480, 360),
    contacts: Mapping[Side, npt.NDArray[np.bool_]] | None = None,
    azimuth: float = 120.0,
    elevation: float = -25.0,
    distance: float | None = None,
) -> list[npt.NDArray[np.uint8]]:
    """RGB images (H, W, 3) of `demo` at the given frame indices, seen from a fixed camera."""
    model = _scene(demo, shape, size)
    data = mujoco.MjData(model)
    idx = np.asarray(frames, dtype=np.int64)
    cam = path_camera(demo.obj_pos[idx], azimuth, elevation, distance)
    renderer = offscreen_renderer(model, size)
    images = []
    with renderer:
        for t in idx:
            data.mocap_pos[0] = demo.obj_pos[t]
            data.mocap_quat[0] = demo.obj_quat[t]
            if model.nmocap > 1 and demo.obj_angle is not None and demo.obj.joint is not None:
                data.mocap_pos[1], data.mocap_quat[1] = part_pose(demo, t)
            mujoco.mj_forward(model, data)
            renderer.update_scene(data, cam)
            for hand in demo.hands:
                touching = contacts[hand.side][t] if contacts is not None else np.zeros(5, dtype=bool)
                _draw_skeleton(renderer.scene, hand.joints[t], HAND_COLOURS[hand.side], touching)
            images.append(renderer.render().copy())
    return images


def part_pose(demo: HumanDemo, t: int) -> tuple[np.ndarray, np.ndarray]:
    """World position (3,) and orientation (4,) of an articulated object's moving part at frame `t`."""
    joint = demo.obj.joint
    assert joint is not None and demo.obj_angle is not None
    pos, rot = joint.child_pose(demo.obj_pos[t : t + 1], demo.obj_quat[t : t + 1], demo.obj_angle[t : t + 1])
    return pos[0], from_matrices(rot[0])


def path_camera(path: np.ndarray, azimuth: float, elevation: float, distance: float | None = None) -> mujoco.MjvCamera:
    """A fixed camera framing the object's path (T, 3) [m] (where the manipulation happens, not the
    far approach of the hands)."""
    cam = mujoco.MjvCamera()
    cam.lookat[:] = 0.5 * (path.min(axis=0) + path.max(axis=0)) + [0.0, 0.0, 0.0 if distance else 0.05]
    cam.distance = distance or 0.75 + 1.2 * float(np.linalg.norm(path.max(axis=0) - path.min(axis=0)))
    cam.azimuth, cam.elevation = azimuth, elevation
    return cam


def _draw_skeleton(
    scene: mujoco.MjvScene, joints: npt.NDArray[np.float64], colour: tuple, touching: np.ndarray
) -> None:
    for parent, child in BONES:
        _add_geom(scene, mujoco.mjtGeom.mjGEOM_CAPSULE, 0.004, joints[parent], joints[child], colour)
    for k, point in enumerate(joints):
        tip = TIPS.index(k) if k in TIPS else -1
        rgba = CONTACT_COLOUR if tip >= 0 and touching[tip] else colour
        _add_geom(scene, mujoco.mjtGeom.mjGEOM_SPHERE, 0.007 if tip >= 0 else 0.006, point, point, rgba)


def _add_geom(
    scene: mujoco.MjvScene, kind: mujoco.mjtGeom, width: float, a: np.ndarray, b: np.ndarray, rgba: tuple
) -> None:
    if scene.ngeom >= scene.maxgeom:
        return
    geom = scene.geoms[scene.ngeom]
    mujoco.mjv_initGeom(geom, kind, np.array([width, 0, 0]), np.zeros(3), np.eye(3).ravel(), np.array(rgba, np.float32))
    if kind == mujoco.mjtGeom.mjGEOM_SPHERE:
        geom.pos[:] = a
    else:
        mujoco.mjv_connector(geom, kind, width, a, b)
    scene.ngeom += 1


def save_demo_media(
    demo: HumanDemo,
    shape: ObjectShape,
    path: Path | str,
    fps: float = 20.0,
    size: tuple[int, int] = (480, 360),
    contacts: Mapping[Side, npt.NDArray[np.bool_]] | None = None,
    max_frames: int = 400,
) -> Path:
    """Write `demo` as a GIF or MP4 (sampled at about `fps`, whole, in at most `max_frames`), or as a PNG strip of six
    moments; written atomically. Returns the path."""
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in (*VIDEO_SUFFIXES, ".png"):
        raise RenderError(f"{path}: unsupported picture format {suffix!r}; use .gif, .mp4 or .png")
    import imageio.v3 as iio

    if suffix == ".png":
        idx = np.linspace(0, demo.num_frames - 1, 6).round().astype(np.int64)
        images = render_demo_frames(demo, shape, idx, (size[0] // 2 * 2, size[1]), contacts)
        strip = np.concatenate([np.concatenate(images[:3], axis=1), np.concatenate(images[3:], axis=1)], axis=0)
        payload = iio.imwrite("<bytes>", strip, extension=".png")
        return atomic_write(path, payload)
    idx, rate = sampled_frames(demo.num_frames, demo.fps, fps, max_frames)
    images = render_demo_frames(demo, shape, idx, size, contacts)
    return write_media(images, path, rate)


def sampled_frames(n: int, source_fps: float, fps: float, max_frames: int) -> tuple[np.ndarray, float]:
    """Which of `n` frames recorded at `source_fps` to show, and the playback rate [frames/s] that
    keeps real time: every `step`-th frame, `step = round(source_fps / fps)`, made larger where the
    whole sequence would need more than `max_frames` frames (a long episode is shown whole, sparser,
    never cut)."""
    step = max(1, round(source_fps / fps), -(-n // max(max_frames, 1)))
    return np.arange(0, n, step), source_fps / step


MACRO_BLOCK = 8
"""H.264 wants frame sides in multiples of this [px]; `write_media` pads an MP4's frames up to it."""


def pad_to_block(image: npt.NDArray[np.uint8], block: int = MACRO_BLOCK) -> npt.NDArray[np.uint8]:
    """`image` (H, W, 3) with its bottom and right edges repeated up to multiples of `block` pixels:
    the picture is kept pixel for pixel, where ffmpeg's own fix would rescale it (and warn)."""
    h, w = image.shape[:2]
    return np.pad(image, ((0, -h % block), (0, -w % block), (0, 0)), mode="edge")


def write_media(images: list[npt.NDArray[np.uint8]], path: Path | str, rate: float) -> Path:
    """Write RGB frames (each H x W x 3) as a GIF or MP4 at `rate` [frames/s], atomically; an MP4's
    frames are padded to multiples of `MACRO_BLOCK` pixels (`pad_to_block`). Returns the path."""
    import imageio.v3 as iio

    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in VIDEO_SUFFIXES:
        raise RenderError(f"{path}: unsupported video format {suffix!r}; use .gif or .mp4")
    if suffix == ".gif":
        payload = iio.imwrite("<bytes>", np.stack(images), extension=".gif", duration=1000.0 / rate, loop=0)
        return atomic_write(path, payload)
    # ffmpeg writes files, not bytes: write beside the target, then rename into place
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.stem}.tmp.mp4")
    try:
        import imageio.v2 as iio2

        with iio2.get_writer(tmp, fps=rate, codec="libx264", macro_block_size=MACRO_BLOCK) as writer:
            for image in images:
                writer.append_data(pad_to_block(image))  # type: ignore[attr-defined]
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)
    return path
