"""Triangle meshes: STL/OBJ reading and exact signed point-to-surface distance.

Distances are exact point-to-triangle distances (the closest point found by the Voronoi regions of
the triangle's vertices, edges and face) to the nearest triangle, found among the triangles whose
centroids are nearest (a KD-tree from SciPy) with a bound that proves no other triangle is closer,
and signed by the normal of the nearest triangle: negative inside a closed, outward-oriented mesh.
Units follow the file (GRAB meshes are in metres).
"""

from __future__ import annotations

import dataclasses
import itertools
import struct
from collections.abc import Sequence
from functools import cached_property
from pathlib import Path

import numpy as np
import numpy.typing as npt

from unibyd.errors import DemoError

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]

_BRUTE_FORCE_FACES = 256
_CANDIDATES = 16
_MAX_EDGE = 0.002


@dataclasses.dataclass(frozen=True)
class TriMesh:
    """A triangle mesh: `vertices` (V, 3) [m], `faces` (F, 3) vertex indices."""

    vertices: FloatArray
    faces: IntArray

    @cached_property
    def _triangles(self) -> FloatArray:
        return self.vertices[self.faces]  # (F, 3, 3)

    @cached_property
    def normals(self) -> FloatArray:
        """Unit face normals (F, 3), by the right-hand rule on the vertex order."""
        return _unit_normals(self._triangles)

    @cached_property
    def areas(self) -> FloatArray:
        """Face areas (F,) [m^2]."""
        tri = self._triangles
        return 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)

    def transformed(self, scale: FloatArray) -> TriMesh:
        """The mesh with its vertices scaled per axis; a negative scale mirrors (faces are re-wound)."""
        scale = np.asarray(scale, dtype=np.float64)
        faces = self.faces if np.prod(np.sign(scale)) > 0 else self.faces[:, ::-1].copy()
        return TriMesh(self.vertices * scale, faces)

    def sample_surface(self, count: int, seed: int = 0) -> tuple[FloatArray, FloatArray]:
        """`count` points uniformly on the surface and their normals, each (count, 3)."""
        rng = np.random.default_rng(seed)
        face = rng.choice(len(self.faces), size=count, p=self.areas / self.areas.sum())
        u, v = rng.random(count), rng.random(count)
        flip = u + v > 1.0
        u[flip], v[flip] = 1.0 - u[flip], 1.0 - v[flip]
        tri = self._triangles[face]
        pts = tri[:, 0] + u[:, None] * (tri[:, 1] - tri[:, 0]) + v[:, None] * (tri[:, 2] - tri[:, 0])
        return pts, self.normals[face]

    @cached_property
    def _fine(self) -> FloatArray:
        """The triangles (F', 3, 3) with every one longer than `_MAX_EDGE` bisected along its longest edge
        until none is: the same surface, but every triangle lies within `_MAX_EDGE` of its centroid."""
        tri = self._triangles
        done: list[FloatArray] = []
        while len(tri):
            edges = np.linalg.norm(tri[:, [1, 2, 0]] - tri, axis=-1)  # edge i runs from vertex i to i+1
            longest = edges.argmax(axis=1)
            long = edges[np.arange(len(tri)), longest] > _MAX_EDGE
            done.append(tri[~long])
            tri, longest = tri[long], longest[long]
            # rotate each triangle so that its longest edge is (v0, v1), then split it at the midpoint
            rolled = tri[np.arange(len(tri))[:, None], (longest[:, None] + np.arange(3)) % 3]
            mid = 0.5 * (rolled[:, 0] + rolled[:, 1])
            first = np.stack([rolled[:, 0], mid, rolled[:, 2]], axis=1)
            second = np.stack([mid, rolled[:, 1], rolled[:, 2]], axis=1)
            tri = np.concatenate([first, second])
        return np.concatenate(done)

    @cached_property
    def _fine_normals(self) -> FloatArray:
        return _unit_normals(self._fine)

    @cached_property
    def _tree(self):  # scipy.spatial.KDTree over the centroids of the fine triangles
        from scipy.spatial import KDTree

        return KDTree(self._fine.mean(axis=1))

    def signed_distance(self, points: FloatArray, exact_within: float = np.inf) -> FloatArray:
        """Signed distance of `points` (..., 3) to the surface, (...) [m]; negative inside.

        Exact for points within `exact_within` [m] of the surface: the candidates of a point are the
        triangles with the nearest centroids, and its answer is accepted only when no other triangle can
        be closer (the farthest candidate centroid is farther than the best distance plus `_MAX_EDGE`);
        the others are compared with every triangle whose centroid lies within that distance (a ball
        query). Farther points get the distance to their nearest candidate: an upper bound, within a
        millimetre or so.
        """
        pts = np.asarray(points, dtype=np.float64)
        flat = pts.reshape(-1, 3)
        n_faces = len(self._fine)
        if n_faces <= _BRUTE_FORCE_FACES:
            return self._nearest(flat, np.broadcast_to(np.arange(n_faces), (len(flat), n_faces))).reshape(
                pts.shape[:-1]
            )
        centroid_dist, cand = self._tree.query(flat, k=min(_CANDIDATES, n_faces))
        dist = self._nearest(flat, np.asarray(cand, dtype=np.int64))
        todo = np.flatnonzero((np.abs(dist) + _MAX_EDGE > centroid_dist[:, -1]) & (np.abs(dist) <= exact_within))
        if len(todo):  # exactly the triangles that may be closer: centroids within the best distance + _MAX_EDGE
            balls = self._tree.query_ball_point(flat[todo], np.abs(dist[todo]) + _MAX_EDGE)
            dist[todo] = self._nearest_ragged(flat[todo], balls)
        # The sign of an approximate (farther) distance comes from a triangle that may not be the nearest:
        # beside a thin part (a laptop's lid) it can read "inside" 20 cm away. Check those by winding number.
        suspect = np.flatnonzero(dist < -exact_within)
        if len(suspect):
            outside = np.abs(winding_numbers(flat[suspect], self._triangles)) < 0.5
            dist[suspect[outside]] *= -1.0
        return dist.reshape(pts.shape[:-1])

    def _nearest_ragged(self, flat: FloatArray, candidates: Sequence[list[int]]) -> FloatArray:
        """As `_nearest`, for a different number of candidate triangles per point."""
        counts = np.array([len(c) for c in candidates])
        tri_idx = np.fromiter(itertools.chain.from_iterable(candidates), dtype=np.int64, count=int(counts.sum()))
        point_idx = np.repeat(np.arange(len(flat)), counts)
        tri = self._fine[tri_idx]
        p = flat[point_idx]
        diff = p - closest_point_on_triangles(p, tri[:, 0], tri[:, 1], tri[:, 2])
        dist = np.linalg.norm(diff, axis=-1)
        facing = np.einsum("kc,kc->k", diff, self._fine_normals[tri_idx]) / np.maximum(dist, 1e-12)
        starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
        best = np.minimum.reduceat(dist, starts)
        # sign: among the triangles tied nearest, the most facing one (as in `_nearest`)
        score = np.where(dist <= best[point_idx] + 1e-9, np.abs(facing), -1.0)
        order = np.lexsort((-score, point_idx))
        pick = order[starts]
        return np.where(facing[pick] < 0.0, -1.0, 1.0) * best

    def _nearest(self, flat: FloatArray, cand: IntArray) -> FloatArray:
        """Signed distance (P,) of points (P, 3) to the nearest of their candidate triangles (P, K)."""
        tri = self._fine[cand]  # (P, K, 3, 3)
        closest = closest_point_on_triangles(flat[:, None, :], tri[..., 0, :], tri[..., 1, :], tri[..., 2, :])
        diff = flat[:, None, :] - closest
        dist = np.linalg.norm(diff, axis=-1)
        best = np.argmin(dist, axis=1)
        rows = np.arange(len(flat))
        # Sign from the nearest triangle; among triangles tied at an edge or vertex, the most facing one.
        facing = np.einsum("pkc,pkc->pk", diff, self._fine_normals[cand]) / np.maximum(dist, 1e-12)
        tied = dist <= dist[rows, best][:, None] + 1e-9
        pick = np.argmax(np.where(tied, np.abs(facing), -1.0), axis=1)
        sign = np.where(facing[rows, pick] < 0.0, -1.0, 1.0)
        return sign * dist[rows, best]


def winding_numbers(points: FloatArray, tri: FloatArray, chunk: int = 2_000_000) -> FloatArray:
    """Generalised winding numbers (P,) of points (P, 3) w.r.t. triangles (F, 3, 3): the solid angles the
    triangles subtend, summed, over 4 pi (Van Oosterom & Strackee's formula); about 1 inside a closed
    outward-oriented surface, 0 outside."""
    out = np.empty(len(points))
    step = max(1, chunk // max(len(tri), 1))
    for k in range(0, len(points), step):
        r = tri[None, :, :, :] - points[k : k + step, None, None, :]  # (p, F, 3, 3)
        n = np.linalg.norm(r, axis=-1)
        a, b, c = r[..., 0, :], r[..., 1, :], r[..., 2, :]
        det = np.einsum("pfi,pfi->pf", a, np.cross(b, c))
        den = (
            n[..., 0] * n[..., 1] * n[..., 2]
            + np.einsum("pfi,pfi->pf", a, b) * n[..., 2]
            + np.einsum("pfi,pfi->pf", b, c) * n[..., 0]
            + np.einsum("pfi,pfi->pf", c, a) * n[..., 1]
        )
        out[k : k + step] = 2.0 * np.arctan2(det, den).sum(axis=1) / (4.0 * np.pi)
    return out


def _unit_normals(tri: FloatArray) -> FloatArray:
    """Unit normals (F, 3) of triangles (F, 3, 3), by the right-hand rule on the vertex order."""
    n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    return n / np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-18)


def closest_point_on_triangles(p: FloatArray, a: FloatArray, b: FloatArray, c: FloatArray) -> FloatArray:
    """Closest point to `p` on triangles (a, b, c), broadcasting over leading axes, (..., 3)."""
    ab, ac, ap = b - a, c - a, p - a
    d1, d2 = _dot(ab, ap), _dot(ac, ap)
    bp = p - b
    d3, d4 = _dot(ab, bp), _dot(ac, bp)
    cp = p - c
    d5, d6 = _dot(ab, cp), _dot(ac, cp)
    va, vb, vc = d3 * d6 - d5 * d4, d5 * d2 - d1 * d6, d1 * d4 - d3 * d2
    denom = np.where(np.abs(va + vb + vc) < 1e-30, 1e-30, va + vb + vc)
    v, w = vb / denom, vc / denom
    out = a + ab * v[..., None] + ac * w[..., None]  # interior
    # Edge and vertex regions, in reverse priority so that the last assignment wins.
    on_bc = (va <= 0) & (d4 - d3 >= 0) & (d5 - d6 >= 0)
    t_bc = (d4 - d3) / np.where(on_bc, (d4 - d3) + (d5 - d6), 1.0)
    out = np.where(on_bc[..., None], b + (c - b) * t_bc[..., None], out)
    on_ac = (vb <= 0) & (d2 >= 0) & (d6 <= 0)
    t_ac = d2 / np.where(on_ac, d2 - d6, 1.0)
    out = np.where(on_ac[..., None], a + ac * t_ac[..., None], out)
    on_ab = (vc <= 0) & (d1 >= 0) & (d3 <= 0)
    t_ab = d1 / np.where(on_ab, d1 - d3, 1.0)
    out = np.where(on_ab[..., None], a + ab * t_ab[..., None], out)
    out = np.where(((d6 >= 0) & (d5 <= d6))[..., None], c, out)
    out = np.where(((d3 >= 0) & (d4 <= d3))[..., None], b, out)
    out = np.where(((d1 <= 0) & (d2 <= 0))[..., None], a, out)
    return np.broadcast_to(out, np.broadcast_shapes(p.shape, a.shape)).copy()


def _dot(x: FloatArray, y: FloatArray) -> FloatArray:
    return np.einsum("...i,...i->...", x, y)


def read_mesh(path: Path) -> TriMesh:
    """Read a binary or ASCII STL, or an OBJ (triangulated as fans), into a `TriMesh`."""
    path = Path(path)
    if not path.is_file():
        raise DemoError(f"object mesh {path} does not exist")
    suffix = path.suffix.lower()
    if suffix == ".stl":
        return _read_stl(path)
    if suffix == ".obj":
        return _read_obj(path)
    raise DemoError(f"object mesh {path}: unsupported format {suffix!r}; valid: .stl, .obj")


def _read_stl(path: Path) -> TriMesh:
    raw = path.read_bytes()
    if len(raw) >= 84:
        (count,) = struct.unpack_from("<I", raw, 80)
        if 84 + 50 * count == len(raw):
            rec = np.dtype([("n", "<f4", 3), ("v", "<f4", (3, 3)), ("attr", "<u2")])
            tri = np.frombuffer(raw, dtype=rec, count=count, offset=84)["v"].astype(np.float64)
            return _weld(tri, path)
    text = raw.decode("utf-8", errors="replace")
    verts = [line.split()[1:4] for line in text.splitlines() if line.strip().startswith("vertex")]
    if not verts or len(verts) % 3:
        raise DemoError(f"object mesh {path} is not a valid binary or ASCII STL file")
    return _weld(np.asarray(verts, dtype=np.float64).reshape(-1, 3, 3), path)


def _read_obj(path: Path) -> TriMesh:
    verts: list[list[float]] = []
    faces: list[list[int]] = []
    for line in path.read_text(errors="replace").splitlines():
        parts = line.split()
        if not parts:
            continue
        if parts[0] == "v":
            verts.append([float(x) for x in parts[1:4]])
        elif parts[0] == "f":
            idx = [int(p.split("/")[0]) for p in parts[1:]]
            idx = [i - 1 if i > 0 else len(verts) + i for i in idx]
            faces.extend([idx[0], idx[k], idx[k + 1]] for k in range(1, len(idx) - 1))
    if not verts or not faces:
        raise DemoError(f"object mesh {path} has no vertices or faces")
    return TriMesh(np.asarray(verts, dtype=np.float64), np.asarray(faces, dtype=np.int64))


def _weld(tri: FloatArray, path: Path) -> TriMesh:
    if not len(tri) or not np.isfinite(tri).all():
        raise DemoError(f"object mesh {path} has no triangles or non-finite vertices")
    uniq, inverse = np.unique(tri.reshape(-1, 3), axis=0, return_inverse=True)
    return TriMesh(uniq, inverse.reshape(-1, 3).astype(np.int64))
