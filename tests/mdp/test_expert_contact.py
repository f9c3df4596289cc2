"""The imitation phase's unintended-contact test counts the expert as touching where its own
fingertip link lies within `TerminationConfig.expert_link` of the object (`mdp.terminations`)."""

from __future__ import annotations

import collections
import dataclasses

import torch

from unibyd.mdp.curriculum import Curriculum
from unibyd.mdp.env import EnvConfig, TaskVecEnv, first_episodes
from unibyd.mdp.task import Task
from unibyd.mdp.terminations import TerminationConfig

START = Curriculum().schedule()  # epoch 0: beta = 1, imitation phase


def _without_contact_labels(task: Task, link: float) -> Task:
    """`task` whose expert never touches by the human's labels or its fingertip points, with every
    fingertip link at `link` [m] from the object."""
    h = task.targets.hands["right"]
    h = dataclasses.replace(
        h, contacts=torch.zeros_like(h.contacts), tip_distance=torch.ones_like(h.tip_distance),
        tiplink_distance=torch.full_like(h.tiplink_distance, link),
    )  # fmt: skip
    return dataclasses.replace(task, targets=dataclasses.replace(task.targets, hands={"right": h}))


def _endings(task: Task, starts: torch.Tensor, cfg: EnvConfig = EnvConfig()) -> tuple[dict[str, int], int]:
    """Failure criteria that ended the first episode from each of `starts` at beta = 1 with the
    expert's actions, and how many of those episodes succeeded."""
    env = TaskVecEnv([task], len(starts), cfg, nthread=1)
    env.schedule = START
    env.reset_at(starts)
    why: dict[str, int] = collections.defaultdict(int)
    success = first_episodes(env, max_steps=task.num_frames, failures=why)[0]
    return why, int(success.sum())


def test_a_link_at_the_object_is_the_expert_touching(lift_gripper: Task) -> None:
    """The gripper's jaws grasp the box at beta = 1: with no contact labels the grasp is an unintended
    contact, unless the expert's own jaw links are at the object (or the test is switched off)."""
    lifted = torch.nonzero(lift_gripper.targets.obj_pos[:, 2] > lift_gripper.targets.obj_pos[0, 2] + 0.02).flatten()
    starts = lifted[:: max(1, len(lifted) // 6)][:6]
    far = _endings(_without_contact_labels(lift_gripper, 0.05), starts)[0]
    assert far["unintended_contact"] == len(starts)
    near = _endings(_without_contact_labels(lift_gripper, 0.009), starts)[0]
    assert near["unintended_contact"] == 0
    off = EnvConfig(termination=dataclasses.replace(TerminationConfig(), expert_link=0.0))
    assert _endings(_without_contact_labels(lift_gripper, 0.0), starts, off)[0]["unintended_contact"] == len(starts)


def test_the_barretts_expert_passes_its_own_contact_test_more_often(grab_barrett_lift: Task) -> None:
    """GRAB `cubesmall_lift` on the Barrett: the index finger follows a human index hovering beside the
    cube, its 6 cm distal link within 1 cm of the cube while its fingertip point is 3-7 cm away.
    Counted as the expert touching (and with the 0.1 s window for the fingers' lag when they let go),
    fewer of the expert's own episodes at beta = 1 end on the unintended-contact test and more
    succeed (measured from every 10th frame: 34 -> 1 end on it, 16 -> 24 of 63 succeed)."""
    task = grab_barrett_lift
    h = task.targets.hands["right"]
    hover = ~h.contacts & (h.tip_distance >= TerminationConfig().expert_touch) & (h.tiplink_distance < 0.01)
    assert int(hover[:, 1].sum()) > 100 and int(hover[:, [0, 2]].sum()) == 0  # the index only
    starts = torch.arange(0, task.num_frames - 40, 10)
    off = EnvConfig(termination=dataclasses.replace(TerminationConfig(), expert_link=0.0, expert_touch_window=0.0))
    why_off, ok_off = _endings(task, starts, off)
    why, ok = _endings(task, starts)
    assert why_off["unintended_contact"] >= 20 and why["unintended_contact"] <= 3
    assert ok >= ok_off + 5
