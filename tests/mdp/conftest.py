"""Tasks for the MDP tests: synthetic demonstrations retargeted to built-in hands (no files needed),
and a parked-hand expert for any hand (observation and action layouts)."""

from __future__ import annotations

import numpy as np
import pytest

from unibyd.hands.load import load_hand
from unibyd.hands.spec import HandModel
from unibyd.human.objects import ObjectGeometry, ObjectShape
from unibyd.mdp.task import Task
from unibyd.retarget.expert import ExpertHand, ExpertTrajectory
from unibyd.sim.table import Table

BOX = ObjectShape(ObjectGeometry(name="box", kind="box", size=(0.02, 0.02, 0.02)))


def synthetic_task(demo_name: str, hand: str, fps: float = 30.0) -> Task:
    """The synthetic demo `demo_name` (seed 0) retargeted to the built-in `hand` (pair for two hands)."""
    from unibyd.human.prepare import prepare_demo
    from unibyd.human.synth import synthesize
    from unibyd.retarget.pipeline import RetargetConfig, retarget_demo
    from unibyd.sim.table import table_of

    demo = synthesize(demo_name, seed=0)
    hands = {side: load_hand(hand if side == "right" else f"{hand}_left") for side in demo.sides}
    cfg = RetargetConfig(fps=fps)
    expert, _ = retarget_demo(demo, hands, cfg)
    prepared = prepare_demo(demo, fps=fps, side=demo.sides[0] if len(demo.sides) == 1 else None)
    shape = prepared.shape()
    return Task.build(f"{demo_name}_{hand}", hands, expert, shape, table_of(prepared, shape))


@pytest.fixture(scope="session")
def lift_gripper() -> Task:
    return synthetic_task("lift", "parallel_gripper")


@pytest.fixture(scope="session")
def pour_three() -> Task:
    return synthetic_task("pour", "three_finger")


@pytest.fixture(scope="session")
def handover_gripper() -> Task:
    # (three_finger's mirrored left wrist jumps 2.6 rad in one frame of this demo: a retargeting
    # artefact, Euler-angle branch switch, that no controller follows; see issue 4)
    return synthetic_task("handover_r2l", "parallel_gripper")


def parked_expert(hands: dict[str, HandModel], steps: int = 12, fps: float = 60.0) -> ExpertTrajectory:
    """Each hand parked at its home pose 0.4 m beside a box resting at the origin."""
    t = np.arange(steps) / fps
    ehs = []
    for k, (side, hand) in enumerate(hands.items()):
        q = np.tile(hand.home_qpos(), (steps, 1))
        q[:, 0] = 0.4 if k == 0 else -0.4
        nf = len(hand.fingertip_roles)
        ehs.append(
            ExpertHand(
                side,
                hand.name,
                hand.name,
                q[:, :3],
                np.tile([1.0, 0, 0, 0], (steps, 1)),
                q,
                np.tile(hand.ctrl_for(q[0]), (steps, 1)),
                np.zeros((steps, nf, 3)),
                np.zeros((steps, nf, 3)),
                np.zeros((steps, nf), bool),
                np.ones((steps, nf)),
                tuple(hand.fingertip_roles),
            )
        )
    pos = np.tile([0.0, 0.0, 0.02], (steps, 1))
    return ExpertTrajectory(
        fps, t, tuple(ehs), pos, np.tile([1.0, 0, 0, 0], (steps, 1)), np.zeros((steps, 3)), np.zeros((steps, 3))
    )


def parked_task(hands: dict[str, HandModel]) -> Task:
    return Task.build("parked", hands, parked_expert(hands), BOX, Table(0.0, 0.0, 0.0, 0.3, 0.3))


from tests.human.conftest import grab, grab_dir, object_dirs  # noqa: E402,F401
from tests.retarget.conftest import hand_sources, shared_hand  # noqa: E402,F401


@pytest.fixture(scope="session")
def grab_shadow_lift(grab, shared_hand, object_dirs) -> Task:  # noqa: F811  (fixtures)
    """GRAB `cubesmall_lift` retargeted to the Shadow hand (needs ../shared)."""
    from unibyd.human.prepare import prepare_demo
    from unibyd.retarget.pipeline import RetargetConfig, retarget_demo
    from unibyd.sim.table import table_of

    demo, hand = grab("cubesmall_lift"), shared_hand("shadow")
    expert, _ = retarget_demo(demo, {"right": hand}, RetargetConfig(), object_dirs)
    prepared = prepare_demo(demo, fps=60.0, side="right", object_dirs=object_dirs)
    shape = prepared.shape(object_dirs)
    return Task.build("cubesmall_lift/shadow", {"right": hand}, expert, shape, table_of(prepared, shape))


@pytest.fixture(scope="session")
def grab_barrett_lift(grab, shared_hand, object_dirs) -> Task:  # noqa: F811  (fixtures)
    """GRAB `cubesmall_lift` retargeted to the Barrett hand at 30 Hz, the benchmark's rate (needs ../shared)."""
    from unibyd.human.prepare import prepare_demo
    from unibyd.retarget.pipeline import RetargetConfig, retarget_demo
    from unibyd.sim.table import table_of

    demo, hand = grab("cubesmall_lift"), shared_hand("barrett")
    expert, _ = retarget_demo(demo, {"right": hand}, RetargetConfig(fps=30.0), object_dirs)
    prepared = prepare_demo(demo, fps=30.0, side="right", object_dirs=object_dirs)
    shape = prepared.shape(object_dirs)
    return Task.build("cubesmall_lift/barrett", {"right": hand}, expert, shape, table_of(prepared, shape))
