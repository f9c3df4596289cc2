"""A small task scene: the built-in parallel gripper, a 4 cm box between its jaws, a table under it."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from unibyd.hands.load import load_hand
from unibyd.hands.spec import HandModel
from unibyd.human.objects import ObjectGeometry, ObjectShape
from unibyd.sim.physics import PhysicsConfig
from unibyd.sim.scene import Scene, build_scene
from unibyd.sim.state import FULLPHYSICS
from unibyd.sim.table import Table

BOX_HALF = 0.02


@pytest.fixture(scope="session")
def gripper() -> HandModel:
    return load_hand("parallel_gripper")


@pytest.fixture(scope="session")
def box() -> ObjectShape:
    return ObjectShape(ObjectGeometry(name="box", kind="box", size=(BOX_HALF,) * 3))


@pytest.fixture(scope="session")
def scene(gripper: HandModel, box: ObjectShape) -> Scene:
    return build_scene(
        {"right": gripper}, box, Table(0.0, 0.0, 0.0, 0.3, 0.3), (0.0, 0.0, BOX_HALF), physics=PhysicsConfig()
    )


def grip_state(scene: Scene, opening: float, lift: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """A full-physics state with the box between the jaws (each jaw `opening` [m] out), the hand
    (pointing down) `lift` [m] above the grasp, and the jaw position `opening` as qpos (hand order)."""
    model = scene.model
    data = mujoco.MjData(model)
    hand = scene.hands["right"]
    q = hand.home_qpos()
    q[3] = np.pi  # wrist_rx: fingers point down
    q[6:] = opening
    data.qpos[scene.hand_qpos["right"]] = q
    mujoco.mj_kinematics(model, data)
    tips = data.site_xpos[[model.site(f"right/tip_{r}").id for r in hand.fingertip_roles]]
    q[2] += BOX_HALF + lift - (tips[:, 2].mean() - 0.01)  # tips 1 cm below the box top
    data.qpos[scene.hand_qpos["right"]] = q
    a = scene.object_qpos
    data.qpos[a : a + 7] = [0.0, 0.0, BOX_HALF + lift, 1.0, 0.0, 0.0, 0.0]
    out = np.empty(mujoco.mj_stateSize(model, FULLPHYSICS))
    mujoco.mj_getState(model, data, out, FULLPHYSICS)
    return out, q


from tests.human.conftest import grab, grab_dir, object_dirs  # noqa: E402,F401  (GRAB fixtures)
from tests.retarget.conftest import shared_hand  # noqa: E402,F401
