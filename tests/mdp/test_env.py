"""The task MDP in physics: the shadow engine at beta = 1 carries every start frame to success, the
policy alone with zero actions drops the object, time-outs are kept apart from terminations."""

from __future__ import annotations

import dataclasses

import numpy as np
import torch

from unibyd.mdp.curriculum import Curriculum, Schedule
from unibyd.mdp.env import EnvConfig, TaskVecEnv, first_episodes
from unibyd.mdp.task import Task
from unibyd.sim.replay import replay

START = Curriculum().schedule()  # epoch 0: beta = 1, imitation phase


def test_beta_one_executes_the_expert_action(lift_gripper: Task) -> None:
    cfg = EnvConfig(shadow=dataclasses.replace(EnvConfig().shadow, stored_action="executed"))
    env = TaskVecEnv([lift_gripper], 8, cfg, nthread=1)
    env.reset()
    expert = env.expert_action()
    out = env.step(torch.rand(8, env.action_size) * 2 - 1)  # whatever the policy proposes
    assert torch.allclose(out.stored_action, expert)
    policy_env = TaskVecEnv([lift_gripper], 8, nthread=1)  # default: the policy's own action is stored
    policy_env.reset()
    a = torch.rand(8, env.action_size) * 2 - 1
    assert torch.allclose(policy_env.step(a).stored_action, a)


def test_beta_one_with_support_succeeds_from_every_start_frame(lift_gripper: Task) -> None:
    starts = torch.arange(lift_gripper.num_frames - 2 - 3)
    env = TaskVecEnv([lift_gripper], len(starts))
    env.reset_at(starts)
    success, ended = first_episodes(env, max_steps=lift_gripper.num_frames)[:2]
    assert ended.all() and success.all(), f"failed from frames {starts[~success].tolist()}"


def test_beta_one_reproduces_the_physics_replay(lift_gripper: Task) -> None:
    env = TaskVecEnv([lift_gripper], 1, nthread=1)
    env.reset_at(torch.zeros(1))
    ref = replay(lift_gripper.scene, lift_gripper.expert, 1.0, shape=lift_gripper.shape)
    pos = []
    for _ in range(40):
        env.step(torch.zeros(1, env.action_size))
        pos.append(env.groups[0].backend.tensors.obj_pos[0].numpy().copy())
    # float32 actions (targets rebuilt from float32 wrist joint readings): measured 0.24 mm after 40 steps
    assert np.abs(np.array(pos) - ref.obj_pos[:40]).max() < 1e-3


def test_policy_alone_with_zero_actions_drops_the_object(lift_gripper: Task) -> None:
    lifted = torch.nonzero(lift_gripper.targets.obj_pos[:, 2] > lift_gripper.targets.obj_pos[0, 2] + 0.05).flatten()
    # (from the last 25 frames the zero-action grip still holds the box when the demo ends: within the
    # loose S = 1 thresholds of the set-down, a success)
    starts = lifted[lifted < lift_gripper.num_frames - 30]
    assert len(starts) > 10
    env = TaskVecEnv([lift_gripper], len(starts))
    env.schedule = dataclasses.replace(START, beta=0.0)
    env.reset_at(starts)
    z0 = env.groups[0].backend.tensors.obj_pos[:, 2].clone()
    success, ended = first_episodes(env, max_steps=lift_gripper.num_frames)[:2]
    assert ended.all() and not success.any()
    assert (env.groups[0].backend.tensors.obj_pos[:, 2] < z0).float().mean() > 0.5  # mostly still falling / fallen


def test_evaluation_starts_at_frame_zero_without_help(lift_gripper: Task) -> None:
    env = TaskVecEnv([lift_gripper], 3, nthread=1)
    env.schedule = Schedule.evaluation()
    env.reset()
    assert env.frame.tolist() == [0, 0, 0]
    success, ended = first_episodes(env, max_steps=lift_gripper.num_frames)[:2]
    assert ended.all() and not success.any()  # zero actions: the object stays on the table


def test_random_starts_in_training_and_time_outs_apart_from_terminations(lift_gripper: Task) -> None:
    env = TaskVecEnv([lift_gripper], 16, EnvConfig(max_episode_steps=5, seed=3), nthread=1)
    env.reset()
    assert len(set(env.frame.tolist())) > 4
    for _ in range(4):
        out = env.step(env.expert_action())
        assert not out.done.any()
    out = env.step(env.expert_action())
    assert out.truncated.all() and not out.terminated.any()
    assert not torch.equal(out.obs, out.final_obs)  # obs: the next episode; final_obs: for bootstrapping
    assert set(out.terms) >= {"obj_pos", "tip_thumb", "tip_index", "power", "action", "imitation", "goal"}
    total = torch.stack([v for k, v in out.terms.items() if k not in ("imitation", "goal")]).sum(0)
    assert torch.allclose(total, out.terms["imitation"], atol=1e-5)
    assert torch.allclose(out.reward, out.terms["imitation"])  # w_imi = 1, w_goal = 0 at epoch 0


def test_a_share_of_training_episodes_starts_at_frame_zero(lift_gripper: Task) -> None:
    """`start_zero`: that share of training starts at frame 0 (plus the uniform draw's own hits),
    every start with 1, the uniform draw unchanged with 0; evaluation always starts at 0."""
    training, evaluation = Curriculum().schedule(), Schedule.evaluation()
    draws = {}
    for share in (0.0, 0.3, 1.0):
        group = TaskVecEnv([lift_gripper], 1, EnvConfig(seed=5, start_zero=share), nthread=1).groups[0]
        draws[share] = group.start_frames(4000, training)
        assert (group.start_frames(8, evaluation) == 0).all()
    last = int(draws[0.0].max())
    uniform = 1 / (last + 1)
    expected = 0.3 + 0.7 * uniform
    assert abs(float((draws[0.3] == 0).float().mean()) - expected) < 3 * (expected * (1 - expected) / 4000) ** 0.5
    assert (draws[1.0] == 0).all()
    reference = TaskVecEnv([lift_gripper], 1, EnvConfig(seed=5), nthread=1).groups[0].start_frames(4000, training)
    assert torch.equal(draws[0.0], reference)
    assert torch.equal(draws[0.3][draws[0.3] != 0], reference[draws[0.3] != 0])  # the same uniform draw


def test_three_finger_pour_and_two_hand_handover_at_beta_one(pour_three: Task, handover_gripper: Task) -> None:
    for task in (pour_three, handover_gripper):
        starts = torch.arange(0, task.num_frames - 5, 9)
        env = TaskVecEnv([task], len(starts))
        env.reset_at(starts)
        success, _ = first_episodes(env, max_steps=task.num_frames)[:2]
        assert success.all(), f"{task.name}: failed from frames {starts[~success].tolist()}"


def test_bad_actions_are_refused(lift_gripper: Task) -> None:
    import pytest

    env = TaskVecEnv([lift_gripper], 2, nthread=1)
    env.reset()
    with pytest.raises(ValueError, match=r"actions must be \(2, 56\)"):
        env.step(torch.zeros(2, 3))
    with pytest.raises(ValueError, match="NaN"):
        env.step(torch.full((2, 56), float("nan")))


def test_grab_shadow_lift_succeeds_at_beta_one_and_fails_alone(grab_shadow_lift: Task) -> None:
    task = grab_shadow_lift
    starts = torch.arange(0, task.num_frames - 5, 100)
    env = TaskVecEnv([task], len(starts))
    env.reset_at(starts)
    success, _ = first_episodes(env, max_steps=task.num_frames)[:2]
    assert success.all(), f"failed from frames {starts[~success].tolist()}"  # measured: every 10th frame too
    env.schedule = dataclasses.replace(START, beta=0.0)
    env.reset_at(starts)
    success, ended = first_episodes(env, max_steps=task.num_frames)[:2]
    assert ended.all() and not success[:-1].any()  # (the last start is within t_min of the end)


def test_failures_name_the_criteria_that_ended_each_episode(lift_gripper: Task) -> None:
    """Zero actions at beta 0 from lifted frames: the object falls; every failed episode names at least
    one criterion, every named criterion ended its episode, and each phase reports its own criteria."""
    lifted = torch.nonzero(lift_gripper.targets.obj_pos[:, 2] > lift_gripper.targets.obj_pos[0, 2] + 0.05).flatten()
    starts = lifted[lifted < lift_gripper.num_frames - 20][:12]
    for strict, names in ((True, {"fingertip", "unintended_contact"}), (False, {"too_few_contacts"})):
        env = TaskVecEnv([lift_gripper], len(starts), nthread=1)
        env.schedule = dataclasses.replace(START, beta=0.0, strict=strict)
        env.reset_at(starts)
        alive = torch.ones(len(starts), dtype=torch.bool)
        seen: set[str] = set()
        for _ in range(40):
            out = env.step(torch.zeros(len(starts), env.action_size))
            named = torch.stack(list(out.failures.values())).any(0)
            assert torch.equal(named, out.terminated & ~out.success)
            assert names <= set(out.failures) and {"object", "runaway", "diverged"} <= set(out.failures)
            seen |= {k for k, v in out.failures.items() if bool((v & alive).any())}
            alive &= ~out.done
        assert not alive.any()
        assert "object" in seen  # the dropped object is what ends them


def test_contact_count_waits_for_the_lift_when_asked(lift_gripper: Task) -> None:
    """The goal phase's contact test from frames where the expert grips the resting box, with the
    robot's wrist 10 cm above the expert's (zero actions keep it there: nothing touches). By default
    the episodes end on too few contacts at `t_min`; with `contact_lifted` = 1 cm they last until the
    expert's box is 1 cm up, and end on the same test there."""
    e, task = lift_gripper.targets, lift_gripper
    rise = e.obj_pos[:, 2] - e.obj_pos[0, 2]
    holds = sum(h.contacts.sum(-1) for h in e.hands.values()) >= 2
    starts = torch.nonzero(holds & (rise < 1e-4)).flatten()[:2]
    first_up = int(torch.nonzero(rise > 0.01).flatten()[0])  # frame 26 of this demo
    assert len(starts) == 2 and first_up > int(starts[-1]) + 4, "the synthetic lift grips the box before it lifts it"
    states = e.states[starts].clone()
    lay = TaskVecEnv([task], 1, nthread=1).groups[0].backend.state_layout
    states[:, lay.qpos.start + int(task.scene.hand_qpos["right"][2])] += 0.10  # the wrist's tz
    for lifted in (0.0, 0.01):
        term = dataclasses.replace(EnvConfig().termination, t_min=2, contact_lifted=lifted)
        env = TaskVecEnv([task], len(starts), EnvConfig(termination=term), nthread=1)
        env.schedule = dataclasses.replace(START, beta=0.0, strict=False)
        env.reset_at(starts, states)
        alive, lasted, names = (
            torch.ones(len(starts), dtype=torch.bool),
            torch.zeros(len(starts), dtype=torch.long),
            set(),
        )
        for _ in range(20):
            out = env.step(torch.zeros(len(starts), env.action_size))
            names |= {k for k, v in out.failures.items() if bool((v & alive).any())}
            lasted += alive.long()
            alive &= ~out.done
        assert not alive.any() and names == {"too_few_contacts"}
        end_frames = (starts + lasted).tolist()
        if lifted == 0.0:
            assert lasted.tolist() == [2, 2]  # at t_min, the box still resting
        else:
            assert all(f in (first_up, first_up + 1) for f in end_frames), (end_frames, first_up)


def test_every_training_episode_can_fail_before_it_succeeds(lift_gripper: Task) -> None:
    """The latest training start leaves `t_min + T_stable` steps before `C_suc`: an episode started
    there with the object 10 cm off its path ends as a failure. From the old latest start
    (`T_max - 2 - T_stable`) the same episode could not fail: it succeeded after one step, before any
    criterion was checked (the bias of `SR` and of the goal reward that issue 41 names)."""
    env = TaskVecEnv([lift_gripper], 2, nthread=1)
    g = env.groups[0]
    term = env.cfg.termination
    t_max = lift_gripper.num_frames
    assert g.last_start == t_max - 1 - term.t_stable - (term.t_min + term.t_stable)
    assert int(g.start_frames(5000, START).max()) == g.last_start  # reached, never passed
    starts = torch.tensor([g.last_start, t_max - 2 - term.t_stable])
    states = lift_gripper.targets.states[starts].clone()
    a = lift_gripper.scene.object_qpos
    states[:, g.backend.state_layout.qpos.start + a] += 0.10  # the object 10 cm off its path in x
    env.schedule = dataclasses.replace(START, beta=0.0)  # no support pulls it back
    env.reset_at(starts, states)
    ended, success, failed_object = torch.zeros(2, dtype=torch.bool), torch.zeros(2, dtype=torch.bool), set()
    lasted = torch.zeros(2, dtype=torch.long)
    while not ended.all():
        out = env.step(env.expert_action())
        success |= out.success & ~ended
        failed_object |= {i for i in range(2) if bool(out.failures["object"][i] & ~ended[i])}
        lasted += (~ended).long()
        ended |= out.done
    assert not success[0] and failed_object == {0} and int(lasted[0]) == term.t_min
    assert success[1] and int(lasted[1]) == 1  # the old last start: a "success" with the object 10 cm off
