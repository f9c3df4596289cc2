"""Velocities against closed-form derivatives, and resampling round trips."""

from __future__ import annotations

import numpy as np
import pytest

from unibyd.human.kinematics import angular_velocity, linear_velocity, resample
from unibyd.human.rotations import quat_wxyz, rotation
from unibyd.human.skeleton import bone_lengths


def test_linear_velocity_of_a_sine() -> None:
    fps = 120.0
    t = np.arange(240) / fps
    pos = np.stack([0.1 * np.sin(2 * np.pi * t), 0.05 * t**2, np.full_like(t, 0.3)], axis=1)
    expected = np.stack([0.2 * np.pi * np.cos(2 * np.pi * t), 0.1 * t, np.zeros_like(t)], axis=1)
    vel = linear_velocity(pos, fps)
    # the 0.05 s smoothing window costs at most 0.5 % of the peak speed (0.63 m/s) on a 1 Hz sine
    np.testing.assert_allclose(vel[5:-5], expected[5:-5], atol=3e-3)
    np.testing.assert_allclose(vel, expected, atol=1e-2)  # the ends are fitted one-sided


def test_angular_velocity_of_a_constant_rotation() -> None:
    fps, omega = 100.0, np.array([0.5, -1.0, 2.0])  # rad/s, world frame
    t = np.arange(150) / fps
    q = np.array([0.9, 0.1, 0.3, -0.3])
    base = rotation(q / np.linalg.norm(q))
    quat = quat_wxyz(_exp(omega, t) * base)
    np.testing.assert_allclose(angular_velocity(quat, fps), np.tile(omega, (len(t), 1)), atol=1e-9)


def _exp(omega: np.ndarray, t: np.ndarray):
    from scipy.spatial.transform import Rotation

    return Rotation.from_rotvec(omega[None] * t[:, None])


@pytest.mark.parametrize(("via", "pos_tol", "ang_tol"), [(240.0, 2e-4, 2e-3), (50.0, 3e-3, 3e-2)])
def test_resample_round_trip(grab, via: float, pos_tol: float, ang_tol: float) -> None:
    demo = grab("apple_lift")
    back = resample(resample(demo, via), demo.fps)
    n = min(back.num_frames, demo.num_frames) - 2
    err = np.linalg.norm(back.hands[0].joints[:n] - demo.hands[0].joints[:n], axis=-1)
    assert np.percentile(err, 99) < pos_tol
    rel = rotation(back.obj_quat[:n]) * rotation(demo.obj_quat[:n]).inv()
    assert np.percentile(rel.magnitude(), 99) < ang_tol


def test_resample_rate_and_duration(grab) -> None:
    demo = grab("mug_lift")
    low = resample(demo, 30.0)
    assert low.fps == 30.0
    assert abs(low.duration - demo.duration) <= 1 / 30.0
    np.testing.assert_allclose(low.hands[0].joints[0], demo.hands[0].joints[0])
    np.testing.assert_allclose(np.linalg.norm(low.obj_quat, axis=1), 1.0, atol=1e-9)
    # interpolated keypoints keep the skeleton: every bone stays within its range in the original
    low_len, orig_len = bone_lengths(low.hands[0].joints), bone_lengths(demo.hands[0].joints)
    assert (low_len >= orig_len.min(axis=0) - 5e-4).all() and (low_len <= orig_len.max(axis=0) + 5e-4).all()
