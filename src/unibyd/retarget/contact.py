"""Penetration terms of the retargeting: where the hand's collision surface is inside the object or
the table.

- `SdfGrid`: the exact signed distance to the object's convex collision pieces (what the simulator
  collides with; `collision_distance`) sampled once on a
  grid in the object frame and interpolated trilinearly with its gradient; points outside the grid
  are far from the object (distance +inf).
- `hand_surface_points`: points on every collision geom of every hand body, in the body frame
  (farthest-point subsampled to at least `per_body` and at most `spacing` apart), `(body, local)`.
- The table is the plane `z = table_height`, inside below it.
"""

from __future__ import annotations

import dataclasses

import mujoco
import numpy as np
import torch

from unibyd.hands.geometry import geom_local_points, is_collision_geom
from unibyd.hands.spec import HandModel
from unibyd.human.objects import ObjectShape

Tensor = torch.Tensor


@dataclasses.dataclass
class SdfGrid:
    """Signed distance samples `values` (nx, ny, nz) [m] and gradients on a regular grid in the object
    frame, starting at `origin` (3,) with spacing `step` [m]."""

    origin: np.ndarray
    step: float
    values: np.ndarray
    gradient: np.ndarray  # (nx, ny, nz, 3)

    @classmethod
    def build(
        cls,
        shape: ObjectShape,
        step: float = 0.003,
        pad: float = 0.03,
        max_cells: int = 80,
        exact_within: float = 0.006,
    ) -> SdfGrid:
        """Sample `shape` on a grid covering its surface plus `pad` [m], at most `max_cells` a side;
        distances are exact within `exact_within` [m] of the surface (where penetration is decided)."""
        pts = shape.surface_points
        lo, hi = pts.min(axis=0) - pad, pts.max(axis=0) + pad
        step = max(step, float((hi - lo).max()) / (max_cells - 1))
        n = np.ceil((hi - lo) / step).astype(int) + 1
        axes = [lo[i] + step * np.arange(n[i]) for i in range(3)]
        grid = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1)
        values = collision_distance(shape, grid.reshape(-1, 3), exact_within).reshape(tuple(n))
        gradient = np.stack(np.gradient(values, step), axis=-1)
        return cls(lo, step, values, gradient)

    def torch(self, dtype: torch.dtype = torch.float64) -> TorchSdf:
        data = np.concatenate([self.values[..., None], self.gradient], axis=-1)  # (nx, ny, nz, 4)
        return TorchSdf(torch.as_tensor(self.origin, dtype=dtype), self.step, torch.as_tensor(data, dtype=dtype))


@dataclasses.dataclass
class TorchSdf:
    origin: Tensor
    step: float
    data: Tensor  # (nx, ny, nz, 4): distance, gradient

    def query(self, local: Tensor) -> tuple[Tensor, Tensor]:
        """Distance (...) [m] and gradient (..., 3) at object-frame points (..., 3); +inf outside.
        Trilinear interpolation by `grid_sample` (`data` is stored as (1, 4, nz, ny, nx))."""
        shape = local.shape[:-1]
        u = (local.reshape(-1, 3) - self.origin) / self.step  # grid coordinates
        size = self.size
        inside = ((u >= 0) & (u <= size - 1)).all(dim=-1)
        norm = 2.0 * u / (size - 1) - 1.0  # grid_sample's [-1, 1], x indexing the last axis
        out = torch.nn.functional.grid_sample(
            self.volume, norm.view(1, -1, 1, 1, 3).to(self.volume.dtype), mode="bilinear", align_corners=True
        ).view(4, -1)
        dist = torch.where(inside, out[0], torch.full_like(out[0], float("inf")))
        return dist.reshape(shape), out[1:].T.reshape((*shape, 3))

    @property
    def size(self) -> Tensor:
        return torch.tensor(self.data.shape[:3], dtype=self.origin.dtype)

    def __post_init__(self) -> None:
        self.volume = self.data.permute(3, 2, 1, 0)[None].contiguous()  # (1, 4, nz, ny, nx)


def collision_distance(shape: ObjectShape, local: np.ndarray, exact_within: float = np.inf) -> np.ndarray:
    """Signed distance (P,) [m] of object-frame points (P, 3) to the union of the object's convex
    collision pieces (what the simulator collides with; the visual mesh when it has none)."""
    if shape.geometry.kind != "mesh" or list(shape.collision_paths) in ([], [shape.mesh_path]):
        return shape.signed_distance(local, exact_within)
    from unibyd.human.mesh import read_mesh

    scale = np.asarray(shape.geometry.scale)
    pieces = [read_mesh(p).transformed(scale) for p in shape.collision_paths]
    return np.min([piece.signed_distance(local, exact_within) for piece in pieces], axis=0)


def _farthest_points(points: np.ndarray, k: int, spacing: float) -> np.ndarray:
    """At least `k` of `points` (P, 3) spread by farthest-point sampling, more until no point is
    farther than `spacing` [m] from a chosen one (all when there are fewer)."""
    if len(points) <= k:
        return points
    chosen = [int(np.argmax(np.linalg.norm(points - points.mean(axis=0), axis=1)))]
    dist = np.linalg.norm(points - points[chosen[0]], axis=1)
    while len(chosen) < len(points) and (len(chosen) < k or dist.max() > spacing):
        chosen.append(int(np.argmax(dist)))
        dist = np.minimum(dist, np.linalg.norm(points - points[chosen[-1]], axis=1))
    return points[chosen]


def _hull_vertices(points: np.ndarray) -> np.ndarray:
    from scipy.spatial import ConvexHull, QhullError

    try:
        return points[ConvexHull(points).vertices]
    except (QhullError, ValueError):  # flat or degenerate meshes
        return points


def hand_surface_points(hand: HandModel, per_body: int = 24, spacing: float = 0.006) -> tuple[np.ndarray, np.ndarray]:
    """Collision surface points of the hand: body ids (P,) and body-frame positions (P, 3) [m];
    at least `per_body` per link and no surface point farther than `spacing` [m] from one."""
    model = hand.model
    bodies, local = [], []
    for b in range(1, model.nbody):
        chunks = []
        for g in range(int(model.body_geomadr[b]), int(model.body_geomadr[b] + model.body_geomnum[b])):
            if not is_collision_geom(model, g):
                continue
            rot = np.zeros(9)
            mujoco.mju_quat2Mat(rot, model.geom_quat[g])
            pts = geom_local_points(model, g)
            if int(model.geom_type[g]) == int(mujoco.mjtGeom.mjGEOM_MESH) and len(pts) > 4:
                pts = _hull_vertices(pts)  # MuJoCo collides with the mesh's convex hull
            chunks.append(pts @ rot.reshape(3, 3).T + model.geom_pos[g])
        if not chunks:
            continue
        pts = _farthest_points(np.concatenate(chunks), per_body, spacing)
        bodies.append(np.full(len(pts), b))
        local.append(pts)
    if not bodies:
        return np.zeros(0, dtype=np.int64), np.zeros((0, 3))
    return np.concatenate(bodies).astype(np.int64), np.concatenate(local)
