"""Articulated objects: a base part and a moving part (a lid, a screen, a cap) on one revolute joint.

The object's pose (`obj_pos`, `obj_quat` of a demo) is the base part's; the moving part's pose in the
base frame follows from the joint angle (`obj_angle` of a demo, radians):

    p_base = pos + R(quat) · R(axis, angle) · p_child

with the joint frame's origin `pos` and orientation `quat` in the base frame, and `axis` (a unit vector
in the joint frame) as in URDF (`<origin>`, `<axis>` of a revolute joint; the child link's frame is the
joint frame at angle 0). The distance of a point to an articulated object is its distance to the
nearer part.
"""

from __future__ import annotations

import dataclasses
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt
from scipy.spatial.transform import Rotation

from unibyd.errors import DemoError
from unibyd.human.rotations import matrices

if TYPE_CHECKING:
    from unibyd.human.objects import ObjectShape

FloatArray = npt.NDArray[np.float64]


@dataclasses.dataclass(frozen=True)
class ObjectJoint:
    """The revolute joint from an object's base part to its moving part, and the moving part itself."""

    mesh: str
    """The moving part's mesh file (absolute, or found like `ObjectGeometry.mesh`)."""
    collision: tuple[str, ...] = ()
    """The moving part's convex collision pieces (default: its mesh)."""
    axis: tuple[float, float, float] = (0.0, 0.0, 1.0)
    """Rotation axis in the joint frame (unit)."""
    pos: tuple[float, float, float] = (0.0, 0.0, 0.0)
    """Joint frame origin in the base part's frame [m]."""
    quat: tuple[float, float, float, float] = (1.0, 0.0, 0.0, 0.0)
    """Joint frame orientation in the base part's frame (w, x, y, z)."""
    lower: float = 0.0
    """Lower joint limit [rad]."""
    upper: float = np.pi
    """Upper joint limit [rad]."""
    mass: float | None = None
    """The moving part's mass [kg] (None: from the density, like the base)."""
    damping: float = 0.0
    """Joint damping [N m s / rad] (the URDF's `<dynamics damping>`)."""
    friction: float = 0.0
    """Joint dry friction [N m] (the URDF's `<dynamics friction>`)."""
    name: str = "hinge"
    """Joint name (the URDF's)."""

    def __post_init__(self) -> None:
        norm = float(np.linalg.norm(self.axis))
        if not np.isfinite(norm) or norm < 1e-9:
            raise DemoError(f"joint {self.name!r}: the axis {self.axis} has no direction")
        if abs(norm - 1.0) > 1e-6:
            object.__setattr__(self, "axis", tuple(float(a) / norm for a in self.axis))
        if not self.lower < self.upper:
            raise DemoError(f"joint {self.name!r}: lower limit {self.lower} is not below upper limit {self.upper}")
        if self.mass is not None and not self.mass > 0:
            raise DemoError(f"joint {self.name!r}: the moving part's mass must be positive, got {self.mass}")

    @classmethod
    def from_dict(cls, raw: dict[str, Any]) -> ObjectJoint:
        raw = dict(raw)
        for key in ("collision", "axis", "pos", "quat"):
            if key in raw:
                raw[key] = tuple(raw[key])
        return cls(**raw)

    def child_rotation(self, angle: npt.ArrayLike) -> FloatArray:
        """Orientation of the moving part in the base frame, (..., 3, 3), for joint angles (...) [rad]."""
        a = np.asarray(angle, dtype=np.float64)
        rotvec = a.reshape(-1, 1) * np.asarray(self.axis)
        spin = Rotation.from_rotvec(rotvec).as_matrix()
        return (matrices(np.asarray(self.quat)) @ spin).reshape((*a.shape, 3, 3))

    def to_child(self, local: FloatArray, angle: npt.ArrayLike) -> FloatArray:
        """Points (T, K, 3) in the base frame -> the moving part's frame (T, K, 3), angles (T,) [rad]."""
        rot = self.child_rotation(angle)
        return np.einsum("tji,tkj->tki", rot, np.asarray(local) - np.asarray(self.pos))

    def to_base(self, child_local: FloatArray, angle: npt.ArrayLike) -> FloatArray:
        """Points (K, 3) or (T, K, 3) in the moving part's frame -> the base frame (T, K, 3), angles (T,) [rad]."""
        rot = self.child_rotation(angle)
        pts = np.broadcast_to(child_local, (len(rot), *np.shape(child_local)[-2:]))
        return np.einsum("tij,tkj->tki", rot, pts) + np.asarray(self.pos)

    def child_pose(
        self, obj_pos: FloatArray, obj_quat: FloatArray, angle: npt.ArrayLike
    ) -> tuple[FloatArray, FloatArray]:
        """World pose of the moving part, position (T, 3) [m] and rotation (T, 3, 3), for the base's poses
        (T, 3), (T, 4) (w, x, y, z) and joint angles (T,) [rad]."""
        base = matrices(obj_quat)
        return obj_pos + base @ np.asarray(self.pos), base @ self.child_rotation(angle)


def _angle_for(shape: ObjectShape, local: FloatArray, angle: FloatArray | None) -> FloatArray:
    if angle is None:
        raise DemoError(f"object {shape.geometry.name!r} is articulated: its distances need the joint angle per frame")
    a = np.asarray(angle, dtype=np.float64)
    if a.shape != (local.shape[0],):
        raise DemoError(f"joint angles have shape {a.shape}; expected ({local.shape[0]},), one per frame")
    return a


def part_signed_distance(
    shape: ObjectShape, local: FloatArray, angle: FloatArray | None = None, exact_within: float = np.inf
) -> FloatArray:
    """Signed distance (T, K) [m] of points (T, K, 3) in the base part's frame to the object: to the
    nearer part of an articulated one at joint angles `angle` (T,) [rad]; negative inside."""
    base = shape.signed_distance(local, exact_within)
    if shape.child is None or shape.geometry.joint is None:
        return base
    a = _angle_for(shape, local, angle)
    return np.minimum(base, shape.child.signed_distance(shape.geometry.joint.to_child(local, a), exact_within))


def part_approximate_distance(shape: ObjectShape, local: FloatArray, angle: FloatArray | None = None) -> FloatArray:
    """`ObjectShape.approximate_distance` (T, K) [m] to the nearer part, points (T, K, 3) in the base frame."""
    base = shape.approximate_distance(local)
    if shape.child is None or shape.geometry.joint is None:
        return base
    a = _angle_for(shape, local, angle)
    return np.minimum(base, shape.child.approximate_distance(shape.geometry.joint.to_child(local, a)))


def posed_surface_points(shape: ObjectShape, angle: FloatArray, hull: bool = False) -> FloatArray:
    """Surface points of both parts in the base frame (T, P, 3) [m] at joint angles `angle` (T,) [rad]:
    the base's followed by the moving part's; with `hull`, only each part's convex-hull vertices (what
    the lowest or farthest point needs)."""
    parts = [shape.surface_points] + ([] if shape.child is None else [shape.child.surface_points])
    if hull:
        parts = [hull_vertices(p) for p in parts]
    base = np.broadcast_to(parts[0], (len(angle), *parts[0].shape))
    if shape.child is None or shape.geometry.joint is None:
        return np.asarray(base)
    return np.concatenate([base, shape.geometry.joint.to_base(parts[1], angle)], axis=1)


def hull_vertices(points: FloatArray, more_than: int = 400) -> FloatArray:
    """The convex-hull vertices of `points` (P, 3) when there are more than `more_than` of them, else all."""
    if len(points) <= more_than:
        return points
    from scipy.spatial import ConvexHull

    return points[ConvexHull(points).vertices]
