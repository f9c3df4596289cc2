"""Failure and success criteria against hand-computed thresholds."""

from __future__ import annotations

import dataclasses
import math

import torch

from tests.mdp.test_rewards import _hand
from unibyd.mdp import terminations as T
from unibyd.mdp.curriculum import Curriculum
from unibyd.mdp.env import TaskVecEnv
from unibyd.mdp.task import Task

CFG = T.TerminationConfig()


def test_object_deviation_is_2cm_and_30deg_at_the_final_scale() -> None:
    pe = torch.tensor([0.0199, 0.0201, 0.0])
    oe = torch.tensor([0.0, 0.0, math.radians(30.1)])
    assert T.object_deviation(pe, oe, 0.7, CFG).tolist() == [False, True, True]
    # at S = 1 the thresholds are 1/0.343 wider: 5.83 cm
    assert T.object_deviation(torch.tensor([0.058, 0.059]), torch.zeros(2), 1.0, CFG).tolist() == [False, True]


def test_fingertip_deviation_checks_key_fingers_only() -> None:
    # thresholds at S = 0.7: thumb 4 cm, index 4.5 cm; ring is not a key finger
    err = torch.tensor([[0.039, 0.044, 0.5], [0.041, 0.0, 0.0], [0.0, 0.046, 0.0]])
    assert T.fingertip_deviation(err, ["thumb", "index", "ring"], 0.7, CFG).tolist() == [False, True, True]
    # fingertips not checked (the expert's are far from the object) do not fail
    checked = torch.tensor([[True, True, True], [False, True, True], [True, True, True]])
    assert T.fingertip_deviation(err, ["thumb", "index", "ring"], 0.7, CFG, checked).tolist() == [False, False, True]


def test_the_expert_is_at_the_object_by_label_point_link_and_window() -> None:
    """Frame by frame (12 frames, 2 fingertips, 30 Hz): finger 0 is labelled in contact at frame 5
    only; finger 1's point is 2.9 cm off at frame 0 (< 3 cm), its link 0.9 cm off at frame 11 (< 1 cm).
    With a 0.1 s window (3 frames) each such frame spreads to the 3 frames either side."""
    n = 12
    contacts = torch.zeros(n, 2, dtype=torch.bool)
    contacts[5, 0] = True
    point = torch.full((n, 2), 0.05)
    point[0, 1] = 0.029
    link = torch.full((n, 2), 0.05)
    link[11, 1] = 0.009
    at = T.expert_touching(contacts, point, link, dataclasses.replace(CFG, expert_touch_window=0.0), 30.0)
    assert at[:, 0].nonzero().flatten().tolist() == [5] and at[:, 1].nonzero().flatten().tolist() == [0, 11]
    at = T.expert_touching(contacts, point, link, CFG, 30.0)  # the default window, 0.1 s
    assert at[:, 0].nonzero().flatten().tolist() == [2, 3, 4, 5, 6, 7, 8]
    assert at[:, 1].nonzero().flatten().tolist() == [0, 1, 2, 3, 8, 9, 10, 11]
    off = dataclasses.replace(CFG, expert_link=0.0, expert_touch_window=0.0)
    assert T.expert_touching(contacts, point, link, off, 30.0)[:, 1].nonzero().flatten().tolist() == [0]


def test_unintended_contact_and_contact_count() -> None:
    touching = torch.tensor([[True, False], [True, True]])
    expert = torch.tensor([[True, False], [True, False]])
    assert T.unintended_contact(touching, expert).tolist() == [False, True]
    n, n_expert = torch.tensor([1, 1, 2]), torch.tensor([2, 1, 2])
    assert T.too_few_contacts(n, n_expert, 2).tolist() == [True, False, False]


def test_lifted_frames_are_those_above_the_first_frames_height() -> None:
    z = torch.tensor([0.80, 0.80, 0.805, 0.811, 0.95, 0.809, 0.80])
    obj = torch.stack([torch.zeros(7), torch.ones(7), z], dim=-1)
    assert T.lifted_frames(obj, 0.01).tolist() == [False, False, False, True, True, False, False]


def test_success_at_the_end_of_the_trajectory_only_if_not_failed() -> None:
    frame = torch.tensor([95, 96, 99, 96])
    failed = torch.tensor([False, False, False, True])
    assert T.episode_succeeds(frame, 100, failed, 3).tolist() == [False, True, True, False]


def test_evaluation_failure_is_the_fixed_test() -> None:
    pe = torch.tensor([0.03, 0.0301, 0.0])
    oe = torch.tensor([0.0, 0.0, math.radians(30.01)])
    assert T.evaluation_failure(pe, oe).tolist() == [False, True, True]


def test_contact_regions_count_each_finger_and_the_palm_once() -> None:
    h = _hand(n=4, f=2)
    h.finger_contacts = torch.tensor([[3.0, 0.0], [0.0, 0.0], [0.0, 2.0], [1.0, 4.0]])
    h.object_contacts = torch.tensor([5.0, 4.0, 2.0, 5.0])  # all hand contacts, fingers included
    # finger 0 + palm (5 > 3); palm only; finger 1 only; both fingers, no palm
    assert h.contact_regions().tolist() == [2, 1, 1, 2]


def test_contact_sensors_nest_tip_in_finger_in_hand(lift_gripper: Task) -> None:
    """In physics (the gripper lift at beta 1): a fingertip link's contacts are among its finger's,
    the fingers' among the hand's, and the held object is touched by two regions."""
    env = TaskVecEnv([lift_gripper], 1, nthread=1)
    env.schedule = Curriculum().schedule()
    env.reset_at(torch.zeros(1, dtype=torch.long))
    held = 0
    for _ in range(lift_gripper.num_frames - 5):
        out = env.step(torch.zeros(1, env.action_size))
        h = env.groups[0].backend.tensors.hands["right"]
        assert (h.finger_contacts >= h.fingertip_contacts).all()
        assert (h.object_contacts >= h.finger_contacts.sum(-1)).all()
        held += int(h.contact_regions()[0] >= 2)
        if out.done[0]:
            break
    assert held > 10
