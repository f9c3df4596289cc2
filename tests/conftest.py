"""Shared fixtures: the `../shared` test data (found via UNIBYD_SHARED or ../shared; skipped without)."""

from __future__ import annotations

import os
import sys
from pathlib import Path

# before anything imports mujoco: offscreen rendering on a headless machine needs EGL
if sys.platform.startswith("linux") and not os.environ.get("DISPLAY"):
    os.environ.setdefault("MUJOCO_GL", "egl")

import pytest

REPO = Path(__file__).resolve().parents[1]


def shared_dir() -> Path | None:
    """The shared test-data folder, or None when this checkout has none."""
    env = os.environ.get("UNIBYD_SHARED")
    path = Path(env) if env else REPO.parent / "shared"
    return path if (path / "assets").is_dir() else None


@pytest.fixture(scope="session", autouse=True)
def _private_cache(tmp_path_factory: pytest.TempPathFactory) -> None:
    """Caches (expert trajectories, distance grids) go to a temporary folder, not the user's."""
    os.environ["XDG_CACHE_HOME"] = str(tmp_path_factory.mktemp("cache"))


@pytest.fixture(scope="session")
def shared() -> Path:
    path = shared_dir()
    if path is None:
        pytest.skip("shared test data not found (set UNIBYD_SHARED or put it at ../shared)")
    return path


@pytest.fixture(scope="session")
def shared_hands(shared: Path) -> Path:
    return shared / "assets" / "hands"
