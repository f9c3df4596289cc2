"""The loop's model of the scene: observations from measured states equal the training
environment's, and velocities the robot does not report are differentiated correctly."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
import torch

from unibyd.deploy.robot import HandReading, SimRobot
from unibyd.deploy.twin import Twin
from unibyd.mdp.env import TaskVecEnv
from unibyd.mdp.observations import ObsConfig
from unibyd.mdp.task import Task


@pytest.mark.parametrize("name", ["lift_gripper", "handover_gripper"])
def test_observation_equals_the_training_envs(name: str, request) -> None:
    task: Task = request.getfixturevalue(name)
    frames = torch.tensor([0, 5, 20, task.num_frames // 2, task.num_frames - 2])
    env = TaskVecEnv([task], len(frames), nthread=1)
    want = env.reset_at(frames)
    robot, twin = SimRobot(task), Twin(task, ObsConfig())
    for k, f in enumerate(frames.tolist()):
        robot.reset(task.targets.states[f])
        twin.reset()
        got = twin.observe(robot.read(), f)
        assert torch.equal(got[0], want[k]), f"frame {f}: max difference {(got[0] - want[k]).abs().max()}"
    env.close()
    robot.close()


def test_unreported_velocities_are_differentiated(lift_gripper: Task) -> None:
    robot, twin = SimRobot(lift_gripper, velocities=False), Twin(lift_gripper, ObsConfig())
    robot.reset(lift_gripper.targets.states[30])
    first = robot.read()
    assert first.obj_vel is None and first.hands["right"].qvel is None
    twin.pose(first)
    h = twin.tensors.hands["right"]
    assert float(h.joint_vel.abs().max()) == 0.0 and float(twin.tensors.obj_linvel.abs().max()) == 0.0
    dt, theta = 0.05, 0.02
    dq = np.linspace(0.001, 0.004, len(first.hands["right"].qpos))
    dp = np.array([0.002, -0.001, 0.003])
    turn = np.array([math.cos(theta / 2), 0.0, 0.0, math.sin(theta / 2)])  # about world z
    w, v = first.obj_quat[0], first.obj_quat[1:]
    tw, tv = turn[0], turn[1:]
    quat = np.concatenate([[tw * w - tv @ v], tw * v + w * tv + np.cross(tv, v)])
    second = dataclasses.replace(
        first, time=first.time + dt, hands={"right": HandReading(first.hands["right"].qpos + dq)},
        obj_pos=first.obj_pos + dp, obj_quat=quat,
    )  # fmt: skip
    twin.pose(second)
    h = twin.tensors.hands["right"]
    np.testing.assert_allclose(torch.cat([h.wrist_qvel[0], h.joint_vel[0]]).numpy(), dq / dt, rtol=1e-5)
    np.testing.assert_allclose(twin.tensors.obj_linvel[0].numpy(), dp / dt, atol=1e-4)
    np.testing.assert_allclose(twin.tensors.obj_angvel[0].numpy(), [0.0, 0.0, theta / dt], atol=1e-4)


def test_measured_fingertip_forces_replace_the_models(lift_gripper: Task) -> None:
    robot, twin = SimRobot(lift_gripper), Twin(lift_gripper, ObsConfig())
    robot.reset(lift_gripper.targets.states[40])
    reading = robot.read()
    forces = np.array([[0.0, 3.0, 4.0], [0.0, 0.0, 0.0]])[: len(lift_gripper.scene.hands["right"].fingertip_roles)]
    reading.hands["right"].tip_force = forces
    obs = twin.observe(reading, 40)
    part = twin.builder.layout.parts["right/tip_force"]
    slots = twin.builder.tip_slots["right"]
    np.testing.assert_allclose(obs[0, part][slots].numpy(), np.log1p(np.linalg.norm(forces, axis=1)), rtol=1e-6)
    touch = obs[0, twin.builder.layout.parts["right/tip_touch"]][slots]
    assert touch.tolist() == [1.0, 0.0][: len(slots)]
