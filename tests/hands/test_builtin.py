"""Built-in procedural hands: morphology, physics, mirror symmetry, realistic specs."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from tests.hands.checks import check_holds_pose, check_tracks_targets, keypoints_at
from tests.hands.expectations import BUILTIN
from unibyd.hands import builtin
from unibyd.hands.build import HandBuildConfig
from unibyd.hands.load import load_hand
from unibyd.hands.morphology import ROLES, random_qpos

ALL = [f"{b}_{s}" for b in BUILTIN for s in ("right", "left")]


@pytest.mark.parametrize("name", ALL)
def test_descriptor_and_roles(name: str) -> None:
    hand = load_hand(name)
    base, side = builtin.split_name(name)
    assert hand.side == side
    assert [int(x) for x in hand.morphology.descriptor] == list(BUILTIN[base])
    roles = [f.role for f in hand.morphology.fingers]
    assert roles == list(ROLES[: len(roles)])
    assert hand.model.nu == 6 + hand.morphology.dof


@pytest.mark.parametrize("name", ALL)
def test_holds_pose_under_gravity(name: str) -> None:
    check_holds_pose(load_hand(name))


@pytest.mark.parametrize("name", ALL)
def test_tracks_joint_targets_and_mimic(name: str) -> None:
    check_tracks_targets(load_hand(name))


@pytest.mark.parametrize("base", list(BUILTIN))
def test_left_is_mirror_of_right(base: str) -> None:
    """For the same joint angles every keypoint of the left hand is the right one with y negated."""
    right, left = load_hand(f"{base}_right"), load_hand(f"{base}_left")
    rng = np.random.default_rng(3)
    for _ in range(4):
        q = random_qpos(right.model, rng)
        kr, kl = keypoints_at(right, q), keypoints_at(left, q)
        assert kr.keys() == kl.keys()
        for name, p in kr.items():
            np.testing.assert_allclose(kl[name], p * np.array([1, -1, 1]), atol=1e-9, err_msg=name)


def test_mirror_flips_mesh_free_geometry_and_keeps_mass() -> None:
    right, left = load_hand("five_finger_dexterous_right"), load_hand("five_finger_dexterous_left")
    assert right.model.body_subtreemass[1] == pytest.approx(left.model.body_subtreemass[1])
    # the thumb sits on +y for the right hand, -y for the left
    assert keypoints_at(right)["tip_thumb"][1] > 0.02
    assert keypoints_at(left)["tip_thumb"][1] < -0.02


def test_wrist_sag_without_gravity_compensation_matches_servo_stiffness() -> None:
    """Position servo of bandwidth f holding mass m under gravity sags by g / (2 pi f)^2."""
    cfg = HandBuildConfig(gravity_compensation=False, wrist_bandwidth_hz=10.0)
    hand = load_hand("three_finger", config=cfg)
    data = hand.make_data()
    for _ in range(1500):
        mujoco.mj_step(hand.model, data)
    sag = -data.qpos[hand.wrist_qpos_adr[2]]
    expected = 9.81 / (2 * np.pi * 10.0) ** 2
    assert sag == pytest.approx(expected, rel=0.03)


def test_finger_gains_follow_effort_rule() -> None:
    """kp = effort / hold error; armature keeps omega * dt <= 0.3 (hand-computed for one joint)."""
    cfg = HandBuildConfig()
    hand = load_hand("five_finger_dexterous", config=cfg)
    m = hand.model
    act = m.actuator("act_index_proximal_joint")
    assert act.gainprm[0] == pytest.approx(2.0 / 0.2)  # effort 2 N m, hold error 0.2 rad
    assert act.forcerange[1] == pytest.approx(2.0)
    dof = m.jnt_dofadr[m.joint("index_proximal_joint").id]
    data = hand.make_data()
    mass = np.zeros((m.nv, m.nv))
    mujoco.mj_fullM(m, data, mass)
    omega = np.sqrt(act.gainprm[0] / mass[dof, dof])
    assert omega * m.opt.timestep <= 0.3 + 1e-9


def test_realistic_sizes_and_masses() -> None:
    gripper = load_hand("parallel_gripper")
    assert 0.6 < gripper.model.body_subtreemass[1] < 1.0  # Franka hand: 0.73 kg + jaws
    stroke = gripper.model.jnt_range[gripper.model.joint("jaw_a_joint").id]
    assert tuple(stroke) == (0.0, 0.04)
    dex = load_hand("five_finger_dexterous")
    tips = keypoints_at(dex)
    length = tips["tip_middle"][2] - dex.model.body("palm").pos[2]
    assert 0.17 < length < 0.23  # wrist to middle fingertip of an adult hand is about 0.19 m
    for name in ALL:
        assert 0.3 < load_hand(name).model.body_subtreemass[1] < 1.5
