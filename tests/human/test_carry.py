"""A power grasp holds: an object carried off the table in the hand, its fingertips never on it (a
handle, a palm grasp), is held; without the carry test the demo has nothing to imitate."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from unibyd.human.demo import HandTrack, HumanDemo
from unibyd.human.objects import ObjectGeometry
from unibyd.human.segment import ContactConfig, analyse_contacts, carried

FPS = 120.0


def _handle_carry(wobble: float = 0.0) -> HumanDemo:
    """A 6 x 6 x 10 cm box resting on the table for 0.5 s, then lifted 20 cm in 1 s and held up for
    0.5 s by a hand 8 cm beside it whose keypoints all stay 1.5-5 cm from its faces; `wobble` [m]:
    amplitude of a 4 Hz sway of the box in the hand (a box that slides in it is not carried)."""
    t = np.arange(int(2.0 * FPS)) / FPS
    lift = np.clip((t - 0.5) / 1.0, 0.0, 1.0)
    obj_pos = np.stack([np.zeros_like(t), np.zeros_like(t), 0.05 + 0.2 * lift], axis=1)
    sway = wobble * np.sin(2 * np.pi * 4.0 * t) * (lift > 0)
    wrist = obj_pos + np.stack([-0.08 + sway, np.zeros_like(t), np.zeros_like(t)], axis=1)
    # a fist between the wrist and the box: 21 keypoints 3-6.5 cm ahead of the wrist, fingertips last
    local = np.stack([np.linspace(0.0, 0.03, 21), np.linspace(-0.02, 0.02, 21), np.zeros(21)], axis=1)
    joints = wrist[:, None, :] + local[None]
    quat = np.tile([1.0, 0.0, 0.0, 0.0], (len(t), 1))
    hand = HandTrack("right", joints, wrist, quat)
    return HumanDemo((hand,), obj_pos, quat.copy(), ObjectGeometry("handle", "box", (0.03, 0.03, 0.05)), FPS)


def test_a_carried_object_is_held_without_fingertip_contact() -> None:
    demo = _handle_carry()
    by_tips = analyse_contacts(demo, config=ContactConfig(carry=False))
    assert not by_tips.contact["right"].any() and by_tips.window is None  # the fingertip test alone: nothing
    ana = analyse_contacts(demo)
    held = ana.held["right"]
    lifted = ana.height > ContactConfig().lifted_height
    assert held[lifted].mean() > 0.95 and not held[~lifted].any()  # held exactly while it is carried
    assert ana.window is not None and ana.window[0] < int(0.5 * FPS) + 12  # from the lift (+ margins)


def test_an_object_that_slides_in_the_hand_is_not_carried() -> None:
    """A 2 cm sway of the box against the wrist (about 0.5 m/s in its frame) is not a rigid grasp."""
    demo = _handle_carry(wobble=0.02)
    ana = analyse_contacts(demo)
    assert not carried(demo, "right", ana.height).any() and ana.window is None


def _held_while_lifted(demo: HumanDemo, object_dirs: list[Path], carry: bool) -> float:
    ana = analyse_contacts(demo, demo.shape(object_dirs), ContactConfig(carry=carry))
    held = np.logical_or.reduce(list(ana.held.values()))
    return float(held[ana.height > ContactConfig().lifted_height].mean())


def test_grab_mug_carried_by_its_handle_is_held(grab, object_dirs: list[Path]) -> None:
    """GRAB `mug_drink_1`: the mug held by its handle to drink, fingertips off its mesh for long
    stretches: held in 60 % of the lifted frames by the fingertip test, about 90 % with the carry."""
    demo = grab("mug_drink_1")
    assert _held_while_lifted(demo, object_dirs, carry=False) < 0.7
    assert _held_while_lifted(demo, object_dirs, carry=True) > 0.85


@pytest.mark.parametrize("name", ["cup_drink_1", "cup_pour_1", "mug_pass_1"])
def test_grab_cups_held_by_the_fingertips_stay_as_they_were(grab, object_dirs: list[Path], name: str) -> None:
    """Cups grasped around the body: every lifted frame held with or without the carry, the same window."""
    demo = grab(name)
    shape = demo.shape(object_dirs)
    assert _held_while_lifted(demo, object_dirs, carry=True) == 1.0
    before = analyse_contacts(demo, shape, ContactConfig(carry=False))
    assert analyse_contacts(demo, shape).window == before.window
