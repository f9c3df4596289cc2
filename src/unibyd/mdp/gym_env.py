"""A gymnasium-compatible single env over one task, for users' own algorithms.

`TaskGymEnv(task, cfg)` is `gymnasium.Env` with `Box` observation and action spaces (float32,
actions in [-1, 1]); `step` returns `(obs, reward, terminated, truncated, info)` with every reward term
in `info["terms"]`, and `info["success"]`. The schedule (shadow-engine `beta`, reward weights,
failure phase) is the `schedule` attribute, as on `TaskVecEnv`; by default the start of training
(`beta = 1`); `Schedule.evaluation()` runs the policy alone from frame 0.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
import torch

from unibyd.mdp.curriculum import Schedule
from unibyd.mdp.env import EnvConfig, TaskVecEnv
from unibyd.mdp.task import Task


class TaskGymEnv(gym.Env):
    def __init__(self, task: Task, cfg: EnvConfig | None = None, nthread: int = 1) -> None:
        self.metadata = {"render_modes": []}
        self.vec = TaskVecEnv([task], 1, cfg or EnvConfig(), nthread=nthread)
        high = np.full(self.vec.obs_size, np.inf, dtype=np.float32)
        self.observation_space = gym.spaces.Box(-high, high, dtype=np.float32)
        self.action_space = gym.spaces.Box(-1.0, 1.0, (self.vec.action_size,), dtype=np.float32)
        self._needs_reset = True

    @property
    def schedule(self) -> Schedule:
        return self.vec.schedule

    @schedule.setter
    def schedule(self, value: Schedule) -> None:
        self.vec.schedule = value

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict]:
        super().reset(seed=seed)
        if seed is not None:
            self.vec.gen.manual_seed(seed)
        self._needs_reset = False
        obs = self.vec.reset()
        return obs[0].numpy(), {"frame": int(self.vec.frame[0])}

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict]:
        if self._needs_reset:
            raise RuntimeError("call reset() before step() (and after an episode ends)")
        a = torch.as_tensor(np.asarray(action, dtype=np.float32)).reshape(1, -1)
        out = self.vec.step(a)
        terminated, truncated = bool(out.terminated[0]), bool(out.truncated[0])
        self._needs_reset = terminated or truncated
        info = {
            "terms": {k: float(v[0]) for k, v in out.terms.items()},
            "success": bool(out.success[0]),
            "pe": float(out.pe[0]),
            "oe": float(out.oe[0]),
            "diverged": bool(out.diverged[0]),
        }
        return out.final_obs[0].numpy(), float(out.reward[0]), terminated, truncated, info

    def close(self) -> None:
        self.vec.close()
