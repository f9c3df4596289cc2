"""A hand whose ring and little fingers hang from a palm segment on its own joint (coupled to the
thumb's by a mimic): five fingers, not four (one "ring" finger with the segment and both chains)."""

from __future__ import annotations

from pathlib import Path

import pytest

from unibyd.hands.load import load_hand
from unibyd.hands.morphology import ROLES

INERTIA = '<inertial><mass value="0.02"/><inertia ixx="1e-5" iyy="1e-5" izz="1e-6" ixy="0" ixz="0" iyz="0"/></inertial>'


def _link(name: str, length: float) -> str:
    return (f'<link name="{name}">{INERTIA}<collision><origin xyz="0 0 {length / 2}"/><geometry>'
            f'<cylinder radius="0.008" length="{length}"/></geometry></collision></link>')  # fmt: skip


def _joint(name: str, parent: str, child: str, xyz: str, axis: str, mimic: str = "") -> str:
    return (f'<joint name="{name}" type="revolute"><parent link="{parent}"/><child link="{child}"/>'
            f'<origin xyz="{xyz}"/><axis xyz="{axis}"/><limit lower="0" upper="1.5" effort="1" velocity="1"/>'
            f"{mimic}</joint>")  # fmt: skip


def _write(tmp_path: Path, coupled: bool) -> Path:
    """Opaque names: `p` the palm; `a`-`c` three fingers on it, `t` a thumb opposing them, `s` a palm
    segment (its joint `sj` a mimic of the thumb's first joint when `coupled`) carrying `d` and `f`."""
    links = ['<link name="p"><collision><geometry><box size="0.12 0.02 0.03"/></geometry></collision></link>',
             f'<link name="s">{INERTIA}<collision><origin xyz="-0.015 0 0.005"/><geometry><box size="0.04 0.02 0.01"/>'
             "</geometry></collision></link>"]  # fmt: skip
    mimic = '<mimic joint="t0j" multiplier="0.5"/>' if coupled else ""
    joints = [_joint("sj", "p", "s", "-0.02 0 0.015", "1 0 0", mimic)]
    fingers = {"a": ("p", "0.03 0 0.015", 1), "b": ("p", "0.01 0 0.015", 1), "t": ("p", "0.0 -0.05 0.015", -1),
               "c": ("s", "0.01 0 0.01", 1), "d": ("s", "-0.01 0 0.01", 1)}  # fmt: skip
    for name, (parent, origin, sign) in fingers.items():
        for k, length in enumerate((0.05, 0.04)):
            link = f"{name}{k}"
            links.append(_link(link, length))
            joints.append(_joint(f"{link}j", parent, link, origin if k == 0 else "0 0 0.05", f"{sign} 0 0"))
            parent = link
    path = tmp_path / "arched.urdf"
    path.write_text(f'<robot name="arched">{"".join(links)}{"".join(joints)}</robot>')
    return path


@pytest.mark.parametrize("coupled", [True, False])
def test_fingers_below_a_jointed_palm_segment_are_fingers(tmp_path: Path, coupled: bool) -> None:
    morph = load_hand(str(_write(tmp_path, coupled))).morphology
    assert morph.n_fingers == 5 and sorted(f.role for f in morph.fingers) == sorted(ROLES)
    assert {f.tip.body for f in morph.fingers} == {"a1", "b1", "c1", "d1", "t1"}
    assert all(len(f.joints) == 2 for f in morph.fingers)  # the segment's joint belongs to none of them
    assert morph.palm_joints == ("sj",) and morph.finger("thumb").tip.body == "t1"
    # D_h: the 10 finger joints, and the segment's joint when it is driven on its own (no mimic)
    assert [int(x) for x in morph.descriptor] == [5, 10 if coupled else 11, 11]
    assert ("sj" in morph.actuated_joints) is not coupled
    order = [morph.finger(r).tip.body for r in ROLES[1:]]
    assert order in (["a1", "b1", "c1", "d1"], ["d1", "c1", "b1", "a1"])
