"""Evaluation as the paper defines it: the policy alone (`beta = 0`, no support, deterministic
actions), episodes from frame 0, the object within 3 cm and 30 deg of the expert at every step;
SR, PE, OE (`bench.metrics`: PE 3 cm and OE 30 deg when nothing succeeds) and SR at ManipTrans's
stricter 2 cm gate. 1,000 trials by default, as the paper.

**Trials differ the way a real robot's would** (`EvalConfig`; a deterministic policy in a
deterministic simulator would otherwise give one episode 1,000 times), within what the 3 cm / 30 deg
test allows:

- the start: the object shifted by up to `object_shift` in x and y and turned by up to `object_yaw`
  about the vertical (the object's error at frame 0 is then at most 1.4 cm and 10 deg of the test's
  3 cm and 30 deg); the wrist moved by a normal `wrist_shift` per axis, every hinge joint of the hand
  (wrist rotations included) by a normal `joint_noise`, every finger slide joint by `slide_noise`,
  all clamped to the joints' ranges;
- the object's weight: scaled by a uniform factor in `1 +- mass_range` (an extra vertical force at its
  centre of mass; its inertia is not changed);
- the observation: the object's position as observed carries a fresh normal `obs_object_noise` every
  step, the finger joints `obs_joint_noise` (a pose tracker's and encoders' noise; the physics is not
  perturbed);
- the control: in a share `delay_share` of the trials every action reaches the hand one control step
  late (the first step's action acts at once).

Not perturbed (yet): the friction, which every env of a backend shares (`Backend.set_geom_friction`);
per-trial friction needs per-env models.

Each trial's perturbation depends only on its stream, seed and index (`trial_seed`): the final
evaluation (`stream = "test"`), the checkpoint selection (`"validation"`) and the periodic checks
during training (`"periodic"`) draw from disjoint streams, so a checkpoint chosen on validation trials
is never chosen on a test trial. `EvalConfig.nominal()` is the unperturbed start (every trial the
same: the expert's state at frame 0).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from typing import Any, Literal

import mujoco
import numpy as np
import torch

from unibyd.bench.metrics import Metrics, episode_success, summarise
from unibyd.mdp.curriculum import Schedule
from unibyd.mdp.env import ObsNoise, TaskVecEnv
from unibyd.rl.networks import ActorCritic
from unibyd.sim.quat import quat_mul

Stream = Literal["test", "validation", "periodic"]
STREAMS: tuple[Stream, ...] = ("test", "validation", "periodic")


@dataclasses.dataclass(frozen=True)
class EvalConfig:
    """The evaluation trials and their perturbations (see the module docstring)."""

    trials: int = 1000
    """Evaluation episodes (the paper: 1,000)."""
    seed: int = 0
    """Seed of the perturbations."""
    stream: Stream = "test"
    """Which disjoint stream of perturbations: `test` (final evaluations), `validation` (choosing a
    checkpoint), `periodic` (the checks during training)."""
    object_shift: float = 0.01
    """Maximum object offset in x and y [m] (uniform)."""
    object_yaw: float = math.radians(10.0)
    """Maximum object turn about the vertical [rad] (uniform)."""
    wrist_shift: float = 0.005
    """Standard deviation of the wrist's start offset per axis [m]."""
    joint_noise: float = 0.02
    """Standard deviation of every hinge joint's start offset (wrist rotations, fingers) [rad]."""
    slide_noise: float = 0.002
    """Standard deviation of every finger slide joint's start offset (a gripper's jaws) [m]."""
    mass_range: float = 0.2
    """The object's weight is scaled by a uniform factor in [1 - this, 1 + this]."""
    obs_object_noise: float = 0.002
    """Standard deviation of the observed object position's noise, fresh every step [m]."""
    obs_joint_noise: float = 0.005
    """Standard deviation of the observed finger joints' noise, fresh every step [rad] or [m]."""
    delay_share: float = 0.5
    """Share of the trials whose actions reach the hand one control step late."""
    batch: int = 256
    """Trials run side by side."""

    @classmethod
    def nominal(cls, trials: int = 1, **kw: Any) -> EvalConfig:
        """Every trial from the expert's state at frame 0, unperturbed (the episode `from_frames`
        starts at frame 0)."""
        zero = cls(trials=trials, object_shift=0.0, object_yaw=0.0, wrist_shift=0.0, joint_noise=0.0, slide_noise=0.0,
                   mass_range=0.0, obs_object_noise=0.0, obs_joint_noise=0.0, delay_share=0.0)  # fmt: skip
        return dataclasses.replace(zero, **kw)


def trial_seed(cfg: EvalConfig, trial: int) -> int:
    """The seed of one trial's perturbation: distinct (stream, seed, trial) give independent streams."""
    entropy = [STREAMS.index(cfg.stream), cfg.seed, trial]
    return int(np.random.SeedSequence(entropy).generate_state(1, dtype=np.uint64)[0] >> np.uint64(1))


@dataclasses.dataclass(frozen=True)
class Perturbations:
    """One batch of trials' perturbations: start states (n, nstate), weight factors (n,), which trials'
    actions are delayed (n,) bool, and the observation noise (`mdp.env.ObsNoise`)."""

    states: torch.Tensor
    weight: torch.Tensor
    delayed: torch.Tensor
    noise: ObsNoise | None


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


def _joint_kinds(model: mujoco.MjModel, adr: list[int]) -> np.ndarray:
    """(len(adr),) bool: the qpos addresses that belong to slide joints."""
    slide = {int(model.jnt_qposadr[j]) for j in range(model.njnt) if model.jnt_type[j] == mujoco.mjtJoint.mjJNT_SLIDE}
    return np.array([a in slide for a in adr], dtype=bool)


def perturbed_states(env: TaskVecEnv, cfg: EvalConfig, first: int, n: int) -> torch.Tensor:
    """Start states (n, nstate) at frame 0 of the env's (single) task, trials `first .. first+n-1`."""
    return perturbations(env, cfg, first, n).states


def perturbations(env: TaskVecEnv, cfg: EvalConfig, first: int, n: int) -> Perturbations:
    """The perturbations of trials `first .. first+n-1` of the env's (single) task (module docstring)."""
    g = env.groups[0]
    scene = g.task.scene
    model = scene.model
    lay = g.backend.state_layout
    out = g.e.states[0].clone().expand(n, -1).clone()
    weight, delayed = torch.ones(n), torch.zeros(n, dtype=torch.bool)
    steps = g.task.num_frames
    obj_noise = torch.zeros((n, steps, 3))
    joint_noise = {side: torch.zeros((n, steps, len(h.joint_pos[0]))) for side, h in g.backend.tensors.hands.items()}
    a = scene.object_qpos
    sides = {}  # per hand: qpos addresses, start-offset std, joint limits (the same for every trial)
    for side, adr in scene.hand_qpos.items():
        std = np.where(_joint_kinds(model, list(adr)), cfg.slide_noise, cfg.joint_noise)
        std[:3] = cfg.wrist_shift  # the wrist's tx, ty, tz
        joints = [_joint_of(model, int(i)) for i in adr]
        lo, hi = (torch.as_tensor(x) for x in model.jnt_range[joints].T)
        limited = torch.as_tensor(model.jnt_limited[joints].astype(bool))
        sides[side] = (torch.as_tensor(adr), torch.as_tensor(std), lo, hi, limited)
    for k in range(n):
        # every draw is made whatever its scale, start offsets first, so that a trial's start is the
        # same under any setting of the other perturbations
        gen = torch.Generator().manual_seed(trial_seed(cfg, first + k))
        u = torch.rand(5, generator=gen, dtype=torch.float64) * 2 - 1
        q = out[k, lay.qpos]
        if a >= 0:
            q[a : a + 2] += u[:2] * cfg.object_shift
            yaw = float(u[2]) * cfg.object_yaw
            turn = torch.tensor([math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)], dtype=torch.float64)
            q[a + 3 : a + 7] = quat_mul(turn, q[a + 3 : a + 7])
            weight[k] = 1.0 + float(u[3]) * cfg.mass_range
        delayed[k] = bool(u[4] * 0.5 + 0.5 < cfg.delay_share)
        for idx, std, lo, hi, limited in sides.values():
            x = q[idx] + torch.randn(len(idx), generator=gen, dtype=torch.float64) * std
            q[idx] = torch.where(limited, x.clamp(lo, hi), x)
        out[k, lay.qpos] = q
        for side in sides:
            joint_noise[side][k] = torch.randn(joint_noise[side][k].shape, generator=gen) * cfg.obs_joint_noise
        obj_noise[k] = torch.randn((steps, 3), generator=gen) * cfg.obs_object_noise
    noisy = cfg.obs_object_noise > 0 or cfg.obs_joint_noise > 0
    return Perturbations(out, weight, delayed, ObsNoise(obj_noise, joint_noise) if noisy else None)


def _joint_of(model: mujoco.MjModel, qpos_adr: int) -> int:
    """The joint whose first qpos entry is `qpos_adr` (hand joints have one entry each)."""
    return int(np.flatnonzero(model.jnt_qposadr == qpos_adr)[0])


def first_episodes_of(
    model: ActorCritic | None, env: TaskVecEnv, obs: torch.Tensor,
    on_step: Callable[[Any, torch.Tensor], None] | None = None, deterministic: bool = True,
    delayed: torch.Tensor | None = None,
) -> tuple[torch.Tensor, torch.Tensor]:  # fmt: skip
    """Step `env` (its schedule set, its episodes just started with observations `obs`) with `model`'s
    deterministic actions (`deterministic` False: sampled; `model` None: the expert's own) until every
    env's first episode has ended; the (N,) success mask and lengths [steps]. `on_step(step_result,
    alive)` sees each step, `alive` the envs whose first episode it still belongs to. `delayed` (N,)
    bool: those envs execute each step the action of the step before (the first step's at once)."""
    n = env.num_envs
    alive, ok = torch.ones(n, dtype=torch.bool), torch.zeros(n, dtype=torch.bool)
    length = torch.zeros(n, dtype=torch.long)
    previous: torch.Tensor | None = None
    while alive.any():
        action = model.act(obs, deterministic=deterministic)[0] if model is not None else env.expert_action()
        if delayed is not None and delayed.any():
            late = action if previous is None else torch.where(delayed[:, None], previous, action)
            previous, action = action, late
        out = env.step(action)
        if on_step is not None:
            on_step(out, alive)
        ok |= out.success & alive
        length += alive.long()
        alive &= ~out.done
        obs = out.obs
    return ok, length


def start_trials(env: TaskVecEnv, cfg: EvalConfig, first: int, n: int) -> tuple[torch.Tensor, Perturbations]:
    """Start trials `first .. first+n-1` in the `n` envs of `env` (one task): the evaluation schedule,
    the perturbed start states, the observation noise and the weight's change (a vertical force at the
    object's centre of mass); the first observations (n, O) and the perturbations."""
    env.schedule = Schedule.evaluation()
    pert = perturbations(env, cfg, first, n)
    g = env.groups[0]
    g.obs_noise = pert.noise
    obs = env.reset_at(torch.zeros(n, dtype=torch.long), pert.states)
    if g.has_object and cfg.mass_range > 0:
        wrench = torch.zeros((n, 6))
        wrench[:, 2] = -(pert.weight - 1.0) * g.object_weight
        g.backend.set_object_wrench(wrench)
    return obs, pert


def evaluate(model: ActorCritic | None, env_factory, cfg: EvalConfig = EvalConfig()) -> EvalResult:
    """Run `cfg.trials` evaluation episodes of `model` in envs from `env_factory(n)` (one task).
    `model` None: the expert's own actions (the Retarget baseline: its physics replay, unsupported)."""
    errors, successes, lengths, strict = [], [], [], []
    window = 0
    for first in range(0, cfg.trials, cfg.batch):
        n = min(cfg.batch, cfg.trials - first)
        env: TaskVecEnv = env_factory(n)
        window = env.groups[0].task.num_frames - 1
        obs, pert = start_trials(env, cfg, first, n)
        pe, oe = [[] for _ in range(n)], [[] for _ in range(n)]

        def record(out, alive: torch.Tensor, pe=pe, oe=oe) -> None:
            for i in torch.nonzero(alive).flatten().tolist():
                pe[i].append(float(out.pe[i]))
                oe[i].append(float(out.oe[i]))

        ok, length = first_episodes_of(model, env, obs, record, delayed=pert.delayed)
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
    is the evaluation's nominal trial (`EvalConfig.nominal()`)."""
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
    """The nominal trial (`EvalConfig.nominal()`: unperturbed, deterministic) in `env` (one env, one task): the scene's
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
