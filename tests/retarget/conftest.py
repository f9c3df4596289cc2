"""Hands for the retargeting tests: every built-in hand, and the shared URDF hands when present."""

from __future__ import annotations

from pathlib import Path

import pytest

from tests.conftest import shared_dir
from tests.human.conftest import grab, grab_dir, object_dirs  # noqa: F401  (fixtures)
from unibyd.hands.load import load_hand
from unibyd.hands.spec import HandModel

BUILTIN = ["parallel_gripper", "three_finger", "five_finger_underactuated", "five_finger_dexterous"]
SHARED = {
    "panda": "panda_gripper/panda_gripper_glb.urdf",
    "barrett": "barrett_hand/bhand_model.urdf",
    "allegro": "allegro_hand/allegro_hand_right.urdf",
    "inspire": "inspire_hand/inspire_hand_right.urdf",
    "shadow": "shadow_hand/shadow_hand_right.urdf",
}


def hand_sources() -> list[str]:
    root = shared_dir()
    extra = [str(root / "assets" / "hands" / p) for p in SHARED.values()] if root else []
    return BUILTIN + extra


_CACHE: dict[str, HandModel] = {}


def hand(source: str) -> HandModel:
    if source not in _CACHE:
        _CACHE[source] = load_hand(source)
    return _CACHE[source]


@pytest.fixture(scope="session")
def shared_hand(shared: Path):
    def get(name: str):
        return hand(str(shared / "assets" / "hands" / SHARED[name]))

    return get
