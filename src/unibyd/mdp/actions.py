"""The unified action space: the same size for every hand and task, in [-1, 1].

Layout: one block per hand slot (`SLOTS`: right, then left; a one-hand task leaves the other slot
unused), each `6 + D_max` wide:

- `[0:6]` the wrist joints (tx, ty, tz, rx, ry, rz), **relative**: the wrist target of the step is
  the wrist's current joint position plus `a * v_max * dt` (`v_max` = `wrist_speed` [m/s] for the
  translations, `wrist_ang_speed` [rad/s] for the rotations). A relative wrist keeps millimetre
  resolution over any workspace.
- `[6:6 + D_h]` the finger actuators in the hand model's actuator order, **absolute**: the target is
  the actuator's control range mapped linearly onto [-1, 1]; `[6 + D_h:]` is padding (ignored).

The expert action `Δa^E` is the expert's next targets in this space: the wrist offset from the current
wrist to the expert's next wrist pose (clipped to [-1, 1]), the normalised finger targets (with the
grip preload). Executed at `beta = 1`, it reproduces the physics replay (`sim.replay`) exactly as long
as the expert's wrist moves less than `v_max dt` per step.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import torch
from torch import Tensor

from unibyd.errors import UniBYDError
from unibyd.sim.scene import Scene
from unibyd.sim.state import hand_actuators

SLOTS: tuple[str, ...] = ("right", "left")
"""Hand slots of the unified spaces, in order."""
D_MAX = 22
"""`D_max`: finger degrees of freedom every hand slot holds (the paper's value)."""
WRIST = 6


class SpaceError(UniBYDError, ValueError):
    """A hand or task does not fit the unified observation / action space."""


@dataclasses.dataclass(frozen=True)
class ActionConfig:
    """How a unified action commands a hand."""

    wrist_speed: float = 2.0
    """Wrist translation speed [m/s] of a full action (|a| = 1)."""
    wrist_ang_speed: float = 30.0
    """Wrist rotation speed [rad/s] (per wrist joint) of a full action. Near the Euler chain's gimbal
    configuration the wrist joints of a GRAB demo turn at up to 14 rad/s while the hand turns slowly
    (Shadow, cubesmall_lift, frames 1000-1004); at 12 rad/s the clipped expert action fell behind and
    only 16 of 67 start frames succeeded at beta = 1, at 30 rad/s all 67 do."""
    d_max: int = D_MAX
    """Finger action slots per hand."""
    explore_wrist_speed: float = 0.1
    """Initial exploration noise of the wrist translation [m/s]: the policy's initial standard
    deviation is this over `wrist_speed` (0.05 by default, 3.3 mm per 30 Hz step). See
    `exploration_std`."""
    explore_wrist_ang_speed: float = 0.9
    """Initial exploration noise of the wrist rotation [rad/s] (0.03 of `wrist_ang_speed`, 1.7 deg per
    30 Hz step)."""
    explore_fingers: float = 0.1
    """Initial exploration noise of the finger targets, as a fraction of each control half-range."""


def exploration_std(cfg: ActionConfig) -> Tensor:
    """The policy's initial standard deviation per unified action (A,), from the exploration noise
    in physical units (`cfg.explore_*`).

    Why not one value for every dimension (ManipTrans: log-std -1, sigma 0.37): a full wrist action
    is `wrist_speed` (2 m/s, 6.7 cm per 30 Hz step) so that the expert's fastest moves fit, while its
    median action is 0.04-0.05 (synthetic gripper lift and GRAB cubesmall_lift / Panda). At sigma 0.37
    the noise is 2.5 cm and 21 deg per step, 7-10x the signal: measured (synthetic gripper lift,
    64 envs), no policy took over as the shadow engine faded (training SR 0.05-0.13 at beta = 0,
    evaluation SR 0). With these defaults (sigma 0.05 / 0.03 / 0.1), the trainer's behaviour-cloning
    term and the policy's own actions stored (`rl.ppo.PPOConfig.c_bc`, `shadow.ShadowConfig`), the
    same run reaches evaluation SR 0.94-1.0 (docs/train.md). A CPU run makes ~10 gradient steps per
    epoch, too few for the learned log-std to travel from 0.37 to 0.05 by itself (Adam moves it ~lr
    per step)."""
    width = WRIST + cfg.d_max
    std = torch.full((len(SLOTS) * width,), cfg.explore_fingers)
    for slot in range(len(SLOTS)):
        s = slot * width
        std[s : s + 3] = cfg.explore_wrist_speed / cfg.wrist_speed
        std[s + 3 : s + 6] = cfg.explore_wrist_ang_speed / cfg.wrist_ang_speed
    return std


def blend(policy: Tensor, expert: Tensor, beta: Tensor | float) -> Tensor:
    """The shadow engine's executed action `Δa_exec = (1 - beta) Δa^π + beta Δa^E`; `beta` scalar or (N,)."""
    b = torch.as_tensor(beta, dtype=policy.dtype, device=policy.device)
    if b.ndim == 1:
        b = b[:, None]
    return (1.0 - b) * policy + b * expert


class ActionSpace:
    """Unified actions (N, A) <-> actuator targets (N, nu) of one scene."""

    def __init__(self, scene: Scene, cfg: ActionConfig, dt: float) -> None:
        self.cfg = cfg
        self.width = WRIST + cfg.d_max
        self.size = len(SLOTS) * self.width
        model = scene.model
        self.nu = int(model.nu)
        self.mask = torch.zeros(self.size, dtype=torch.bool)
        step = np.array([cfg.wrist_speed] * 3 + [cfg.wrist_ang_speed] * 3) * dt
        self.wrist_step = torch.as_tensor(step, dtype=torch.float32)
        self.sides: list[tuple[str, int]] = []  # (side, slot block start)
        self.wrist_ids: dict[str, Tensor] = {}
        self.finger_ids: dict[str, Tensor] = {}
        self.finger_lo: dict[str, Tensor] = {}
        self.finger_half: dict[str, Tensor] = {}
        for side, ids in hand_actuators(scene).items():
            if side not in SLOTS:
                raise SpaceError(f"hand side {side!r} has no slot; slots: {SLOTS}")
            hand = scene.hands[side]
            fingers = ids[hand.finger_actuators]
            if len(fingers) > cfg.d_max:
                raise SpaceError(
                    f"hand {hand.name!r} has {len(fingers)} finger actuators, more than D_max = {cfg.d_max}; "
                    f"raise --action.d-max (and --obs.d-max)"
                )
            unlimited = [model.actuator(int(a)).name for a in fingers if not model.actuator_ctrllimited[a]]
            if unlimited:
                raise SpaceError(f"hand {hand.name!r}: actuators {unlimited} have no control range to normalise")
            start = SLOTS.index(side) * self.width
            self.sides.append((side, start))
            self.wrist_ids[side] = torch.as_tensor(ids[hand.wrist_actuators])
            self.finger_ids[side] = torch.as_tensor(fingers)
            lo, hi = model.actuator_ctrlrange[fingers].T
            self.finger_lo[side] = torch.as_tensor((hi + lo) / 2, dtype=torch.float32)
            self.finger_half[side] = torch.as_tensor((hi - lo) / 2, dtype=torch.float32)
            self.mask[start : start + WRIST + len(fingers)] = True

    def clipped_steps(self, wrist_qpos: dict[str, Tensor]) -> int:
        """Steps of an expert's wrist trajectories (side -> (T, 6)) that move farther than a full action."""
        over = [((q[1:] - q[:-1]).abs() > self.wrist_step * (1 + 1e-6)).any(-1) for q in wrist_qpos.values()]
        return int(torch.stack(over).any(0).sum()) if over else 0

    def decode(self, action: Tensor, wrist_qpos: dict[str, Tensor]) -> Tensor:
        """Actuator targets (N, nu) from actions (N, A) (clipped to [-1, 1]) and each hand's current
        wrist joint positions (N, 6)."""
        a = action.clamp(-1.0, 1.0)
        ctrl = torch.zeros((a.shape[0], self.nu), dtype=torch.float32)
        for side, s in self.sides:
            nf = len(self.finger_ids[side])
            ctrl[:, self.wrist_ids[side]] = wrist_qpos[side] + a[:, s : s + WRIST] * self.wrist_step
            ctrl[:, self.finger_ids[side]] = (
                self.finger_lo[side] + a[:, s + WRIST : s + WRIST + nf] * self.finger_half[side]
            )
        return ctrl

    def encode(
        self, wrist_target: dict[str, Tensor], finger_ctrl: dict[str, Tensor], wrist_qpos: dict[str, Tensor]
    ) -> Tensor:
        """Actions (N, A) that command the wrist targets (N, 6) and finger targets (N, nu_f) from the
        current wrist joint positions (N, 6); clipped to [-1, 1], zero in the padding."""
        n = next(iter(wrist_qpos.values())).shape[0]
        out = torch.zeros((n, self.size), dtype=torch.float32)
        for side, s in self.sides:
            nf = len(self.finger_ids[side])
            out[:, s : s + WRIST] = (wrist_target[side] - wrist_qpos[side]) / self.wrist_step
            out[:, s + WRIST : s + WRIST + nf] = (finger_ctrl[side] - self.finger_lo[side]) / self.finger_half[side]
        return out.clamp(-1.0, 1.0)
