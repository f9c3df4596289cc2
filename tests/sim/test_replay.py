"""Physics replay of an expert: full support tracks the object, none lets it go; GRAB grasps hold."""

from __future__ import annotations

import numpy as np
import pytest

from unibyd.hands.spec import HandModel
from unibyd.human.objects import ObjectShape
from unibyd.retarget.expert import ExpertHand, ExpertTrajectory
from unibyd.sim.physics import PhysicsConfig
from unibyd.sim.replay import replay
from unibyd.sim.scene import build_scene
from unibyd.sim.table import Table


def _floating_expert(hand: HandModel, steps: int = 90, fps: float = 60.0) -> ExpertTrajectory:
    """The hand parked 0.5 m away; the box lifted 10 cm off the table and carried 10 cm sideways."""
    t = np.arange(steps) / fps
    s = np.clip(t / t[-1], 0, 1)
    obj_pos = np.stack([0.1 * s, np.zeros_like(s), 0.02 + 0.1 * np.sin(np.pi * s)], axis=1)
    qpos = np.tile(hand.home_qpos(), (steps, 1))
    qpos[:, 0] = 0.5
    zeros = np.zeros((steps, 2, 3))
    eh = ExpertHand(
        "right", hand.name, hand.name, qpos[:, :3], np.tile([1.0, 0, 0, 0], (steps, 1)), qpos,
        np.tile(hand.ctrl_for(qpos[0]), (steps, 1)), zeros, zeros, np.zeros((steps, 2), bool), np.ones((steps, 2)),
        tuple(hand.fingertip_roles),
    )  # fmt: skip
    return ExpertTrajectory(
        fps,
        t,
        (eh,),
        obj_pos,
        np.tile([1.0, 0, 0, 0], (steps, 1)),
        np.gradient(obj_pos, t, axis=0),
        np.zeros((steps, 3)),
    )


def test_full_support_follows_the_demo_and_none_is_the_retarget_baseline(gripper: HandModel, box: ObjectShape) -> None:
    expert = _floating_expert(gripper)
    scene = build_scene({"right": gripper}, box, Table(0, 0, 0, 0.3, 0.3), expert.obj_pos[0], physics=PhysicsConfig())
    held = replay(scene, expert, beta=1.0)
    assert held.success and held.metrics.sr == 1.0
    assert held.pe.mean() < 0.01 and held.pe.max() < 0.02
    dropped = replay(scene, expert, beta=0.0)
    assert not dropped.success
    m = dropped.metrics
    assert (m.sr, m.pe_cm, m.oe_deg) == (0.0, 3.0, pytest.approx(30.0))
    assert dropped.obj_pos[:, 2].max() < 0.03  # nothing lifts the box


def test_replay_refuses_a_mismatched_rate(gripper: HandModel, box: ObjectShape) -> None:
    expert = _floating_expert(gripper, fps=30.0)
    scene = build_scene({"right": gripper}, box, None, expert.obj_pos[0], physics=PhysicsConfig())
    with pytest.raises(ValueError, match=r"60\.0 Hz but the expert at 30\.0 Hz"):
        replay(scene, expert)


@pytest.fixture(scope="module")
def shadow_cube(grab, shared_hand, object_dirs):
    from unibyd.human.prepare import prepare_demo
    from unibyd.retarget.pipeline import RetargetConfig, retarget_demo

    demo = grab("cubesmall_lift")
    hand = shared_hand("shadow")
    expert, _ = retarget_demo(demo, {"right": hand}, RetargetConfig(), object_dirs)
    prepared = prepare_demo(demo, fps=60.0, side="right", object_dirs=object_dirs)
    return hand, expert, prepared, prepared.shape(object_dirs)


def test_grab_grasps_hold_five_seconds_without_support(shadow_cube) -> None:
    from unibyd.sim.hold import hold

    hand, expert, _, shape = shadow_cube
    result = hold({"right": hand}, shape, expert, PhysicsConfig())
    assert result.held().sum() >= len(result.frames) // 2  # measured: 6 of 8 lifted grasps, under 5 mm
    assert np.median(result.max_slip_m) < 0.005


def test_grab_replay_with_full_support_tracks_within_a_centimetre(shadow_cube) -> None:
    from unibyd.sim.table import table_of

    hand, expert, prepared, shape = shadow_cube
    scene = build_scene({"right": hand}, shape, table_of(prepared, shape), expert.obj_pos[0], physics=PhysicsConfig())
    result = replay(scene, expert, beta=1.0, shape=shape)
    assert result.pe.mean() < 0.01 and result.diverged_at is None
