"""Geometry helpers on compiled MuJoCo models: collision geoms and their surface points.

All points are in the world frame of a `MjData` after `mj_kinematics`, in metres.
"""

from __future__ import annotations

import mujoco
import numpy as np
import numpy.typing as npt

FloatArray = npt.NDArray[np.float64]

_UNIT_DIRS = np.array(
    [[sx, sy, sz] for sx in (-1, 0, 1) for sy in (-1, 0, 1) for sz in (-1, 0, 1) if (sx, sy, sz) != (0, 0, 0)],
    dtype=np.float64,
)
_UNIT_DIRS /= np.linalg.norm(_UNIT_DIRS, axis=1, keepdims=True)


def is_collision_geom(model: mujoco.MjModel, geom: int) -> bool:
    """Whether `geom` takes part in contacts (non-zero contype or conaffinity)."""
    return bool(model.geom_contype[geom] or model.geom_conaffinity[geom])


def geom_local_points(model: mujoco.MjModel, geom: int) -> FloatArray:
    """Points on the surface of `geom` in the geom's own frame, (P, 3) [m].

    Meshes give their vertices; primitives give a sampling of their surface that includes the
    extreme points along every axis and diagonal (enough to find a far end).
    """
    gtype = int(model.geom_type[geom])
    size = model.geom_size[geom]
    if gtype == mujoco.mjtGeom.mjGEOM_MESH:
        mesh = int(model.geom_dataid[geom])
        start, count = int(model.mesh_vertadr[mesh]), int(model.mesh_vertnum[mesh])
        return np.asarray(model.mesh_vert[start : start + count], dtype=np.float64)
    if gtype == mujoco.mjtGeom.mjGEOM_SPHERE:
        return _UNIT_DIRS * size[0]
    if gtype == mujoco.mjtGeom.mjGEOM_CAPSULE:
        r, h = size[0], size[1]
        caps = [_UNIT_DIRS * r + np.array([0.0, 0.0, s * h]) for s in (-1.0, 1.0)]
        return np.concatenate(caps)
    if gtype == mujoco.mjtGeom.mjGEOM_ELLIPSOID:
        return _UNIT_DIRS * size[:3]
    if gtype == mujoco.mjtGeom.mjGEOM_CYLINDER:
        r, h = size[0], size[1]
        ring = _UNIT_DIRS[:, :2] / np.maximum(np.linalg.norm(_UNIT_DIRS[:, :2], axis=1, keepdims=True), 1e-12) * r
        pts = [np.column_stack([ring, np.full(len(ring), s * h)]) for s in (-1.0, 1.0)]
        pts.append(np.array([[0.0, 0.0, -h], [0.0, 0.0, h]]))
        return np.concatenate(pts)
    if gtype == mujoco.mjtGeom.mjGEOM_BOX:
        return np.sign(_UNIT_DIRS) * size[:3]
    return np.zeros((1, 3))  # planes, height fields: their origin only


def geom_world_points(model: mujoco.MjModel, data: mujoco.MjData, geom: int) -> FloatArray:
    """Surface points of `geom` in the world frame, (P, 3) [m]; needs `mj_kinematics` on `data`."""
    local = geom_local_points(model, geom)
    rot = data.geom_xmat[geom].reshape(3, 3)
    return local @ rot.T + data.geom_xpos[geom]


def to_body_frame(data: mujoco.MjData, body: int, points: FloatArray) -> FloatArray:
    """World points (P, 3) [m] expressed in the frame of `body`."""
    rot = data.xmat[body].reshape(3, 3)
    return (points - data.xpos[body]) @ rot


def body_collision_points(model: mujoco.MjModel, data: mujoco.MjData, bodies: list[int]) -> FloatArray:
    """World surface points of every collision geom on `bodies`, (P, 3) [m]; (0, 3) if none."""
    chunks = [
        geom_world_points(model, data, g)
        for b in bodies
        for g in range(int(model.body_geomadr[b]), int(model.body_geomadr[b] + model.body_geomnum[b]))
        if is_collision_geom(model, g)
    ]
    return np.concatenate(chunks) if chunks else np.zeros((0, 3))
