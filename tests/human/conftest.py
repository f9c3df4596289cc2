"""Fixtures of the human-demonstration tests: the real GRAB files of ../shared (skipped without)."""

from __future__ import annotations

from pathlib import Path

import pytest

from unibyd.human.demo import HumanDemo, load_demo


@pytest.fixture(scope="session")
def grab_dir(shared: Path) -> Path:
    path = shared / "data" / "grab_s1"
    if not path.is_dir():
        pytest.skip("no GRAB demonstrations in the shared data")
    return path


@pytest.fixture(scope="session")
def object_dirs(shared: Path) -> list[Path]:
    return [shared / "assets" / "objects"]


@pytest.fixture(scope="session")
def grab(grab_dir: Path):
    """Load a GRAB sequence by name, e.g. `grab("apple_lift")`."""

    def load(name: str) -> HumanDemo:
        return load_demo(grab_dir / f"{name}.npz")

    return load
