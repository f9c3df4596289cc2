"""A procedural human hand on the MANO-21 skeleton: forward kinematics from six grasp parameters.

The palm keypoints are GRAB's (`skeleton.PALM_TEMPLATE`), every bone has GRAB's median length
(`skeleton.BONE_LENGTHS`), so a synthetic hand passes the same checks as a real one. A pose is six
numbers in [0, 1] (`POSE_SIZE`): the curl of each finger (thumb, index, middle, ring, little) and the
opposition of the thumb. A long finger is planar: its three joints flex about one axis, from a
slightly flexed open hand (curl 0) to a fist (curl 1), inside `skeleton.FINGER_FLEX_LIMITS`. The thumb
metacarpal turns from beside the palm (opposition 0) to in front of it (opposition 1), and its MCP
and IP joints flex towards the fingers with the curl, inside `skeleton.THUMB_FLEX_LIMITS`.

Frames follow `human.skeleton`: +z along the fingers, +x out of the palm, +y towards the thumb of a
right hand; a left hand is its mirror image (`y` negated), as `human.mirror` makes it.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from unibyd.human.demo import Side
from unibyd.human.skeleton import (
    BONE_LENGTHS,
    FINGER_FLEX_LIMITS,
    FINGER_KEYPOINTS,
    FINGERS,
    NUM_KEYPOINTS,
    PALM_KEYPOINTS,
    PALM_TEMPLATE,
    THUMB_FLEX_LIMITS,
)

FloatArray = npt.NDArray[np.float64]
POSE_SIZE = 6
"""Curls of the five fingers, then thumb opposition."""
OPEN = np.array([0.0, 0.0, 0.0, 0.0, 0.0, 0.3])
"""A relaxed open hand."""

# flexion (MCP, PIP, DIP) of a long finger at curl 0 and curl 1 [rad], inside FINGER_FLEX_LIMITS
_FINGER_OPEN = np.radians([8.0, 10.0, 5.0])
_FINGER_FIST = np.radians([85.0, 100.0, 50.0])
_SPREAD = {"index": 0.08, "middle": 0.0, "ring": -0.08, "little": -0.17}
"""Lateral (y) lean of each long finger's rest direction."""
# thumb: metacarpal direction beside / in front of the palm, MCP and IP flexion at curl 0 and 1
_THUMB_BESIDE = np.array([0.2, 0.75, 0.6])
_THUMB_FRONT = np.array([0.85, 0.3, 0.45])
_THUMB_TOWARDS = np.array([0.3, -1.0, 0.25])
"""Direction the thumb's MCP and IP flex towards (the fingers)."""
_THUMB_OPEN = np.radians([5.0, 5.0])
_THUMB_FIST = np.radians([40.0, 46.0])

assert (FINGER_FLEX_LIMITS[:, 0] <= _FINGER_OPEN).all() and (FINGER_FLEX_LIMITS[:, 1] >= _FINGER_FIST).all()
assert (THUMB_FLEX_LIMITS[1:, 1] >= _THUMB_FIST).all()


def _unit(v: FloatArray) -> FloatArray:
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def _rotate(v: FloatArray, axis: FloatArray, angle: FloatArray) -> FloatArray:
    """Rodrigues: vectors v (..., 3) rotated about unit axes (..., 3) by angles (...) [rad]."""
    c, s = np.cos(angle)[..., None], np.sin(angle)[..., None]
    return v * c + np.cross(axis, v) * s + axis * np.sum(axis * v, axis=-1, keepdims=True) * (1.0 - c)


def _chain(base: FloatArray, direction: FloatArray, towards: FloatArray, angles: FloatArray, bones: FloatArray):
    """Keypoints (T, n, 3) of a planar chain from `base` (3,): bone k has length bones[k] and points along
    `direction` (T, 3) turned towards `towards` (T, 3) by the cumulative flexion angles[:, :k+1] (T, n)."""
    axis = _unit(np.cross(direction, towards))
    points, p = [], np.broadcast_to(base, direction.shape)
    total = np.zeros(len(direction))
    for k, length in enumerate(bones):
        total = total + angles[:, k]
        p = p + length * _rotate(direction, axis, total)
        points.append(p)
    return np.stack(points, axis=1)


def hand_keypoints(pose: npt.ArrayLike, side: Side = "right") -> FloatArray:
    """MANO-21 keypoints (T, 21, 3) [m] in the wrist frame of poses (T, 6) (or one pose (6,) -> (21, 3))."""
    p = np.clip(np.asarray(pose, dtype=np.float64), 0.0, 1.0)
    single = p.ndim == 1
    p = np.atleast_2d(p)
    t = len(p)
    out = np.zeros((t, NUM_KEYPOINTS, 3))
    out[:, list(PALM_KEYPOINTS)] = PALM_TEMPLATE
    palmar = np.broadcast_to([1.0, 0.0, 0.0], (t, 3))
    for k, finger in enumerate(FINGERS):
        kp = FINGER_KEYPOINTS[finger]
        bones = BONE_LENGTHS[np.array(kp[1:]) - 1]
        curl = p[:, k : k + 1]
        if finger == "thumb":
            direction = _unit((1 - p[:, 5:6]) * _THUMB_BESIDE + p[:, 5:6] * _THUMB_FRONT)
            flex = (1 - curl) * _THUMB_OPEN + curl * _THUMB_FIST
            angles = np.concatenate([np.zeros((t, 1)), flex], axis=1)
            towards = np.broadcast_to(_unit(_THUMB_TOWARDS), (t, 3))
        else:
            direction = np.broadcast_to(_unit(np.array([0.0, _SPREAD[finger], 1.0])), (t, 3))
            angles = (1 - curl) * _FINGER_OPEN + curl * _FINGER_FIST
            towards = palmar
        out[:, list(kp[1:])] = _chain(PALM_TEMPLATE[PALM_KEYPOINTS.index(kp[0])], direction, towards, angles, bones)
    if side == "left":
        out[..., 1] *= -1.0
    return out[0] if single else out
