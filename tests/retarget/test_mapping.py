"""The morphology-derived mapping and the paper's kinematic and DoF checks."""

from __future__ import annotations

import dataclasses

import pytest

from tests.retarget.conftest import hand, hand_sources
from unibyd.human.skeleton import KEYPOINT_NAMES
from unibyd.retarget.mapping import MappingError, check_dof, check_kinematic, default_mapping, mapping_from_json


@pytest.mark.parametrize("source", hand_sources())
def test_default_mapping_passes_its_checks(source: str) -> None:
    h = hand(source)
    mapping = default_mapping(h)
    assert check_kinematic(mapping, h).ok, check_kinematic(mapping, h).detail
    assert check_dof(mapping, h).ok, check_dof(mapping, h).detail
    tips = [mapping.links[i] for i in mapping.tips]
    assert len(tips) == h.morphology.n_fingers
    assert all(20 <= lk.weight <= 30 for lk in tips)
    assert all(1 <= lk.weight <= 5 for lk in mapping.links if lk.kind != "tip")


def test_gripper_follows_thumb_and_a_virtual_index_middle_finger() -> None:
    mapping = default_mapping(hand("parallel_gripper"))
    names = {lk.site: lk.human_name for lk in mapping.links if lk.kind == "tip"}
    assert names["tip_thumb"] == "thumb_tip"
    (other,) = [v for k, v in names.items() if k != "tip_thumb"]
    assert other == "index_tip+middle_tip"
    # jaws only slide: nothing maps their base-to-tip flexing joints
    assert all(lk.site.endswith("_0") or lk.kind != "link" for lk in mapping.links)


def test_five_finger_weights_favour_thumb_and_index() -> None:
    mapping = default_mapping(hand("five_finger_dexterous"))
    w = {lk.site: lk.weight for lk in mapping.links}
    assert w["tip_thumb"] == w["tip_index"] > w["tip_middle"] == w["tip_little"]


def test_kinematic_check_catches_broken_chain_order() -> None:
    h = hand("five_finger_dexterous")
    mapping = default_mapping(h)
    mcp, pip = KEYPOINT_NAMES.index("index_mcp"), KEYPOINT_NAMES.index("index_pip")
    links = list(mapping.links)
    # the distal index link onto the MCP, the proximal one onto the PIP: order reversed
    idx = [i for i, lk in enumerate(links) if lk.finger == "index" and lk.kind == "link"]
    links[idx[0]] = dataclasses.replace(links[idx[0]], human=(pip,))
    links[idx[-1]] = dataclasses.replace(links[idx[-1]], human=(mcp,))
    bad = dataclasses.replace(mapping, links=tuple(links))
    check = check_kinematic(bad, h)
    assert not check.ok and check.kind == "Kinematic" and "order broken on the index finger" in check.detail
    tip = dataclasses.replace(mapping, links=(dataclasses.replace(mapping.links[0], human=(mcp,)), *mapping.links[1:]))
    assert "not a human fingertip" in check_kinematic(tip, h).detail


def test_dof_check_rejects_a_flexing_joint_on_a_sliding_jaw() -> None:
    h = hand("parallel_gripper")
    text = '{"tip_thumb": "thumb_tip", "tip_index": "index_tip", "kp_index_0": "index_pip"}'
    check = check_dof(mapping_from_json(h, text), h)
    assert not check.ok and "only slides" in check.detail


def test_mapping_json_round_trip_and_errors() -> None:
    h = hand("three_finger")
    mapping = default_mapping(h)
    again = mapping_from_json(h, mapping.to_json())
    assert [(lk.site, lk.human, lk.weight) for lk in again.links] == [
        (lk.site, lk.human, lk.weight) for lk in mapping.links
    ]
    with pytest.raises(MappingError, match="unknown robot link"):
        mapping_from_json(h, '{"no_such_link": "thumb_tip"}')
    with pytest.raises(MappingError, match="unknown human keypoint"):
        mapping_from_json(h, '{"tip_thumb": "thumb_nail"}')
