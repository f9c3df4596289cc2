"""MJCF files (with and without their own actuators) and Menagerie names through a local root."""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np
import pytest

from tests.hands.checks import check_holds_pose, keypoints_at
from unibyd.errors import HandError
from unibyd.hands import builtin
from unibyd.hands.load import load_hand


def _write_builtin(path: Path, base: str, with_actuators: bool) -> None:
    spec = builtin.build_spec(base)
    if with_actuators:
        for joint in spec.joints:
            act = spec.add_actuator(name=f"motor_{joint.name}", target=joint.name, trntype=mujoco.mjtTrn.mjTRN_JOINT)
            act.set_to_position(kp=3.0, dampratio=1.0)
    path.write_text(spec.to_xml())


def test_mjcf_without_actuators_equals_builtin(tmp_path: Path) -> None:
    _write_builtin(tmp_path / "hand.xml", "five_finger_underactuated", with_actuators=False)
    from_file, built = load_hand(str(tmp_path / "hand.xml")), load_hand("five_finger_underactuated")
    assert list(from_file.morphology.descriptor) == list(built.morphology.descriptor)
    kf, kb = keypoints_at(from_file), keypoints_at(built)
    for k in kb:
        np.testing.assert_allclose(kf[k], kb[k], atol=1e-9)


def test_mjcf_own_actuators_define_dof(tmp_path: Path) -> None:
    """A model that brings actuators keeps them: D_h counts the finger joints they drive."""
    _write_builtin(tmp_path / "hand.xml", "three_finger", with_actuators=True)
    hand = load_hand(str(tmp_path / "hand.xml"))
    assert hand.morphology.dof == 11  # every joint got a motor, the mimic follower too
    names = [hand.model.actuator(a).name for a in range(hand.model.nu)]
    assert sum(n.startswith("motor_") for n in names) == 11
    assert sum(n.startswith("act_wrist") for n in names) == 6
    check_holds_pose(hand)


def test_mjcf_malformed(tmp_path: Path) -> None:
    (tmp_path / "bad.xml").write_text("<mujoco><worldbody><body>")
    with pytest.raises(HandError, match="cannot read MJCF"):
        load_hand(str(tmp_path / "bad.xml"))


def test_menagerie_name_through_local_root(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """`menagerie:NAME/ENTRY` resolves through MENAGERIE_ROOT (no network); side from the entry."""
    model_dir = tmp_path / "wonik_allegro"
    model_dir.mkdir()
    _write_builtin(model_dir / "left_hand.xml", "five_finger_dexterous", with_actuators=False)
    monkeypatch.setenv("MENAGERIE_ROOT", str(tmp_path))
    hand = load_hand("menagerie:wonik_allegro/left_hand")
    assert hand.side == "left"
    assert [int(x) for x in hand.morphology.descriptor] == [5, 20, 20]


def test_menagerie_unknown_name(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    monkeypatch.setenv("MENAGERIE_ROOT", str(tmp_path))
    with pytest.raises(HandError, match="menagerie hand"):
        load_hand("menagerie:no_such_robot")


def test_menagerie_offline_says_how_to_point_at_a_checkout(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    """A download that cannot happen (no network: here an address that refuses at once) names
    MENAGERIE_ROOT, not a bare `urlopen error`."""
    monkeypatch.delenv("MENAGERIE_ROOT", raising=False)
    monkeypatch.setenv("MENAGERIE_CACHE_DIR", str(tmp_path / "cache"))
    monkeypatch.setenv("MENAGERIE_BASE_URL", "http://127.0.0.1:9")
    with pytest.raises(HandError, match=r"could not be downloaded .*point MENAGERIE_ROOT at a local checkout"):
        load_hand("menagerie:shadow_hand")
