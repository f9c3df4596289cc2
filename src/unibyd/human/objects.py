"""The manipulated object: its geometry (a mesh with convex collision pieces, or a primitive), physical
hints, the search path that finds mesh files, and its signed distance function.

Primitive sizes follow MuJoCo: box half-extents (3,), sphere radius (1,), cylinder and capsule
(radius, half-length) with the axis along the object's z. All lengths are metres, in the object frame.
"""

from __future__ import annotations

import dataclasses
import json
import os
from collections.abc import Sequence
from functools import cached_property
from pathlib import Path
from typing import Literal

import numpy as np
import numpy.typing as npt

from unibyd.errors import DemoError
from unibyd.human.articulation import ObjectJoint
from unibyd.human.mesh import TriMesh, read_mesh

FloatArray = npt.NDArray[np.float64]
ObjectKind = Literal["mesh", "box", "sphere", "cylinder", "capsule"]
PRIMITIVE_SIZES: dict[str, int] = {"box": 3, "sphere": 1, "cylinder": 2, "capsule": 2}
MESH_SUFFIXES = (".stl", ".obj")
OBJECT_PATH_ENV = "UNIBYD_OBJECT_PATH"
"""Environment variable: directories (os.pathsep-separated) searched for object meshes."""


def user_object_dir() -> Path:
    """The per-user object directory: `$XDG_DATA_HOME/unibyd/objects` (default `~/.local/share/...`)."""
    base = os.environ.get("XDG_DATA_HOME") or str(Path.home() / ".local" / "share")
    return Path(base) / "unibyd" / "objects"


@dataclasses.dataclass(frozen=True)
class ObjectGeometry:
    """What the object is made of; saved in a demo as JSON (`obj_geometry`)."""

    name: str
    """Object name; for meshes also the folder name searched for (`<dir>/<name>/<name>.stl`)."""
    kind: ObjectKind = "mesh"
    """`mesh` or a primitive."""
    size: tuple[float, ...] = ()
    """Primitive dimensions (see module docstring) [m]; empty for meshes."""
    mesh: str | None = None
    """Visual mesh file (absolute, or relative to a search directory); default `<name>.stl`."""
    collision: tuple[str, ...] = ()
    """Convex collision pieces; default: `contact*.stl` beside the mesh, else the mesh itself."""
    scale: tuple[float, float, float] = (1.0, 1.0, 1.0)
    """Per-axis scale of the mesh or primitive; a negative entry mirrors it (see `human.mirror`)."""
    mass: float | None = None
    """Mass hint [kg]; when None the simulator uses `density`."""
    density: float = 1000.0
    """Density hint [kg/m^3]."""
    joint: ObjectJoint | None = None
    """For an articulated object (ARCTIC's box, laptop, ...): the revolute joint to its moving part and
    that part; the fields above then describe the base part (see `human.articulation`)."""

    def __post_init__(self) -> None:
        if self.kind != "mesh":
            if self.kind not in PRIMITIVE_SIZES:
                raise DemoError(
                    f"object {self.name!r}: unknown kind {self.kind!r}; valid: mesh, {', '.join(PRIMITIVE_SIZES)}"
                )
            if len(self.size) != PRIMITIVE_SIZES[self.kind] or min(self.size) <= 0:
                raise DemoError(
                    f"object {self.name!r}: a {self.kind} needs {PRIMITIVE_SIZES[self.kind]} positive sizes, "
                    f"got {self.size}"
                )
        if self.mass is not None and not self.mass > 0:
            raise DemoError(f"object {self.name!r}: mass must be positive, got {self.mass}")
        if self.joint is not None and self.kind != "mesh":
            raise DemoError(f"object {self.name!r}: an articulated object is made of meshes, not a {self.kind}")
        if self.joint is not None and tuple(self.scale) != (1.0, 1.0, 1.0):
            raise DemoError(
                f"object {self.name!r}: an articulated object cannot be scaled or mirrored yet (scale {self.scale})"
            )

    def to_json(self) -> str:
        return json.dumps(dataclasses.asdict(self))

    @classmethod
    def from_json(cls, text: str) -> ObjectGeometry:
        raw = json.loads(text)
        for key in ("size", "collision", "scale"):
            raw[key] = tuple(raw.get(key, ()))
        if raw.get("joint") is not None:
            raw["joint"] = ObjectJoint.from_dict(raw["joint"])
        return cls(**raw)


def search_dirs(extra: Sequence[Path | str] = (), demo_dir: Path | None = None) -> list[Path]:
    """Directories searched for meshes, in order: `extra`, the demo's folder, `$UNIBYD_OBJECT_PATH`,
    the user directory."""
    dirs = [Path(p) for p in extra]
    if demo_dir is not None:
        dirs += [demo_dir, demo_dir / "objects"]
    dirs += [Path(p) for p in os.environ.get(OBJECT_PATH_ENV, "").split(os.pathsep) if p]
    dirs.append(user_object_dir())
    return dirs


class ObjectShape:
    """A resolved object: mesh files found (for meshes) and a signed distance in the object frame."""

    def __init__(
        self,
        geometry: ObjectGeometry,
        mesh_path: Path | None = None,
        collision: Sequence[Path] = (),
        child: ObjectShape | None = None,
    ):
        self.geometry = geometry
        self.mesh_path = mesh_path
        self.collision_paths = tuple(collision)
        self.child = child
        """The moving part of an articulated object (its own frame; see `human.articulation`), else None."""

    @classmethod
    def resolve(cls, geometry: ObjectGeometry, dirs: Sequence[Path]) -> ObjectShape:
        """Find the mesh files of `geometry` in `dirs`; primitives need no files."""
        if geometry.kind != "mesh":
            return cls(geometry)
        mesh_path = _find_mesh(geometry, dirs)
        if geometry.collision:
            pieces = [_find_relative(mesh_path.parent, c, geometry.name) for c in geometry.collision]
        else:
            pieces = sorted(mesh_path.parent.glob("contact*.stl")) if mesh_path.parent.name == geometry.name else []
        child = None
        if geometry.joint is not None:
            j = geometry.joint
            part = ObjectGeometry(
                geometry.name, mesh=j.mesh, collision=j.collision, scale=geometry.scale, mass=j.mass,
                density=geometry.density,
            )  # fmt: skip
            child_path = _find_mesh(part, dirs)
            child_pieces = [_find_relative(child_path.parent, c, geometry.name) for c in j.collision]
            child = cls(part, child_path, child_pieces or [child_path])
        return cls(geometry, mesh_path, pieces or [mesh_path], child)

    @cached_property
    def mesh(self) -> TriMesh:
        """The visual mesh with `scale` applied (meshes only)."""
        if self.mesh_path is None:
            raise DemoError(f"object {self.geometry.name!r} is a {self.geometry.kind}, not a mesh")
        return read_mesh(self.mesh_path).transformed(np.asarray(self.geometry.scale))

    @cached_property
    def surface_points(self) -> FloatArray:
        """Points on the surface in the object frame (P, 3) [m] (mesh vertices, or a primitive sampling)."""
        if self.geometry.kind == "mesh":
            return self.mesh.vertices
        return _primitive_surface(self.geometry.kind, np.asarray(self.geometry.size)) * np.asarray(self.geometry.scale)

    @property
    def radius(self) -> float:
        """Largest distance of the surface from the object origin [m]."""
        return float(np.linalg.norm(self.surface_points, axis=1).max())

    @cached_property
    def _surface_tree(self):
        from scipy.spatial import KDTree

        return KDTree(self.surface_points)

    def approximate_distance(self, local: FloatArray) -> FloatArray:
        """Unsigned distance (...) [m] to the nearest surface point, for points (..., 3) in the object
        frame: exact for primitives, within half an edge length above the true distance for meshes."""
        if self.geometry.kind != "mesh":
            return np.abs(self.signed_distance(local))
        p = np.asarray(local, dtype=np.float64)
        dist, _ = self._surface_tree.query(p.reshape(-1, 3))
        return np.asarray(dist).reshape(p.shape[:-1])

    def signed_distance(self, local: FloatArray, exact_within: float = np.inf) -> FloatArray:
        """Signed distance (...) [m] of points (..., 3) given in the object frame; negative inside.
        For meshes, exact within `exact_within` [m] of the surface (see `TriMesh.signed_distance`)."""
        p = np.asarray(local, dtype=np.float64)
        kind = self.geometry.kind
        if kind == "mesh":
            return self.mesh.signed_distance(p, exact_within)
        p = p / np.abs(np.asarray(self.geometry.scale))  # mirroring does not change a primitive's shape
        size = np.asarray(self.geometry.size)
        if kind == "sphere":
            return np.linalg.norm(p, axis=-1) - size[0]
        if kind == "box":
            q = np.abs(p) - size
            return np.linalg.norm(np.maximum(q, 0.0), axis=-1) + np.minimum(q.max(axis=-1), 0.0)
        if kind == "cylinder":
            d = np.stack([np.linalg.norm(p[..., :2], axis=-1) - size[0], np.abs(p[..., 2]) - size[1]], axis=-1)
            return np.linalg.norm(np.maximum(d, 0.0), axis=-1) + np.minimum(d.max(axis=-1), 0.0)
        axis_pt = np.zeros_like(p)
        axis_pt[..., 2] = np.clip(p[..., 2], -size[1], size[1])
        return np.linalg.norm(p - axis_pt, axis=-1) - size[0]

    def surface_normals(
        self, local: FloatArray, h: float = 1e-3, exact_within: float = 0.05
    ) -> tuple[FloatArray, FloatArray]:
        """Signed distance (...) [m] and unit outward normal (..., 3) at points (..., 3) in the object
        frame: the normal is the central-difference gradient of the signed distance with step `h` [m]
        (the nearest face's normal off an edge, their blend within `h` of it)."""
        p = np.asarray(local, dtype=np.float64)
        d = self.signed_distance(p, exact_within)
        grad = np.stack(
            [
                self.signed_distance(p + h * e, exact_within) - self.signed_distance(p - h * e, exact_within)
                for e in np.eye(3)
            ],
            axis=-1,
        )
        return d, grad / np.maximum(np.linalg.norm(grad, axis=-1, keepdims=True), 1e-12)


def _find_mesh(geometry: ObjectGeometry, dirs: Sequence[Path]) -> Path:
    name = geometry.name
    if geometry.mesh is not None and Path(geometry.mesh).is_absolute():
        if Path(geometry.mesh).is_file():
            return Path(geometry.mesh)
        raise DemoError(f"object {name!r}: mesh file {geometry.mesh} does not exist")
    files = [geometry.mesh] if geometry.mesh else [name + s for s in MESH_SUFFIXES]
    tried: list[str] = []
    for d in dirs:
        for f in files:
            for cand in (d / name / f, d / f):
                if cand.is_file():
                    return cand
        tried.append(str(d))
    raise DemoError(
        f"object {name!r}: mesh {' or '.join(files)} not found in {name}/ under any of: {', '.join(tried)}. "
        f"Put the mesh there, add its directory to ${OBJECT_PATH_ENV}, or pass it as a search directory."
    )


def _find_relative(folder: Path, file: str, name: str) -> Path:
    path = Path(file) if Path(file).is_absolute() else folder / file
    if not path.is_file():
        raise DemoError(f"object {name!r}: collision piece {path} does not exist")
    return path


def _primitive_surface(kind: str, size: FloatArray, n: int = 24) -> FloatArray:
    """A regular sampling of a primitive's surface (includes the extreme points along each axis)."""
    u = np.linspace(0.0, 2.0 * np.pi, n, endpoint=False)
    ring = np.stack([np.cos(u), np.sin(u)], axis=1)
    if kind == "box":
        g = np.linspace(-1.0, 1.0, 7)
        grid = np.array(np.meshgrid(g, g, g)).reshape(3, -1).T
        grid = grid[np.abs(grid).max(axis=1) == 1.0]
        return grid * size
    if kind == "sphere":
        v = np.linspace(0.0, np.pi, n // 2 + 1)
        pts = np.stack(
            [np.outer(np.sin(v), ring[:, 0]), np.outer(np.sin(v), ring[:, 1]), np.outer(np.cos(v), np.ones(n))]
        )
        return pts.reshape(3, -1).T * size[0]
    r, h = size[0], size[1]
    rows = [np.column_stack([ring * r, np.full(n, z)]) for z in np.linspace(-h, h, 5)]
    if kind == "cylinder":
        rows += [np.column_stack([ring * r * f, np.full(n, z)]) for f in (0.0, 0.5) for z in (-h, h)]
    else:
        rows += [np.array([[0.0, 0.0, -h - r], [0.0, 0.0, h + r]])]
    return np.concatenate(rows)
