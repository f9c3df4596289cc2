"""Mimic couplings (four-bar linkages) stay rigid under the loads of a grasp."""

from __future__ import annotations

import mujoco
import pytest

from tests.conftest import shared_dir
from unibyd.hands.build import HandBuildConfig
from unibyd.hands.load import load_hand
from unibyd.hands.spec import HandModel


def _sources() -> list[str]:
    root = shared_dir()
    shared = [str(root / "assets/hands/inspire_hand/inspire_hand_right.urdf")] if root else []
    return ["five_finger_underactuated", *shared]


def _worst_violation(hand: HandModel, load: float = 2.0, steps: int = 480) -> tuple[float, float]:
    """Hold the home pose, push each fingertip link with `load` [N] (world +z, gravity off) for `steps`
    steps of 1/240 s; the largest |q_follower - coupling(q_leader)| [rad] and the largest excursion
    of a coupled joint beyond its range [rad]."""
    m = hand.model
    m.opt.timestep, m.opt.gravity[:] = 1 / 240, 0.0
    d = mujoco.MjData(m)
    coupling = worst_range = 0.0
    for finger in hand.morphology.fingers:
        mujoco.mj_resetData(m, d)
        mujoco.mj_forward(m, d)
        d.ctrl[:] = d.actuator_length  # the servos hold the home pose
        body = m.body(finger.tip.body).id
        for _ in range(steps):
            d.xfrc_applied[body, :3] = [0.0, 0.0, load]
            mujoco.mj_step(m, d)
        for mj in hand.morphology.mimic:
            follower, leader = m.joint(mj.follower).id, m.joint(mj.leader).id
            ql, qf = d.qpos[m.jnt_qposadr[leader]], d.qpos[m.jnt_qposadr[follower]]
            coupling = max(coupling, abs(float(qf) - sum(c * float(ql) ** k for k, c in enumerate(mj.polycoef))))
            lo, hi = m.jnt_range[follower]
            worst_range = max(worst_range, float(lo - qf), float(qf - hi))
    return coupling, worst_range


@pytest.mark.parametrize("source", _sources())
def test_couplings_hold_under_fingertip_loads(source: str) -> None:
    hand = load_hand(source)
    assert hand.morphology.mimic, "a hand with mimic joints"
    coupling, outside = _worst_violation(hand)
    assert coupling < 0.02, f"{hand.name}: a coupled joint is {coupling:.3f} rad off its coupling"
    assert outside < 0.02, f"{hand.name}: a coupled joint is {outside:.3f} rad beyond its range"


def test_mujoco_default_couplings_are_what_this_fixes() -> None:
    """The control: with MuJoCo's default constraint softness the Inspire couplings give way."""
    root = shared_dir()
    if root is None:
        pytest.skip("needs ../shared")
    hand = load_hand(
        str(root / "assets/hands/inspire_hand/inspire_hand_right.urdf"), config=HandBuildConfig(coupling_solimp=None)
    )
    coupling, _ = _worst_violation(hand)
    assert coupling > 0.2  # measured 0.44 rad
