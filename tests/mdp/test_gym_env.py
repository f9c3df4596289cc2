"""The gymnasium wrapper passes gymnasium's own checker and runs an episode to its end."""

from __future__ import annotations

import numpy as np
import pytest

from unibyd.mdp.gym_env import TaskGymEnv
from unibyd.mdp.task import Task


def test_gymnasium_checker_accepts_the_env(lift_gripper: Task) -> None:
    from gymnasium.utils.env_checker import check_env

    env = TaskGymEnv(lift_gripper)
    check_env(env, skip_render_check=True)
    env.close()


def test_an_episode_ends_with_its_terms_and_needs_a_reset(lift_gripper: Task) -> None:
    env = TaskGymEnv(lift_gripper)
    obs, info = env.reset(seed=1)
    assert obs.shape == env.observation_space.shape and obs.dtype == np.float32
    zero = np.zeros(env.vec.action_size, np.float32)
    done, steps, reward = False, 0, 0.0
    while not done:
        obs, reward, terminated, truncated, info = env.step(zero)
        done, steps = terminated or truncated, steps + 1
    assert steps < lift_gripper.num_frames
    assert np.isfinite(reward) and "obj_pos" in info["terms"] and isinstance(info["success"], bool)
    with pytest.raises(RuntimeError, match="reset"):
        env.step(zero)
