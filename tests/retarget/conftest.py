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


def nudged(p, rot, q, i: int, eps: float):
    """(p, rot, q) with tangent coordinate `i` of `(dp (3), dw (3), dq (V))` moved by `eps` (the
    kinematics' Jacobian convention: `dw` a world-frame rotation applied on the left), for finite
    differences."""
    import torch

    from unibyd.retarget.kinematics import exp_so3

    dp, drot, dq = p.clone(), rot.clone(), q.clone()
    if i < 3:
        dp[0, i] += eps
    elif i < 6:
        w = torch.zeros(1, 3, dtype=rot.dtype)
        w[0, i - 3] = eps
        drot = exp_so3(w) @ rot
    else:
        dq[0, i - 6] += eps
    return dp, drot, dq


def gripper_at_home():
    """The built-in gripper at its home pose: (hand, kinematics, mapping, keypoint site ids, their
    positions (K, 3), collision points' bodies and local positions, its first jaw's body id, that
    jaw's collision points in the world (P, 3))."""
    import mujoco

    from unibyd.retarget.contact import hand_surface_points
    from unibyd.retarget.kinematics import HandKinematics
    from unibyd.retarget.mapping import default_mapping

    h = hand("parallel_gripper")
    m, kin = h.model, HandKinematics(h)
    mapping = default_mapping(h)
    sid = [m.site(lk.site).id for lk in mapping.links]
    d = mujoco.MjData(m)
    mujoco.mj_kinematics(m, d)
    body, local = hand_surface_points(h)
    jaw = m.body(h.morphology.fingers[0].tip.body).id
    pts = d.xpos[jaw] + local[body == jaw] @ d.xmat[jaw].reshape(3, 3).T
    return h, kin, mapping, sid, d.site_xpos[sid].copy(), body, local, jaw, pts
