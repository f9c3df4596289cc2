"""ManipTrans's stage-one task (the hand without its object) and its physics curricula: the object's
gravity ramped from 0, its friction from 3x down to 1x."""

from __future__ import annotations

import dataclasses

import numpy as np
import torch

from unibyd.mdp.curriculum import Curriculum, CurriculumConfig, Schedule
from unibyd.mdp.env import TaskVecEnv
from unibyd.mdp.task import Task


def test_a_hand_only_task_observes_no_object_and_has_no_object_terms(lift_gripper: Task) -> None:
    task = Task.build("lift/hand_only", lift_gripper.scene.hands, lift_gripper.expert, None, lift_gripper.table)
    env = TaskVecEnv([task], 4, nthread=1)
    obs = env.reset_at(torch.tensor([0, 20, 40, 60]))
    hand = env.layout.hand_columns()
    assert float(obs[:, ~hand].abs().max()) == 0.0 and float(obs[:, hand].abs().max()) > 0
    for _ in range(12):
        out = env.step(env.expert_action())
        assert not {"obj_pos", "obj_rot", "task"} & set(out.terms)
        assert not {"object", "unintended_contact", "too_few_contacts"} & set(out.failures)
        assert float(out.pe.abs().max()) == 0.0
    env.close()


def test_the_schedule_ramps_gravity_up_and_friction_down() -> None:
    cfg = CurriculumConfig(t_gravity=60.0, friction_start=3.0, t_friction=60.0)
    cur = Curriculum(cfg)
    got = []
    for e in range(61):
        if e in (0, 30, 60):
            s = cur.schedule()
            got.append((s.gravity, s.friction))
        cur.end_epoch(1)
    assert got == [(0.0, 3.0), (0.5, 2.0), (1.0, 1.0)]
    assert (Curriculum().schedule().gravity, Curriculum().schedule().friction) == (1.0, 1.0)


def _drop(task: Task, gravity: float) -> float:
    """How far the object falls in 10 control steps from 3 cm above the table with the hand away."""
    env = TaskVecEnv([task], 1, nthread=1)
    state = task.targets.states[0].clone()
    lay = env.groups[0].backend.state_layout
    a = task.scene.object_qpos
    state[lay.qpos.start + a + 2] += 0.03
    state[lay.qpos.start + a + 3 : lay.qpos.start + a + 7] = torch.tensor([1.0, 0, 0, 0], dtype=torch.float64)
    env.reset_at(torch.zeros(1, dtype=torch.long), state[None])
    z0 = float(env.groups[0].backend.tensors.obj_pos[0, 2])
    # a training schedule without the shadow engine (the evaluation's 3 cm test would end the episode)
    env.schedule = dataclasses.replace(Curriculum().schedule(), beta=0.0, gravity=gravity)
    hold = env.expert_action() * 0
    for _ in range(10):
        assert not bool(env.step(hold).done[0])
    z1 = float(env.groups[0].backend.tensors.obj_pos[0, 2])
    env.close()
    return z0 - z1


def test_zero_gravity_floats_the_object_and_full_gravity_drops_it(lift_gripper: Task) -> None:
    assert _drop(lift_gripper, 0.0) < 1e-3
    assert _drop(lift_gripper, 1.0) > 0.02


def test_the_friction_curriculum_scales_the_object_and_evaluation_restores_it(lift_gripper: Task) -> None:
    model, geoms = lift_gripper.scene.model, lift_gripper.scene.object_geoms
    built = model.geom_friction[geoms].copy()
    env = TaskVecEnv([lift_gripper], 1, nthread=1)
    env.reset()
    env.schedule = dataclasses.replace(Curriculum().schedule(), friction=3.0)
    env.step(env.expert_action())
    np.testing.assert_allclose(model.geom_friction[geoms], 3.0 * built)
    env.schedule = Schedule.evaluation()
    env.step(env.expert_action())
    np.testing.assert_allclose(model.geom_friction[geoms], built)
    env.close()
