"""The runtime loop: the policy driving a robot at a fixed rate, as in the paper's deployment (20 Hz
once the arm has brought the hand to the relative initial pose).

Each tick `t` (expert frame `t`): read the robot; pose the reading in the scene (`deploy.twin`) for
the observation and the checks; stop on a failure (`deploy.safety`) or at the trajectory's last frame
(success: the object stayed within the evaluation's 3 cm / 30 deg of the expert all the way); else ask
the policy, clamp, decode to joint targets, rate-limit the finger targets, send, and wait for the next
tick. The policy is any `obs (1, O) -> action (1, A)`: an `ActorCritic`'s deterministic mean
(`torch_policy`) or an exported ONNX graph (`deploy.export.OnnxPolicy`).

**Boundary-loss-aware clamping.** Training's bound loss keeps the action mean within `mu_bound`
(1.1) and the environment executes `clip(a, -1, 1)`; the loop executes the same clip, so a trained
policy meets no new saturation, and it counts the action entries beyond `mu_bound`: the policy
leaving the region its bound loss trained it in (a sign of observations unlike training's).

The rate is the task's control rate (the expert's fps, the relative wrist actions are steps of
`v_max * dt`); to run at the paper's 20 Hz, prepare and train the task at `--fps 20`.
"""

from __future__ import annotations

import dataclasses
import time
from collections import Counter
from collections.abc import Callable
from typing import Any

import numpy as np
import torch

from unibyd.deploy.robot import Reading, Robot
from unibyd.deploy.safety import FAILURES, FAULTS, Monitor, SafetyConfig
from unibyd.deploy.twin import Twin
from unibyd.errors import UniBYDError
from unibyd.mdp.actions import ActionConfig, ActionSpace
from unibyd.mdp.observations import ObsConfig
from unibyd.mdp.task import Task
from unibyd.sim.state import hand_actuators

Policy = Callable[[torch.Tensor], Any]
"""obs (1, O) float32 -> action (1, A) (tensor or array)."""


class DeployError(UniBYDError, ValueError):
    """The runtime loop cannot run this policy on this robot as configured."""


@dataclasses.dataclass(frozen=True)
class RuntimeConfig:
    """How the loop runs."""

    rate_hz: float | None = None
    """Control rate; None: the task's (its expert's fps). Any other value is refused (see the module docstring)."""
    realtime: bool = True
    """Wait for each tick's slot (a real robot); False: run as fast as the robot answers (the simulator)."""
    mu_bound: float = 1.1
    """The bound loss's bound (`PPOConfig.mu_bound`): action entries beyond it are counted."""
    safety: SafetyConfig = SafetyConfig()


@dataclasses.dataclass
class TrialReport:
    """One trial of the loop."""

    outcome: str
    """`success`, a failure of the taxonomy (`safety.FAILURES`) or a fault (`safety.FAULTS`)."""
    detail: str
    ticks: int
    """Control steps sent."""
    frames: int
    """Expert frames of the task (a success reaches the last)."""
    max_pe: float
    """Largest object position error [m] seen."""
    max_oe: float
    """Largest object orientation error [rad] seen."""
    out_of_bound: int
    """Action entries beyond `mu_bound` (before the clip)."""
    clipped: int
    """Action entries beyond [-1, 1] (clipped)."""
    rate_limited: int
    """Finger targets held back by the rate limiter."""
    overruns: int
    """Ticks that took longer than the period (realtime only)."""

    @property
    def success(self) -> bool:
        return self.outcome == "success"


def torch_policy(model: torch.nn.Module) -> Policy:
    """An `ActorCritic`'s deterministic action (its mean) as a loop policy."""

    def act(obs: torch.Tensor) -> torch.Tensor:
        return model.act(obs, deterministic=True)[0]  # type: ignore[operator]

    return act


def _finite(reading: Reading) -> bool:
    arrays = [reading.obj_pos, reading.obj_quat, *(h.qpos for h in reading.hands.values())]
    arrays += [x for x in [reading.obj_vel, *(h.qvel for h in reading.hands.values())] if x is not None]
    return bool(all(np.isfinite(np.asarray(a, dtype=np.float64)).all() for a in arrays)) and np.isfinite(reading.time)


class RuntimeLoop:
    """`policy` driving `robot` through `task` (one trial per `run`)."""

    def __init__(
        self,
        task: Task,
        policy: Policy,
        robot: Robot,
        obs: ObsConfig = ObsConfig(),
        action: ActionConfig = ActionConfig(),
        cfg: RuntimeConfig = RuntimeConfig(),
    ) -> None:
        dt = task.targets.dt
        if cfg.rate_hz is not None and abs(cfg.rate_hz * dt - 1.0) > 0.01:
            raise DeployError(
                f"the policy was trained at {1 / dt:g} Hz (the task's expert fps); the loop cannot run it at "
                f"{cfg.rate_hz:g} Hz: prepare and train the task with --fps {cfg.rate_hz:g}"
            )
        self.task, self.policy, self.robot, self.cfg, self.dt = task, policy, robot, cfg, dt
        self.twin = Twin(task, obs)
        self.monitor = Monitor(task, cfg.safety)
        self.actions = ActionSpace(task.scene, action, dt)
        self.acts = hand_actuators(task.scene)
        model = task.scene.model
        self.ctrl_lo = torch.as_tensor(model.actuator_ctrlrange[:, 0], dtype=torch.float32)
        self.ctrl_hi = torch.as_tensor(model.actuator_ctrlrange[:, 1], dtype=torch.float32)
        self.limited = torch.as_tensor(model.actuator_ctrllimited.astype(bool))
        fingers = torch.zeros(model.nu, dtype=torch.bool)
        for ids in self.actions.finger_ids.values():
            fingers[ids] = True
        self.fingers = fingers
        self.max_step = (self.ctrl_hi - self.ctrl_lo) * cfg.safety.finger_rate * dt
        self.frame = 0
        self.reading: Reading | None = None

    def _targets(self, action: torch.Tensor, last: torch.Tensor | None) -> tuple[torch.Tensor, int]:
        """Actuator targets (nu,) of a clipped action (1, A), within control ranges, finger targets
        rate-limited against `last`; and how many were held back."""
        sim = self.twin.tensors
        ctrl = self.actions.decode(action, {s: h.wrist_qpos for s, h in sim.hands.items()})[0]
        ctrl = torch.where(self.limited, ctrl.clamp(self.ctrl_lo, self.ctrl_hi), ctrl)
        held = 0
        if last is not None:
            step = (ctrl - last).clamp(-self.max_step, self.max_step)
            limited = self.fingers & (step != ctrl - last)
            held = int(limited.sum())
            ctrl = torch.where(self.fingers, last + step, ctrl)
        return ctrl, held

    def run(self, progress: Callable[[int], None] | None = None) -> TrialReport:
        """One trial from the robot's current state (the trajectory's frame 0) to success or failure."""
        self.twin.reset()
        frames = self.task.targets.num_frames
        counts: Counter[str] = Counter()
        max_pe = max_oe = 0.0
        last: torch.Tensor | None = None
        outcome, detail = "success", f"followed the expert's object for all {frames} frames"
        next_tick = time.monotonic()
        self.frame = 0
        for t in range(frames):
            self.frame = t
            reading = self.robot.read()
            self.reading = reading
            if not _finite(reading) or set(reading.hands) != set(self.task.scene.hands):
                outcome, detail = "robot_fault", f"unusable reading at frame {t} (non-finite values or wrong hands)"
                break
            try:
                obs = self.twin.observe(reading, t, None if last is None else last.numpy())
            except ValueError as e:
                outcome, detail = "robot_fault", f"reading at frame {t} does not fit the scene: {e}"
                break
            pe, oe = self.monitor.errors(self.twin.tensors, t)
            max_pe, max_oe = max(max_pe, pe), max(max_oe, oe)
            failure = self.monitor.check(self.twin.tensors, self.twin.penetration(), t, (pe, oe))
            if failure is not None:
                outcome, detail = failure
                break
            if t == frames - 1:
                break
            action = torch.as_tensor(np.asarray(self.policy(obs)), dtype=torch.float32).reshape(1, -1)
            if not torch.isfinite(action).all():
                outcome, detail = "policy_fault", f"non-finite action at frame {t}"
                break
            used = action[:, self.actions.mask]
            counts["out_of_bound"] += int((used.abs() > self.cfg.mu_bound).sum())
            counts["clipped"] += int((used.abs() > 1.0).sum())
            ctrl, held = self._targets(action.clamp(-1.0, 1.0), last)
            counts["rate_limited"] += held
            self.robot.send({side: ctrl[ids].numpy().copy() for side, ids in self.acts.items()})
            counts["ticks"] += 1
            last = ctrl
            if progress is not None:
                progress(t)
            if self.cfg.realtime:
                next_tick += self.dt
                wait = next_tick - time.monotonic()
                if wait > 0:
                    time.sleep(wait)
                else:
                    counts["overruns"] += 1
                    next_tick = time.monotonic()
        if outcome in FAILURES + FAULTS:
            self.robot.stop(f"{outcome}: {detail}")
        return TrialReport(
            outcome, detail, counts["ticks"], frames, max_pe, max_oe,
            counts["out_of_bound"], counts["clipped"], counts["rate_limited"], counts["overruns"],
        )  # fmt: skip


def tally(reports: list[TrialReport]) -> dict[str, Any]:
    """Success rate and the failure taxonomy over trials: counts and shares of each outcome, and the
    loop's counters summed."""
    n = max(len(reports), 1)
    outcomes = Counter(r.outcome for r in reports)
    return {
        "trials": len(reports),
        "SR": outcomes["success"] / n,
        "outcomes": {k: outcomes[k] for k in ("success", *FAILURES, *FAULTS)},
        "shares": {k: outcomes[k] / n for k in (*FAILURES, *FAULTS)},
        "out_of_bound": sum(r.out_of_bound for r in reports),
        "clipped": sum(r.clipped for r in reports),
        "rate_limited": sum(r.rate_limited for r in reports),
        "overruns": sum(r.overruns for r in reports),
    }
