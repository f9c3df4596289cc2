"""Meshes: readers, and signed distance against closed-form ground truth (box, sphere, cylinder, capsule)."""

from __future__ import annotations

import struct
from pathlib import Path

import numpy as np
import pytest

from unibyd.errors import DemoError
from unibyd.human.mesh import TriMesh, read_mesh
from unibyd.human.objects import ObjectGeometry, ObjectShape

HALF = np.array([0.03, 0.02, 0.05])


def _cube_mesh(half: np.ndarray, n: int) -> TriMesh:
    """A box of half-sizes `half` with every face split into n x n squares (2 n^2 triangles), outward."""
    verts: list[np.ndarray] = []
    faces: list[tuple[int, int, int]] = []
    g = np.linspace(-1.0, 1.0, n + 1)
    for axis in range(3):
        for sign in (-1.0, 1.0):
            u, v = (axis + 1) % 3, (axis + 2) % 3
            if sign < 0:
                u, v = v, u  # keep the winding outward on both faces
            base = len(verts)
            for i in g:
                for j in g:
                    p = np.zeros(3)
                    p[axis], p[u], p[v] = sign, i, j
                    verts.append(p * half)
            idx = lambda a, b, base=base: base + a * (n + 1) + b
            for a in range(n):
                for b in range(n):
                    faces += [
                        (idx(a, b), idx(a + 1, b), idx(a + 1, b + 1)),
                        (idx(a, b), idx(a + 1, b + 1), idx(a, b + 1)),
                    ]
    mesh = TriMesh(np.array(verts), np.array(faces, dtype=np.int64))
    # outward: the normal of every face points away from the centre
    centres = mesh.vertices[mesh.faces].mean(axis=1)
    assert (np.einsum("fc,fc->f", mesh.normals, centres) > 0).all()
    return mesh


def _box_sdf(p: np.ndarray, half: np.ndarray) -> np.ndarray:
    q = np.abs(p) - half
    return np.linalg.norm(np.maximum(q, 0), axis=-1) + np.minimum(q.max(axis=-1), 0)


@pytest.mark.parametrize("n", [2, 12])  # 24 triangles (brute force) and 1728 (KD-tree candidates)
def test_mesh_signed_distance_matches_box(n: int) -> None:
    mesh = _cube_mesh(HALF, n)
    pts = np.random.default_rng(1).uniform(-0.1, 0.1, size=(3000, 3))
    np.testing.assert_allclose(mesh.signed_distance(pts), _box_sdf(pts, HALF), atol=1e-12)


def test_mirrored_mesh_keeps_distances() -> None:
    tet = TriMesh(
        np.array([[0, 0, 0], [0.05, 0, 0], [0, 0.03, 0], [0, 0, 0.02]], dtype=float),
        np.array([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]], dtype=np.int64),
    )
    pts = np.random.default_rng(2).uniform(-0.02, 0.06, size=(500, 3))
    sd = tet.signed_distance(pts)
    assert (sd < 0).any() and (sd > 0).any()
    mirrored = tet.transformed(np.array([-1.0, 1.0, 1.0]))
    np.testing.assert_allclose(mirrored.signed_distance(pts * [-1, 1, 1]), sd, atol=1e-12)


def _write_binary_stl(path: Path, mesh: TriMesh) -> None:
    tri = mesh.vertices[mesh.faces].astype(np.float32)
    body = b"".join(struct.pack("<3f", 0, 0, 0) + t.tobytes() + b"\0\0" for t in tri)
    path.write_bytes(b"\0" * 80 + struct.pack("<I", len(tri)) + body)


def test_readers_agree(tmp_path: Path) -> None:
    mesh = _cube_mesh(HALF, 2)
    _write_binary_stl(tmp_path / "b.stl", mesh)
    tri = mesh.vertices[mesh.faces]
    facets = "".join(
        "facet normal 0 0 0\nouter loop\n" + "".join(f"vertex {x} {y} {z}\n" for x, y, z in t) + "endloop\nendfacet\n"
        for t in tri
    )
    (tmp_path / "a.stl").write_text(f"solid s\n{facets}endsolid s\n")
    obj = "".join(f"v {x} {y} {z}\n" for x, y, z in mesh.vertices) + "".join(
        f"f {a + 1} {b + 1} {c + 1}\n" for a, b, c in mesh.faces
    )
    (tmp_path / "m.obj").write_text(obj)
    pts = np.random.default_rng(3).uniform(-0.08, 0.08, size=(200, 3))
    for name in ("b.stl", "a.stl", "m.obj"):
        back = read_mesh(tmp_path / name)
        assert len(back.faces) == len(mesh.faces)
        np.testing.assert_allclose(back.signed_distance(pts), _box_sdf(pts, HALF), atol=1e-7)


def test_bad_meshes(tmp_path: Path) -> None:
    with pytest.raises(DemoError, match="does not exist"):
        read_mesh(tmp_path / "none.stl")
    (tmp_path / "x.ply").write_text("ply")
    with pytest.raises(DemoError, match=r"unsupported format '.ply'"):
        read_mesh(tmp_path / "x.ply")
    (tmp_path / "bad.stl").write_text("solid nothing here")
    with pytest.raises(DemoError, match="not a valid binary or ASCII STL"):
        read_mesh(tmp_path / "bad.stl")


@pytest.mark.parametrize(
    ("kind", "size", "point", "expected"),
    [
        ("sphere", (0.04,), (0.0, 0.1, 0.0), 0.06),
        ("sphere", (0.04,), (0.01, 0.0, 0.0), -0.03),
        ("box", (0.03, 0.02, 0.05), (0.06, 0.06, 0.0), 0.05),  # corner-region: hypot(0.03, 0.04)
        ("box", (0.03, 0.02, 0.05), (0.0, 0.01, 0.0), -0.01),
        ("cylinder", (0.03, 0.05), (0.06, 0.0, 0.09), 0.05),  # rim: hypot(0.03, 0.04)
        ("cylinder", (0.03, 0.05), (0.0, 0.0, 0.02), -0.03),
        ("capsule", (0.02, 0.05), (0.0, 0.0, 0.1), 0.03),  # beyond the cap
        ("capsule", (0.02, 0.05), (0.05, 0.0, 0.01), 0.03),  # beside the cylinder part
    ],
)
def test_primitive_signed_distance(
    kind: str, size: tuple[float, ...], point: tuple[float, ...], expected: float
) -> None:
    shape = ObjectShape(ObjectGeometry("p", kind=kind, size=size))  # type: ignore[arg-type]
    assert shape.signed_distance(np.array(point)) == pytest.approx(expected, abs=1e-12)


def test_grab_mesh_distance_is_exact(shared: Path) -> None:
    """Against brute force over every triangle of a real mesh (the KD-tree only picks candidates)."""
    mesh = read_mesh(shared / "assets" / "objects" / "mug" / "mug.stl")
    pts, normals = mesh.sample_surface(300, seed=4)
    pts = pts + normals * np.random.default_rng(5).uniform(-0.01, 0.03, size=(300, 1))
    from unibyd.human.mesh import closest_point_on_triangles

    tri = mesh.vertices[mesh.faces]
    brute = np.min(
        np.linalg.norm(
            pts[:, None] - closest_point_on_triangles(pts[:, None], tri[:, 0], tri[:, 1], tri[:, 2]), axis=-1
        ),
        axis=1,
    )
    np.testing.assert_allclose(np.abs(mesh.signed_distance(pts)), brute, atol=1e-9)
