"""Convex pieces by CoACD: a hollow part becomes pieces that follow it (not its hull), cached."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from scipy.spatial import ConvexHull

from unibyd.human import decompose
from unibyd.human.mesh import read_mesh


def _volume(path: Path) -> float:
    m = read_mesh(path)
    v = m.vertices[m.faces]
    return float(np.einsum("ij,ij->i", v[:, 0], np.cross(v[:, 1], v[:, 2])).sum() / 6.0)


def test_a_hollow_box_is_split_and_cached(shared: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    pytest.importorskip("coacd")
    mesh = shared / "data" / "arctic" / "arctic" / "box" / "bottom_watertight_tiny.obj"
    if not mesh.is_file():
        pytest.skip("no ARCTIC objects in the shared data")
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))
    names = decompose.convex_pieces(mesh, tmp_path / "out")
    assert len(names) >= 3 and all((tmp_path / "out" / n).is_file() for n in names)
    pieces = [read_mesh(tmp_path / "out" / n).vertices for n in names]
    solid, hull = _volume(mesh), ConvexHull(read_mesh(mesh).vertices).volume
    together = sum(ConvexHull(p).volume for p in pieces)
    assert hull > 5 * solid  # a hollow box: its hull is mostly air
    assert solid < together < 1.5 * solid  # the pieces follow the walls
    monkeypatch.setattr(decompose, "_coacd", lambda *a: pytest.fail("decomposed again instead of read back"))
    assert decompose.convex_pieces(mesh, tmp_path / "again") == names
