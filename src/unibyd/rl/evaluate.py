"""Evaluation as the paper defines it: the policy alone (`beta = 0`, no support, deterministic
actions), episodes from frame 0, the object within 3 cm and 30 deg of the expert at every step;
SR, PE, OE (`bench.metrics`: PE 3 cm and OE 30 deg when nothing succeeds) and SR at ManipTrans's
stricter 2 cm gate.

Trials differ by a seeded perturbation of the start state (a deterministic policy in a deterministic
simulator would otherwise give one episode 1,000 times): the object is shifted by up to
`object_shift` in x and y and turned by up to `object_yaw` about the vertical, and every hand joint
(wrist included) moves by a normal `joint_noise`; the object is not moved into the hand. Trial 0 is
unperturbed.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from typing import Any

import numpy as np
import torch

from unibyd.bench.metrics import Metrics, episode_success, summarise
from unibyd.mdp.curriculum import Schedule
from unibyd.mdp.env import TaskVecEnv
from unibyd.rl.networks import ActorCritic
from unibyd.sim.quat import quat_mul


@dataclasses.dataclass(frozen=True)
class EvalConfig:
    trials: int = 100
    """Evaluation episodes; each but trial 0 starts from its own seeded perturbation."""
    seed: int = 0
    """Seed of the perturbations (a trial's perturbation depends on the seed and its index only)."""
    object_shift: float = 0.005
    """Maximum object offset in x and y [m]."""
    object_yaw: float = math.radians(5.0)
    """Maximum object turn about the vertical [rad]."""
    joint_noise: float = 0.01
    """Standard deviation of the hand joints' offsets [rad] or [m]."""
    batch: int = 256
    """Trials run side by side."""


@dataclasses.dataclass
class EvalResult:
    metrics: Metrics
    sr_2cm: float
    successes: np.ndarray  # (trials,) bool
    lengths: np.ndarray  # (trials,) steps until the episode ended
    window: int = 0  # steps of a whole episode from frame 0 (the manipulation window)

    @property
    def lasted(self) -> float:
        """Mean fraction of the window the trials lasted before they ended (1 for every success;
        where SR is 0 it still shows how far the policy gets)."""
        return float(np.mean(np.minimum(self.lengths / max(self.window, 1), 1.0))) if len(self.lengths) else 0.0

    def as_dict(self) -> dict[str, float]:
        return self.metrics.as_dict() | {
            "SR_2cm": self.sr_2cm,
            "trials": float(len(self.successes)),
            "lasted": self.lasted,
        }


SUMMARY_KEYS = ("SR", "SR_2cm", "PE_cm", "OE_deg", "lasted")
"""The figures an evaluation reports (`EvalResult.as_dict`), averaged over a run's tasks."""


def mean_over_tasks(results: list[dict[str, float]]) -> dict[str, float]:
    """`SUMMARY_KEYS` of several tasks' `EvalResult.as_dict()`, each the mean over the tasks."""
    return {k: sum(r[k] for r in results) / len(results) for k in SUMMARY_KEYS}


def perturbed_states(env: TaskVecEnv, cfg: EvalConfig, first: int, n: int) -> torch.Tensor:
    """Start states (n, nstate) at frame 0 of the env's (single) task, trials `first .. first+n-1`."""
    g = env.groups[0]
    base = g.e.states[0].clone()
    lay = g.backend.state_layout
    out = base.expand(n, -1).clone()
    for k in range(n):
        trial = first + k
        if trial == 0:
            continue
        gen = torch.Generator().manual_seed(cfg.seed * 100_003 + trial)
        s = out[k]
        q = s[lay.qpos]
        a = g.task.scene.object_qpos
        if a >= 0:
            q[a : a + 2] += (torch.rand(2, generator=gen, dtype=torch.float64) * 2 - 1) * cfg.object_shift
            yaw = float((torch.rand(1, generator=gen) * 2 - 1) * cfg.object_yaw)
            turn = torch.tensor([math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)], dtype=torch.float64)
            q[a + 3 : a + 7] = quat_mul(turn, q[a + 3 : a + 7])
        for adr in g.task.scene.hand_qpos.values():
            idx = torch.as_tensor(adr)
            q[idx] += torch.randn(len(idx), generator=gen, dtype=torch.float64) * cfg.joint_noise
        s[lay.qpos] = q
    return out


def first_episodes_of(
    model: ActorCritic | None, env: TaskVecEnv, obs: torch.Tensor,
    on_step: Callable[[Any, torch.Tensor], None] | None = None, deterministic: bool = True,
) -> tuple[torch.Tensor, torch.Tensor]:  # fmt: skip
    """Step `env` (its schedule set, its episodes just started with observations `obs`) with `model`'s
    deterministic actions (`deterministic` False: sampled; `model` None: the expert's own) until every
    env's first episode has ended; the (N,) success mask and lengths [steps]. `on_step(step_result,
    alive)` sees each step, `alive` the envs whose first episode it still belongs to."""
    n = env.num_envs
    alive, ok = torch.ones(n, dtype=torch.bool), torch.zeros(n, dtype=torch.bool)
    length = torch.zeros(n, dtype=torch.long)
    while alive.any():
        action = model.act(obs, deterministic=deterministic)[0] if model is not None else env.expert_action()
        out = env.step(action)
        if on_step is not None:
            on_step(out, alive)
        ok |= out.success & alive
        length += alive.long()
        alive &= ~out.done
        obs = out.obs
    return ok, length


def evaluate(model: ActorCritic | None, env_factory, cfg: EvalConfig = EvalConfig()) -> EvalResult:
    """Run `cfg.trials` evaluation episodes of `model` in envs from `env_factory(n)` (one task).
    `model` None: the expert's own actions (the Retarget baseline: its physics replay, unsupported)."""
    errors, successes, lengths, strict = [], [], [], []
    window = 0
    for first in range(0, cfg.trials, cfg.batch):
        n = min(cfg.batch, cfg.trials - first)
        env: TaskVecEnv = env_factory(n)
        window = env.groups[0].task.num_frames - 1
        env.schedule = Schedule.evaluation()
        obs = env.reset_at(torch.zeros(n, dtype=torch.long), perturbed_states(env, cfg, first, n))
        pe, oe = [[] for _ in range(n)], [[] for _ in range(n)]

        def record(out, alive: torch.Tensor, pe=pe, oe=oe) -> None:
            for i in torch.nonzero(alive).flatten().tolist():
                pe[i].append(float(out.pe[i]))
                oe[i].append(float(out.oe[i]))

        ok, length = first_episodes_of(model, env, obs, record)
        env.close()
        for i in range(n):
            errors.append((np.array(pe[i]), np.array(oe[i])))
            strict.append(bool(ok[i]) and episode_success(np.array(pe[i]), np.array(oe[i]), pos_tol=0.02))
        successes += ok.tolist()
        lengths += length.tolist()
    # failed episodes enter the metrics as failures whatever their errors so far
    failed = (np.array([np.inf]), np.array([np.inf]))
    metrics = summarise([e if s else failed for e, s in zip(errors, successes, strict=True)])
    return EvalResult(metrics, float(np.mean(strict)), np.array(successes), np.array(lengths), window)


@dataclasses.dataclass
class FromFrames:
    """Episodes of the policy alone started at every `every`-th frame of a task, in the expert's state
    there (unperturbed), deterministic, with the evaluation's test: where along the demonstration the
    policy loses the object. All arrays (K,), one entry per start frame."""

    every: int
    starts: np.ndarray  # start frames
    lengths: np.ndarray  # control steps each episode lasted
    remaining: np.ndarray  # steps from the start frame to the window's end (a success lasts all of them)
    successes: np.ndarray  # bool: reached the window's end within the test

    def as_dict(self) -> dict[str, Any]:
        return {"every": self.every, "starts": self.starts.tolist(), "lengths": self.lengths.tolist(),
                "remaining": self.remaining.tolist(), "successes": self.successes.tolist()}  # fmt: skip

    def summary(self) -> str:
        """One line: the median steps lasted and the starts that reached the window's end."""
        return (f"median {int(np.median(self.lengths))} steps, reaching the window's end from "
                f"{int(self.successes.sum())} of {len(self.starts)} starts")  # fmt: skip


def from_frames(model: ActorCritic | None, env_factory, every: int = 10, batch: int = 256) -> FromFrames:
    """Run `model` (None: the expert's own actions, i.e. the Retarget replay) from frames 0, `every`,
    2 `every`, ... of the single task of `env_factory(n)`'s envs; see `FromFrames`. Frame 0's episode
    is the evaluation's trial 0."""
    if every < 1:
        raise ValueError(f"every must be a positive number of frames, got {every}")
    probe: TaskVecEnv = env_factory(1)
    window = probe.groups[0].task.num_frames - 1
    probe.close()
    starts = np.arange(0, window, every)
    lengths, successes = np.zeros(len(starts), dtype=np.int64), np.zeros(len(starts), dtype=bool)
    for first in range(0, len(starts), batch):
        idx = starts[first : first + batch]
        n = len(idx)
        env: TaskVecEnv = env_factory(n)
        env.schedule = Schedule.evaluation()
        ok, length = first_episodes_of(model, env, env.reset_at(torch.as_tensor(idx)))
        env.close()
        lengths[first : first + n], successes[first : first + n] = length.numpy(), ok.numpy()
    return FromFrames(every, starts, lengths, window - starts, successes)


def rollout_qpos(model: ActorCritic, env: TaskVecEnv) -> tuple[np.ndarray, bool]:
    """Evaluation trial 0 (unperturbed, deterministic) in `env` (one env, one task): the scene's
    qpos (K, nq) after each control step until the episode ends, and whether it succeeded. The last
    step's state is not in it (the env resets at once)."""
    env.schedule = Schedule.evaluation()
    obs = env.reset_at(torch.zeros(1, dtype=torch.long))
    g = env.groups[0]
    qpos_slice = g.backend.state_layout.qpos
    frames = []
    while True:
        action, _, _ = model.act(obs, deterministic=True)
        out = env.step(action)
        if bool(out.done[0]):
            return np.stack(frames) if frames else np.zeros((0, g.task.scene.model.nq)), bool(out.success[0])
        frames.append(g.backend.get_state()[0, qpos_slice].numpy().copy())
        obs = out.obs
