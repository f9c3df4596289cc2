"""A tiny ARCTIC-layout folder written by a test: two hands of known pose, a box with a lid on a hinge."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import numpy.typing as npt
from scipy.spatial.transform import Rotation

from unibyd.human.convert.arctic import ARCTIC_TO_MANO, MANO_TO_WRIST
from unibyd.human.demo import Side
from unibyd.human.synth.hand import hand_keypoints

FloatArray = npt.NDArray[np.float64]
URDF = """<?xml version="1.0" ?>
<robot name="{name}">
  <link name="top">
    <inertial><mass value="0.1"/></inertial>
    <collision><geometry><mesh filename="top.obj"/></geometry></collision>
  </link>
  <link name="bottom">
    <inertial><mass value="0.9"/></inertial>
    <visual><geometry><mesh filename="bottom.stl"/></geometry></visual>
    <collision><geometry><mesh filename="bottom.obj"/></geometry></collision>
  </link>
  <joint name="rotation" type="revolute">
    <origin xyz="0 0 0"/>
    <axis xyz="0 0 -1"/>
    <parent link="bottom"/>
    <child link="top"/>
    <dynamics damping="0.05" friction="0.0001"/>
    <limit effort="1000" velocity="200" lower="0" upper="2.5"/>
  </joint>
</robot>
"""


def box_obj(path: Path, lo: npt.ArrayLike, hi: npt.ArrayLike) -> Path:
    """Write an axis-aligned box [lo, hi] [m] as an outward-oriented triangle OBJ file."""
    lo, hi = np.asarray(lo, dtype=float), np.asarray(hi, dtype=float)
    v = np.array([[(hi if (k >> i) & 1 else lo)[i] for i in range(3)] for k in range(8)])
    quads = [(0, 2, 3, 1), (4, 5, 7, 6), (0, 1, 5, 4), (2, 6, 7, 3), (0, 4, 6, 2), (1, 3, 7, 5)]
    faces = [f for a, b, c, d in quads for f in ((a, b, c), (a, c, d))]
    lines = [f"v {x} {y} {z}" for x, y, z in v] + [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in faces]
    path.write_text("\n".join(lines) + "\n")
    return path


def wrist_rotation(t: FloatArray, side: Side) -> FloatArray:
    """The test's wrist orientations (T, 3, 3): palms down, turning slowly about z."""
    base = Rotation.from_euler("y", 90 if side == "right" else -90, degrees=True)
    return (Rotation.from_euler("z", 0.02 * t[:, None]) * base).as_matrix()


def write_arctic(
    root: Path, name: str = "box_use_01", subject: str = "s1", frames: int = 40, lead: int = 3, tail: int = 5,
    with_object: bool = True,
) -> dict[str, FloatArray]:  # fmt: skip
    """Write one sequence of `frames` frames (the first `lead` and last `tail` are placeholders) and, with
    `with_object`, its object track and the object's URDF and meshes; returns the ground truth (world
    keypoints in MANO order, wrist rotations, object pose, angle) of every frame."""
    t = np.arange(frames, dtype=float)
    ee, mano_dir = root / "mano_double" / "ee" / subject, root / "mano_double" / subject
    ee.mkdir(parents=True, exist_ok=True)
    mano_dir.mkdir(parents=True, exist_ok=True)
    to_arctic = np.argsort(ARCTIC_TO_MANO)
    truth: dict[str, FloatArray] = {}
    mano: dict[str, dict[str, FloatArray]] = {}
    sides: tuple[tuple[Side, float], ...] = (("right", 0.25), ("left", -0.25))
    for side, x in sides:
        rot = wrist_rotation(t, side)
        wrist = np.column_stack([x + 0.001 * t, 0.1 + 0 * t, 1.1 + 0.002 * t])
        local = hand_keypoints(np.full(6, 0.3), side)
        joints = np.einsum("tij,kj->tki", rot, local) + wrist[:, None]
        truth[f"{side}_joints"], truth[f"{side}_rot"] = joints.copy(), rot
        placeholder = np.r_[np.arange(lead), np.arange(frames - tail, frames)]
        joints[placeholder] = local + np.array([0.084 if side == "right" else -0.084, 0.005, 0.006])
        np.save(ee / f"{name}_{side[0]}.npy", joints[:, to_arctic])
        rotvec = Rotation.from_matrix(rot @ MANO_TO_WRIST[side].T).as_rotvec()
        mano[side] = {"rot": rotvec, "pose": np.zeros((frames, 45)), "trans": wrist, "shape": np.zeros(10)}
    np.save(mano_dir / f"{name}.mano.npy", np.array(mano, dtype=object), allow_pickle=True)
    lowest = np.column_stack([0 * t, 0 * t, 0.95 - 0.0005 * (t - lead)])
    lowest[:lead] = lowest[frames - tail :] = 0.0
    np.save(ee / f"{name}_min.npy", lowest)
    if with_object:
        obj = name.split("_")[0]
        folder = root / "arctic" / obj
        (folder / subject).mkdir(parents=True, exist_ok=True)
        angle = np.linspace(0.0, 1.5, frames)
        rotvec = np.column_stack([0 * t, 0 * t, 0.1 + 0.01 * t])
        trans_mm = np.column_stack([100 + t, 200 + 0 * t, 950 + 0 * t])
        np.save(folder / subject / f"{name}.object.npy", np.column_stack([angle, rotvec, trans_mm]).astype(np.float32))
        (folder / f"{obj}.urdf").write_text(URDF.format(name=obj))
        box_obj(folder / "bottom.obj", [-0.1, -0.1, 0.0], [0.1, 0.1, 0.1])
        box_obj(folder / "top.obj", [0.0, -0.1, 0.1], [0.2, 0.1, 0.11])
        truth.update(angle=angle, obj_pos=trans_mm / 1000.0, obj_rot=Rotation.from_rotvec(rotvec).as_matrix())
    return truth
