"""The free joint's velocity conversions against hand-computed values and MuJoCo's own integration."""

from __future__ import annotations

import math

import mujoco
import numpy as np

from unibyd.sim.state import free_joint_qvel, free_joint_velocity

QUAT_Z90 = np.array([math.cos(math.pi / 4), 0.0, 0.0, math.sin(math.pi / 4)])  # 90 deg about world z


def test_hand_computed_body_frame_spin() -> None:
    # a body turned 90 deg about z spinning about world x spins about its own -y
    qvel = free_joint_qvel(QUAT_Z90, np.array([0.1, 0.2, 0.3]), np.array([1.0, 0.0, 0.0]))
    np.testing.assert_allclose(qvel, [0.1, 0.2, 0.3, 0.0, -1.0, 0.0], atol=1e-12)


def test_round_trip_and_unnormalised_quaternion() -> None:
    rng = np.random.default_rng(0)
    for _ in range(20):
        quat = rng.normal(size=4) * 3.0  # not unit length: both sides normalise it
        lin, ang = rng.normal(size=3), rng.normal(size=3)
        back = free_joint_velocity(quat, free_joint_qvel(quat, lin, ang))
        np.testing.assert_allclose(back, np.concatenate([lin, ang]), atol=1e-12)


def test_mujoco_turns_the_body_about_the_world_axis() -> None:
    # a sphere: isotropic inertia, so no gyroscopic term changes the spin within the step
    model = mujoco.MjModel.from_xml_string(
        '<mujoco><option gravity="0 0 0" timestep="0.001"/><worldbody><body><freejoint/>'
        '<geom type="sphere" size="0.05" mass="1"/></body></worldbody></mujoco>'
    )
    data = mujoco.MjData(model)
    data.qpos[3:7] = QUAT_Z90
    omega = np.array([0.3, -0.5, 0.8])  # world frame [rad/s]
    data.qvel[:6] = free_joint_qvel(QUAT_Z90, np.zeros(3), omega)
    mujoco.mj_step(model, data)
    expected = np.empty(4)
    turn = np.empty(4)
    mujoco.mju_axisAngle2Quat(turn, omega / np.linalg.norm(omega), np.linalg.norm(omega) * model.opt.timestep)
    mujoco.mju_mulQuat(expected, turn, QUAT_Z90)  # world-frame spin: left-multiplied
    np.testing.assert_allclose(data.qpos[3:7], expected, atol=1e-7)
    np.testing.assert_allclose(free_joint_velocity(data.qpos[3:7], data.qvel[:6])[3:], omega, atol=1e-6)
