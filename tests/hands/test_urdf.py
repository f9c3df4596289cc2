"""URDF hands from ../shared: morphology ground truth, physics, mirror vs. the shipped left hand,
hands nobody tuned the analysis to (renamed links, reordered fingers), and bad input."""

from __future__ import annotations

import re
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

from tests.hands.checks import check_holds_pose, check_tracks_targets, keypoints_at
from tests.hands.expectations import SHARED_HANDS, SHARED_THUMB_LINK
from unibyd.errors import HandError
from unibyd.hands.load import load_hand
from unibyd.hands.morphology import ROLES, random_qpos


@pytest.mark.parametrize("rel", list(SHARED_HANDS))
def test_shared_hand_morphology(shared_hands: Path, rel: str) -> None:
    n_finger, dof, n_body, roles = SHARED_HANDS[rel]
    hand = load_hand(str(shared_hands / rel))
    morph = hand.morphology
    assert (morph.n_fingers, morph.dof, morph.n_bodies) == (n_finger, dof, n_body)
    assert tuple(f.role for f in morph.fingers) == roles
    assert hand.side == ("left" if "left" in rel else "right")
    if rel in SHARED_THUMB_LINK:
        assert morph.finger("thumb").tip.body == SHARED_THUMB_LINK[rel]


def test_glb_visuals_dropped_collisions_kept(shared_hands: Path) -> None:
    hand = load_hand(str(shared_hands / "panda_gripper/panda_gripper_glb.urdf"))
    assert any(v.endswith(".glb") for v in hand.dropped_visuals)
    m = hand.model
    assert sum(1 for g in range(m.ngeom) if m.geom_contype[g]) == 10  # 2 palm + 4 per jaw


def test_shadow_wrist_joints_are_locked(shared_hands: Path) -> None:
    hand = load_hand(str(shared_hands / "shadow_hand/shadow_hand_right.urdf"))
    assert hand.locked_joints == ("WRJ2", "WRJ1")
    assert hand.morphology.palm == "palm"
    names = {hand.model.joint(j).name for j in range(hand.model.njnt)}
    assert not names & {"WRJ1", "WRJ2"}


def test_inspire_mimic_becomes_equality(shared_hands: Path) -> None:
    hand = load_hand(str(shared_hands / "inspire_hand/inspire_hand_right.urdf"))
    mimic = {m.follower: m for m in hand.morphology.mimic}
    assert len(mimic) == 6
    assert mimic["index_intermediate_joint"].leader == "index_proximal_joint"
    assert mimic["index_intermediate_joint"].polycoef[:2] == pytest.approx((-0.04545, 1.06399))
    assert "index_intermediate_joint" not in hand.morphology.actuated_joints


@pytest.mark.parametrize("rel", [r for r in SHARED_HANDS if "left" not in r])
def test_shared_hand_holds_pose(shared_hands: Path, rel: str) -> None:
    check_holds_pose(load_hand(str(shared_hands / rel)))


@pytest.mark.parametrize("rel", [r for r in SHARED_HANDS if "left" not in r])
def test_shared_hand_tracks_targets(shared_hands: Path, rel: str) -> None:
    check_tracks_targets(load_hand(str(shared_hands / rel)))


@pytest.mark.parametrize("hand_dir", ["allegro_hand", "inspire_hand"])
def test_mirrored_right_matches_shipped_left(shared_hands: Path, hand_dir: str) -> None:
    """Our mirror of the right URDF puts every finger joint where the vendor's left URDF has it, for
    the same joint angles (so joint sign conventions are mirrored too).

    The vendors' left thumbs are not exact mirrors: Allegro's joint_13 origin keeps y = +0.005 m in
    both files (a mirror negates it), Inspire's thumb differs similarly; their thumbs beyond the base
    joint are within 1.5 cm of our exact mirror, everything else within 0.1 mm. Allegro's left
    finger abduction joints keep the right hand's sign (not mirrored), so those are held at zero.
    """
    right = load_hand(str(shared_hands / hand_dir / f"{hand_dir}_right.urdf"), mirror=True)
    left = load_hand(str(shared_hands / hand_dir / f"{hand_dir}_left.urdf"))
    assert right.side == "left"
    assert [f.role for f in right.morphology.fingers] == [f.role for f in left.morphology.fingers]
    rng = np.random.default_rng(0)
    mr, ml = right.model, left.model
    for q in (np.zeros(mr.nq), random_qpos(mr, rng), random_qpos(mr, rng)):
        for f in right.morphology.fingers:  # Allegro's left abduction joints turn the unmirrored way
            if f.role != "thumb":
                q[mr.jnt_qposadr[mr.joint(f.joints[0]).id]] = 0.0
        q_left = np.zeros(ml.nq)  # the same angle on the joint of the same role and rank
        for f in right.morphology.fingers:
            for jr, jl in zip(f.joints, left.morphology.finger(f.role).joints, strict=True):
                q_left[ml.jnt_qposadr[ml.joint(jl).id]] = q[mr.jnt_qposadr[mr.joint(jr).id]]
        kr, kl = keypoints_at(right, q), keypoints_at(left, q_left)
        assert kr.keys() == kl.keys()
        for k in kl:
            thumb_beyond_base = k.startswith(("kp_thumb_", "tip_thumb")) and k != "kp_thumb_0"
            tol = 0.015 if thumb_beyond_base else 1e-4
            np.testing.assert_allclose(kr[k], kl[k], atol=tol, err_msg=k)


def _rename(urdf: Path, out: Path, reverse_fingers: bool) -> dict[str, str]:
    """Copy `urdf` with every link and joint renamed to l<k>/j<k> (no semantic names left), the
    fingers optionally listed in reverse order; returns old -> new link names."""
    tree = ET.parse(urdf)
    robot = tree.getroot()
    links = [el.get("name", "") for el in robot.iter("link")]
    joints = [el.get("name", "") for el in robot.iter("joint")]
    mapping = {n: f"l{i}" for i, n in enumerate(links)}
    jmap = {n: f"j{i}" for i, n in enumerate(joints)}
    for el in robot.iter("link"):
        el.set("name", mapping[el.get("name", "")])
    for el in robot.iter("joint"):
        el.set("name", jmap[el.get("name", "")])
        for tag in ("parent", "child"):
            sub = el.find(tag)
            if sub is not None:
                sub.set("link", mapping[sub.get("link", "")])
        mimic = el.find("mimic")
        if mimic is not None:
            mimic.set("joint", jmap[mimic.get("joint", "")])
    if reverse_fingers:
        joints_el = [el for el in robot if el.tag == "joint"]
        for el in joints_el:
            robot.remove(el)
        for el in reversed(joints_el):
            robot.append(el)
    for mesh in robot.iter("mesh"):
        mesh.set("filename", str((urdf.parent / mesh.get("filename", "")).resolve()))
    tree.write(out)
    return mapping


@pytest.mark.parametrize("rel", ["inspire_hand/inspire_hand_right.urdf", "shadow_hand/shadow_hand_right.urdf"])
def test_renamed_reordered_hand_gets_same_morphology(shared_hands: Path, tmp_path: Path, rel: str) -> None:
    """Geometry alone (no names) finds the same fingers, fingertips and roles as the names do."""
    original = load_hand(str(shared_hands / rel))
    mapping = _rename(shared_hands / rel, tmp_path / "anon.urdf", reverse_fingers=True)
    anon = load_hand(str(tmp_path / "anon.urdf"))
    assert [int(x) for x in anon.morphology.descriptor] == [int(x) for x in original.morphology.descriptor]
    assert all(f.role_source == "geometry" for f in anon.morphology.fingers)
    for f in original.morphology.fingers:
        g = anon.morphology.finger(f.role)
        assert g.tip.body == mapping[f.tip.body], f.role
        np.testing.assert_allclose(g.tip.local_pos, f.tip.local_pos, atol=1e-6)


def test_a_hand_written_here_with_opaque_names(tmp_path: Path) -> None:
    """A 4-finger claw (names say nothing): the short finger on the other side opposes the three."""
    links, joints = (
        ['<link name="base"><collision><geometry><box size="0.08 0.02 0.03"/></geometry></collision></link>'],
        [],
    )
    fingers = {"q": (0.03, 0.0, 1), "w": (0.0, 0.0, 1), "e": (-0.03, 0.0, 1), "r": (0.0, -0.04, -1)}
    for name, (x, y, sign) in fingers.items():
        parent = "base"
        for k, length in enumerate((0.05, 0.04)):
            link = f"{name}{k}"
            links.append(
                f'<link name="{link}"><inertial><mass value="0.02"/><inertia ixx="1e-5" iyy="1e-5" izz="1e-6" ixy="0" ixz="0" iyz="0"/></inertial>'
                f'<collision><origin xyz="0 0 {length / 2}"/><geometry><cylinder radius="0.008" length="{length}"/></geometry></collision></link>'
            )
            origin = f"{x} {y} 0.015" if k == 0 else f"0 0 {0.05}"
            joints.append(
                f'<joint name="{link}j" type="revolute"><parent link="{parent}"/><child link="{link}"/>'
                f'<origin xyz="{origin}"/><axis xyz="{sign} 0 0"/><limit lower="0" upper="1.5" effort="1" velocity="1"/></joint>'
            )
            parent = link
    (tmp_path / "claw.urdf").write_text(f'<robot name="claw">{"".join(links)}{"".join(joints)}</robot>')
    hand = load_hand(str(tmp_path / "claw.urdf"))
    assert [int(x) for x in hand.morphology.descriptor] == [4, 8, 8]
    assert hand.morphology.finger("thumb").tip.body == "r1"
    order = [hand.morphology.finger(r).tip.body for r in ROLES[1:4]]
    assert order in (["q1", "w1", "e1"], ["e1", "w1", "q1"])
    tip = hand.morphology.finger("thumb").tip
    assert tip.local_pos == pytest.approx((0.0, 0.0, 0.04), abs=1e-3)  # far end of the 4 cm link


# ------------------------------------------------------------------------ bad input


def test_missing_file() -> None:
    with pytest.raises(HandError, match="not found"):
        load_hand("/nonexistent/hand.urdf")


def test_malformed_xml(tmp_path: Path) -> None:
    (tmp_path / "bad.urdf").write_text("<robot name='x'><link name='a'>")
    with pytest.raises(HandError, match="malformed URDF"):
        load_hand(str(tmp_path / "bad.urdf"))


def test_no_joints(tmp_path: Path) -> None:
    (tmp_path / "rock.urdf").write_text(
        '<robot name="rock"><link name="a"><collision><geometry><box size=".1 .1 .1"/></geometry></collision></link></robot>'
    )
    with pytest.raises(HandError, match="no joints"):
        load_hand(str(tmp_path / "rock.urdf"))


def test_no_fingertip_geometry(tmp_path: Path) -> None:
    text = (
        '<robot name="ghost"><link name="base"><collision><geometry><box size=".05 .05 .02"/></geometry></collision></link>'
        '<link name="f"><inertial><mass value="0.01"/><inertia ixx="1e-6" iyy="1e-6" izz="1e-6" ixy="0" ixz="0" iyz="0"/></inertial></link>'
        '<joint name="j" type="revolute"><parent link="base"/><child link="f"/><axis xyz="1 0 0"/>'
        '<limit lower="0" upper="1" effort="1" velocity="1"/></joint></robot>'
    )
    (tmp_path / "ghost.urdf").write_text(text)
    with pytest.raises(HandError, match="no collision geometry"):
        load_hand(str(tmp_path / "ghost.urdf"))


def test_missing_collision_mesh(shared_hands: Path, tmp_path: Path) -> None:
    text = (shared_hands / "barrett_hand/bhand_model.urdf").read_text()
    text = re.sub(r'filename="meshes/collision/', 'filename="/nowhere/', text)
    (tmp_path / "b.urdf").write_text(text)
    with pytest.raises(HandError, match=r"collision mesh .* is missing"):
        load_hand(str(tmp_path / "b.urdf"))


def test_unknown_builtin_lists_known() -> None:
    with pytest.raises(HandError, match="three_finger") as err:
        load_hand("three_fingr")
    assert "Did you mean" in str(err.value)
