"""Mirror a demonstration right <-> left: reflect the world through a vertical plane.

With `S` the reflection of world axis `a` through the plane `x_a = c`, every point `p` becomes
`S (p - c) + c`. A frame `R` is not a rotation after reflection; it is made one again by also
reflecting one of its own axes `k`: `R' = S R M_k`, so that a point with local coordinates `l`
gets the local coordinates `M_k l` in the mirrored frame. Since `diag(-1, 1, 1) = -Rot_x(pi)`,
`S R M_k = Rot_a(pi) R Rot_k(pi)`, whose quaternion is `e_a * q * e_k` (pure unit quaternions
`e`): applying the mirror twice gives `e_a e_a q e_k e_k = q` exactly, sign included.

- The wrist frame reflects its lateral axis (`y`, towards the thumb of a right hand), as
  `hands.mirror` does for robot hands: a mirrored left hand has its thumb towards `-y`.
- The object reflects the local axis closest to the world's reflected axis, and its mesh scale is
  negated along that axis (primitives are symmetric, so they are unchanged).
- The table is a symmetric box: its frame is reflected the same way.

GRAB's subject faces -y with the right hand towards -x, so the default plane is `x = x_object(0)`:
the object stays where it is and the hand moves to the other side.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import numpy.typing as npt

from unibyd.errors import DemoError
from unibyd.human.demo import HandTrack, HumanDemo, Side
from unibyd.human.rotations import matrices

FloatArray = npt.NDArray[np.float64]
WRIST_LATERAL_AXIS = 1
"""Axis of the wrist frame reflected when a hand is mirrored (y: thumb side)."""
OTHER_SIDE: dict[Side, Side] = {"right": "left", "left": "right"}


def quat_multiply(a: npt.ArrayLike, b: npt.ArrayLike) -> FloatArray:
    """Hamilton product `a * b` of quaternions (..., 4), w, x, y, z (broadcasting)."""
    a, b = np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64)
    aw, ax, ay, az = np.moveaxis(a, -1, 0)
    bw, bx, by, bz = np.moveaxis(b, -1, 0)
    return np.stack(
        [
            aw * bw - ax * bx - ay * by - az * bz,
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
        ],
        axis=-1,
    )


def _axis_quat(k: int) -> FloatArray:
    e = np.zeros(4)
    e[1 + k] = 1.0
    return e


def reflect_frames(quat: FloatArray, world_axis: int, local_axis: int) -> FloatArray:
    """Orientations (..., 4) of frames `S R M_k` (world axis `world_axis`, local axis `local_axis` reflected)."""
    return quat_multiply(quat_multiply(_axis_quat(world_axis), quat), _axis_quat(local_axis))


def reflect_points(points: FloatArray, axis: int, origin: float) -> FloatArray:
    """Points (..., 3) reflected through the plane `x_axis = origin`."""
    out = np.array(points, dtype=np.float64)
    out[..., axis] = 2.0 * origin - out[..., axis]
    return out


def _closest_local_axis(quat: FloatArray, world_axis: int) -> int:
    """The axis of frame `quat` (4,) most aligned with world axis `world_axis`."""
    return int(np.argmax(np.abs(matrices(quat)[world_axis])))


def mirror_demo(demo: HumanDemo, axis: int = 0, origin: float | None = None) -> HumanDemo:
    """The mirror image of `demo` (right hands become left and back), reflected through `x_axis = origin`.

    Args:
        demo: any demo (one or two hands).
        axis: the world axis the plane is normal to (0 = x, GRAB's left-right direction).
        origin: the plane's position along `axis` [m]; default the object's position at frame 0.
    """
    if demo.obj.joint is not None:
        raise DemoError(
            f"{demo.source or 'the demo'}: mirroring a demo of an articulated object ({demo.obj.name}) is not "
            "supported yet; use a demo with both hands, or one of the hand it was recorded with"
        )
    c = float(demo.obj_pos[0, axis]) if origin is None else origin
    hands = tuple(
        HandTrack(
            OTHER_SIDE[h.side],
            reflect_points(h.joints, axis, c),
            reflect_points(h.wrist_pos, axis, c),
            reflect_frames(h.wrist_quat, axis, WRIST_LATERAL_AXIS),
        )
        for h in demo.hands
    )
    k_obj = _closest_local_axis(demo.obj_quat[0], axis)
    obj = demo.obj
    if obj.kind == "mesh":
        scale = list(obj.scale)
        scale[k_obj] = -scale[k_obj]
        obj = dataclasses.replace(obj, scale=(scale[0], scale[1], scale[2]))
    k_table = _closest_local_axis(demo.table_quat, axis)
    meta = dict(demo.meta)
    if not meta.pop("mirrored", False):
        meta["mirrored"] = True
    return dataclasses.replace(
        demo,
        hands=hands,
        obj_pos=reflect_points(demo.obj_pos, axis, c),
        obj_quat=reflect_frames(demo.obj_quat, axis, k_obj),
        obj=obj,
        table_pos=reflect_points(demo.table_pos, axis, c),
        table_quat=reflect_frames(demo.table_quat, axis, k_table),
        meta=meta,
        path=demo.path,
    )
