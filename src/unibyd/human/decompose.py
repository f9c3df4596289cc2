"""Convex collision pieces of a mesh by CoACD (approximate convex decomposition; the `coacd` extra),
cached by the mesh's bytes and the settings.

MuJoCo collides a mesh geom as its convex hull: a hollow part (ARCTIC's box without its lid) would be
solid to the fingers, 7 times its volume. CoACD splits it into convex pieces that follow the surface
(Wei et al., SIGGRAPH 2022; https://github.com/SarahWeiii/CoACD).
"""

from __future__ import annotations

import dataclasses
import hashlib
import os
import shutil
from pathlib import Path

import numpy as np

from unibyd.errors import DemoError
from unibyd.fileio import atomic_write
from unibyd.human.mesh import TriMesh, read_mesh


@dataclasses.dataclass(frozen=True)
class DecomposeConfig:
    """CoACD's settings."""

    threshold: float = 0.05
    """Concavity allowed in a piece (CoACD's `threshold`, relative to the mesh's size): lower gives more,
    tighter pieces."""
    max_pieces: int = 16
    """Most pieces per mesh (CoACD's `max_convex_hull`; MuJoCo's collision cost grows with them)."""
    seed: int = 0
    """CoACD's random seed (the same mesh and seed give the same pieces)."""


def convex_pieces(mesh_path: Path, out_dir: Path, config: DecomposeConfig | None = None) -> list[str]:
    """Decompose `mesh_path` into convex pieces written as `out_dir/<stem>_contact<k>.obj`; returns their
    file names (relative to `out_dir`). Cached in `$XDG_CACHE_HOME/unibyd/convex`."""
    cfg = config or DecomposeConfig()
    key = hashlib.sha256(mesh_path.read_bytes() + repr(dataclasses.astuple(cfg)).encode()).hexdigest()[:20]
    cache = _cache_dir() / key
    if not (cache / "done").is_file():
        mesh = read_mesh(mesh_path)
        pieces = _coacd(mesh, cfg, mesh_path)
        cache.mkdir(parents=True, exist_ok=True)
        for k, piece in enumerate(pieces):
            atomic_write(cache / f"piece{k}.obj", obj_text(piece).encode())
        atomic_write(cache / "done", str(len(pieces)).encode())
    count = int((cache / "done").read_text())
    names = [f"{mesh_path.stem}_contact{k}.obj" for k in range(count)]
    out_dir.mkdir(parents=True, exist_ok=True)
    for k, name in enumerate(names):
        shutil.copyfile(cache / f"piece{k}.obj", out_dir / name)
    return names


def coacd_available() -> bool:
    """Whether the `coacd` extra is installed."""
    try:
        import coacd  # noqa: F401
    except ImportError:
        return False
    return True


def obj_text(mesh: TriMesh) -> str:
    """The mesh as Wavefront OBJ text (vertices in metres, 1-based faces)."""
    lines = [f"v {x:.9g} {y:.9g} {z:.9g}" for x, y, z in mesh.vertices]
    lines += [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in mesh.faces]
    return "\n".join(lines) + "\n"


def _coacd(mesh: TriMesh, cfg: DecomposeConfig, path: Path) -> list[TriMesh]:
    try:
        import coacd
    except ImportError as err:
        raise DemoError(
            f"{path}: convex pieces need CoACD: pip install 'unibyd[coacd]' (or pass no decomposition and let "
            "MuJoCo collide the mesh's convex hull)"
        ) from err
    coacd.set_log_level("error")
    parts = coacd.run_coacd(
        coacd.Mesh(mesh.vertices, mesh.faces.astype(np.int32)),
        threshold=cfg.threshold,
        max_convex_hull=cfg.max_pieces,
        seed=cfg.seed,
    )
    return [TriMesh(np.asarray(v, dtype=np.float64), np.asarray(f, dtype=np.int64)) for v, f in parts]


def _cache_dir() -> Path:
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "unibyd" / "convex"
