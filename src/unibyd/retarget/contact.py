"""Penetration terms of the retargeting: where the hand's collision surface is inside the object or
the table.

- `SdfGrid`: the exact signed distance to the object's convex collision pieces (what the simulator
  collides with; `collision_distance`) sampled once on a
  grid in the object frame and interpolated trilinearly with its gradient; points outside the grid
  are far from the object (distance +inf).
- `hand_surface_points`: points on every collision geom of every hand body, in the body frame
  (farthest-point subsampled to at least `per_body` and at most `spacing` apart), `(body, local)`.
- The table is its top face over its footprint (`sim.table`), inside below it.
"""

from __future__ import annotations

import dataclasses
import io
from pathlib import Path

import mujoco
import numpy as np
import torch

from unibyd.fileio import atomic_write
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
        progress: bool = False,
    ) -> SdfGrid:
        """Sample `shape` on a grid covering its surface plus `pad` [m], at most `max_cells` a side;
        distances are exact within `exact_within` [m] of the surface (where penetration is decided).
        `progress`: a bar over the grid's x slabs."""
        pts = shape.surface_points
        lo, hi = pts.min(axis=0) - pad, pts.max(axis=0) + pad
        step = max(step, float((hi - lo).max()) / (max_cells - 1))
        n = np.ceil((hi - lo) / step).astype(int) + 1
        axes = [lo[i] + step * np.arange(n[i]) for i in range(3)]
        grid = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1)
        slabs = range(n[0])
        if progress:
            from tqdm import tqdm

            slabs = tqdm(slabs, desc=f"distance grid of {shape.geometry.name}", unit="slab", leave=False)
        rows = [collision_distance(shape, grid[i].reshape(-1, 3), exact_within).reshape(n[1], n[2]) for i in slabs]
        values = np.stack(rows)
        gradient = np.stack(list(np.gradient(values, step)), axis=-1)
        return cls(lo, step, values, gradient)

    VERSION = 1

    def save(self, path: Path) -> Path:
        """Write atomically as `.npz`."""
        buf = io.BytesIO()
        np.savez(buf, origin=self.origin, step=np.array(self.step), values=self.values, gradient=self.gradient)
        return atomic_write(path, buf.getvalue())

    @classmethod
    def load(cls, path: Path) -> SdfGrid | None:
        """A grid written by `save`, or None when the file is unreadable (it is then rebuilt)."""
        try:
            with np.load(path) as z:
                return cls(z["origin"], float(z["step"]), z["values"], z["gradient"])
        except (OSError, ValueError, KeyError):
            return None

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
        inside, out = self._sample(local, self.volume)
        return self._far(inside, out[0], local), out[1:].T.reshape((*local.shape[:-1], 3))

    def distance(self, local: Tensor) -> Tensor:
        """Distance (...) [m] alone at object-frame points (..., 3); +inf outside (a quarter of
        `query`'s interpolation)."""
        inside, out = self._sample(local, self.dist_volume)
        return self._far(inside, out[0], local)

    def gradient(self, local: Tensor) -> Tensor:
        """Gradient (..., 3) alone at object-frame points (..., 3) inside the grid."""
        return self._sample(local, self.grad_volume)[1].T.reshape((*local.shape[:-1], 3))

    def _sample(self, local: Tensor, volume: Tensor) -> tuple[Tensor, Tensor]:
        """Whether each point (N,) is inside the grid, and the channels (C, N) of `volume`
        (1, C, nz, ny, nx) interpolated at the N points of `local` (..., 3)."""
        u = (local.reshape(-1, 3) - self.origin) / self.step  # grid coordinates
        size = self.size
        inside = ((u >= 0) & (u <= size - 1)).all(dim=-1)
        norm = 2.0 * u / (size - 1) - 1.0  # grid_sample's [-1, 1], x indexing the last axis
        out = torch.nn.functional.grid_sample(
            volume, norm.view(1, -1, 1, 1, 3).to(volume.dtype), mode="bilinear", align_corners=True
        ).view(volume.shape[1], -1)
        return inside, out

    @staticmethod
    def _far(inside: Tensor, dist: Tensor, local: Tensor) -> Tensor:
        """`dist` (N,) with +inf outside the grid, shaped as the points of `local` (..., 3)."""
        return torch.where(inside, dist, torch.full_like(dist, float("inf"))).reshape(local.shape[:-1])

    @property
    def size(self) -> Tensor:
        return torch.tensor(self.data.shape[:3], dtype=self.origin.dtype, device=self.origin.device)

    def __post_init__(self) -> None:
        self.volume = self.data.permute(3, 2, 1, 0)[None].contiguous()  # (1, 4, nz, ny, nx)
        self.dist_volume = self.volume[:, :1].contiguous()
        self.grad_volume = self.volume[:, 1:].contiguous()


def collision_distance(shape: ObjectShape, local: np.ndarray, exact_within: float = np.inf) -> np.ndarray:
    """Signed distance (P,) [m] of object-frame points (P, 3) to the union of the object's convex
    collision pieces (what the simulator collides with; the visual mesh when it has none)."""
    if shape.geometry.kind != "mesh" or list(shape.collision_paths) in ([], [shape.mesh_path]):
        return shape.signed_distance(local, exact_within)
    from unibyd.human.mesh import read_mesh

    scale = np.asarray(shape.geometry.scale)
    pieces = [read_mesh(p).transformed(scale) for p in shape.collision_paths]
    return np.min([piece.signed_distance(local, exact_within) for piece in pieces], axis=0)


def _thin(points: np.ndarray, k: int, spacing: float) -> np.ndarray:
    """`points` (P, 3) thinned to one per cube of side `spacing` [m] (every input point is within
    sqrt(3) `spacing` of a kept one), or spread by farthest-point sampling when that leaves fewer
    than `k`."""
    cell = np.floor(points / spacing).astype(np.int64)
    _, first = np.unique(cell, axis=0, return_index=True)
    kept = points[np.sort(first)]
    return kept if len(kept) >= k else _farthest_points(points, k, spacing)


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


def _fibonacci_sphere(n: int) -> np.ndarray:
    """`n` near-uniform unit vectors (n, 3)."""
    i = np.arange(n) + 0.5
    z = 1.0 - 2.0 * i / n
    r = np.sqrt(np.maximum(0.0, 1.0 - z**2))
    phi = np.pi * (1.0 + 5**0.5) * i
    return np.column_stack([r * np.cos(phi), r * np.sin(phi), z])


def _ring(radius: float, spacing: float) -> np.ndarray:
    n = max(8, int(np.ceil(2 * np.pi * radius / spacing)))
    a = 2 * np.pi * np.arange(n) / n
    return np.column_stack([radius * np.cos(a), radius * np.sin(a)])


def primitive_surface(gtype: int, size: np.ndarray, spacing: float) -> np.ndarray:
    """Points at most about `spacing` [m] apart on the surface of a MuJoCo primitive (geom frame)."""
    g = mujoco.mjtGeom
    if gtype in (int(g.mjGEOM_SPHERE), int(g.mjGEOM_ELLIPSOID)):
        radii = np.full(3, size[0]) if gtype == int(g.mjGEOM_SPHERE) else np.asarray(size[:3])
        n = max(26, int(np.ceil(4 * np.pi * radii.max() ** 2 / spacing**2)))
        return _fibonacci_sphere(n) * radii
    if gtype in (int(g.mjGEOM_CAPSULE), int(g.mjGEOM_CYLINDER)):
        r, h = float(size[0]), float(size[1])
        ring = _ring(r, spacing)
        zs = np.linspace(-h, h, max(2, int(np.ceil(2 * h / spacing)) + 1))
        side = [np.column_stack([ring, np.full(len(ring), z)]) for z in zs]
        if gtype == int(g.mjGEOM_CAPSULE):
            cap = _fibonacci_sphere(max(26, int(np.ceil(4 * np.pi * r**2 / spacing**2)))) * r
            ends = [cap[cap[:, 2] >= 0] + [0, 0, h], cap[cap[:, 2] < 0] - [0, 0, h]]
        else:
            disks = [np.zeros((1, 2))] + [
                _ring(rr, spacing) for rr in np.linspace(0, r, max(2, int(np.ceil(r / spacing)) + 1))[1:]
            ]
            disk = np.concatenate(disks)
            ends = [np.column_stack([disk, np.full(len(disk), z)]) for z in (-h, h)]
        return np.concatenate(side + ends)
    if gtype == int(g.mjGEOM_BOX):
        faces = []
        for axis in range(3):
            u, v = [a for a in range(3) if a != axis]
            gu = np.linspace(-size[u], size[u], max(2, int(np.ceil(2 * size[u] / spacing)) + 1))
            gv = np.linspace(-size[v], size[v], max(2, int(np.ceil(2 * size[v] / spacing)) + 1))
            uu, vv = np.meshgrid(gu, gv, indexing="ij")
            for sign in (-1.0, 1.0):
                f = np.zeros((uu.size, 3))
                f[:, u], f[:, v], f[:, axis] = uu.ravel(), vv.ravel(), sign * size[axis]
                faces.append(f)
        return np.concatenate(faces)
    return np.zeros((1, 3))


def _hull_surface(points: np.ndarray, spacing: float) -> np.ndarray:
    """Points on the convex hull of `points` (P, 3): its vertices and its faces sampled about
    `spacing` [m] apart (a long hull face, a forearm's, has no vertex where it meets the table)."""
    from scipy.spatial import ConvexHull, QhullError

    try:
        hull = ConvexHull(points)
    except (QhullError, ValueError):  # flat or degenerate meshes
        return points
    tris = points[hull.simplices]  # (F, 3, 3)
    edges = np.maximum(np.linalg.norm(tris[:, 1] - tris[:, 0], axis=1), np.linalg.norm(tris[:, 2] - tris[:, 0], axis=1))
    steps = np.ceil(edges / spacing).astype(np.int64)
    chunks, owner = [], []  # each face's grid, in face order (as a loop over the faces would give)
    for n in np.unique(steps[steps >= 2]):
        faces = np.flatnonzero(steps == n)
        i, j = np.meshgrid(np.arange(n + 1), np.arange(n + 1), indexing="ij")
        keep = i + j <= n
        a, b = (i[keep] / n)[None, :, None], (j[keep] / n)[None, :, None]
        t = tris[faces]
        grid = t[:, None, 0] + a * (t[:, None, 1] - t[:, None, 0]) + b * (t[:, None, 2] - t[:, None, 0])
        chunks.append(grid.reshape(-1, 3))
        owner.append(np.repeat(faces, grid.shape[1]))
    if not chunks:
        return points[hull.vertices]
    order = np.argsort(np.concatenate(owner), kind="stable")
    return np.concatenate([points[hull.vertices], np.concatenate(chunks)[order]])


def hand_surface_points(hand: HandModel, per_body: int = 24, spacing: float = 0.007) -> tuple[np.ndarray, np.ndarray]:
    """Collision surface points of the hand: body ids (P,) and body-frame positions (P, 3) [m];
    at least `per_body` per link, one per `spacing`-sized cube of its surface."""
    key = (id(hand.model), per_body, spacing)
    hit = _POINTS.get(key)
    if hit is not None and hit[0] is hand.model:
        return hit[1], hit[2]
    body, local = _surface_points(hand, per_body, spacing)
    _POINTS[key] = (hand.model, body, local)
    return body, local


_POINTS: dict[tuple[int, int, float], tuple[mujoco.MjModel, np.ndarray, np.ndarray]] = {}


def _surface_points(hand: HandModel, per_body: int, spacing: float) -> tuple[np.ndarray, np.ndarray]:
    model = hand.model
    bodies, local = [], []
    for b in range(1, model.nbody):
        chunks = []
        for g in range(int(model.body_geomadr[b]), int(model.body_geomadr[b] + model.body_geomnum[b])):
            if not is_collision_geom(model, g):
                continue
            rot = np.zeros(9)
            mujoco.mju_quat2Mat(rot, model.geom_quat[g])
            gtype = int(model.geom_type[g])
            if gtype == int(mujoco.mjtGeom.mjGEOM_MESH):
                pts = geom_local_points(model, g)
                pts = _hull_surface(pts, spacing) if len(pts) > 4 else pts  # MuJoCo collides with the hull
            else:
                pts = primitive_surface(gtype, model.geom_size[g], spacing)
            chunks.append(pts @ rot.reshape(3, 3).T + model.geom_pos[g])
        if not chunks:
            continue
        pts = _thin(np.concatenate(chunks), per_body, spacing)
        bodies.append(np.full(len(pts), b))
        local.append(pts)
    if not bodies:
        return np.zeros(0, dtype=np.int64), np.zeros((0, 3))
    return np.concatenate(bodies).astype(np.int64), np.concatenate(local)
