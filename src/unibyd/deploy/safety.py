"""The runtime loop's safety checks and the paper's failure taxonomy (its real-world failure
analysis: hand-object collision 19 %, object drop 9 %, joint/workspace limit 7 %, table collision 3 %).

Each tick, on the measured state posed in the scene (`deploy.twin`):

- `joint_limit`: a joint measured beyond its range by more than `joint_tolerance`, a joint or the
  wrist faster than its speed limit, or the wrist outside the workspace (the expert's wrist path's
  bounding box grown by `workspace_margin`): the platform's emergency stop;
- `table_collision`: the hand's geometry more than `table_penetration` into the table: stop;
- the object off the expert's path (the evaluation's fixed test, `PE > 3 cm or OE > 30 deg`) is
  `hand_object_collision` before the expert has lifted the object (`lift_height` above its start
  height: no grasp is established yet, so the hand knocked or pushed it) and `object_drop` after
  (the grip did not carry it).

Faults outside the taxonomy end a trial too: `policy_fault` (a non-finite action) and `robot_fault`
(a non-finite or misshapen reading).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import torch

from unibyd.bench.metrics import POS_TOL_M, ROT_TOL_RAD
from unibyd.mdp.task import Task
from unibyd.sim.quat import quat_angle
from unibyd.sim.state import hand_dofs
from unibyd.sim.tensors import SimTensors

FAILURES = ("hand_object_collision", "object_drop", "joint_limit", "table_collision")
"""The paper's failure taxonomy, in its order."""
FAULTS = ("policy_fault", "robot_fault")


@dataclasses.dataclass(frozen=True)
class SafetyConfig:
    """Limits of the runtime loop (SI units)."""

    joint_tolerance: float = 0.05
    """A joint this far beyond its range [rad] / [m] is a limit violation."""
    max_joint_speed: float = 20.0
    """Fastest finger joint [rad/s] (prismatic: m/s x 10)."""
    max_wrist_speed: float = 4.0
    """Fastest wrist translation [m/s] (a full action on all three axes: 3.5 m/s, `ActionConfig.wrist_speed`)."""
    max_wrist_ang_speed: float = 45.0
    """Fastest wrist rotation joint [rad/s] (a full action: 30, `ActionConfig.wrist_ang_speed`)."""
    workspace_margin: float = 0.15
    """Allowed distance of the wrist beyond the bounding box of the expert's wrist path [m]."""
    table_penetration: float = 0.005
    """Hand-table penetration that counts as a collision [m]."""
    finger_rate: float = 8.0
    """Fastest change of a finger target, in control ranges per second (a rate limiter on the
    commands, not a failure)."""
    pos_tol: float = POS_TOL_M
    """Object position error that ends a trial [m] (the evaluation's, 3 cm)."""
    rot_tol: float = ROT_TOL_RAD
    """Object orientation error that ends a trial [rad] (the evaluation's, 30 deg)."""
    lift_height: float = 0.01
    """The expert's object this far above its start height [m] means a grasp is established."""


class Monitor:
    """Failure detection for one task: `check(tensors, penetration, frame)` -> category or None."""

    def __init__(self, task: Task, cfg: SafetyConfig) -> None:
        self.cfg = cfg
        e = task.targets
        self.targets = e
        m = task.scene.model
        self.ranges: dict[str, torch.Tensor] = {}
        self.limited: dict[str, torch.Tensor] = {}
        self.prismatic: dict[str, torch.Tensor] = {}
        self.box: dict[str, tuple[torch.Tensor, torch.Tensor]] = {}
        for side, dofs in hand_dofs(task.scene).items():
            ids = m.dof_jntid[dofs[6:]]  # the finger joints (1-dof each), hand-model order
            self.ranges[side] = torch.as_tensor(m.jnt_range[ids], dtype=torch.float32)
            self.limited[side] = torch.as_tensor(m.jnt_limited[ids].astype(bool))
            self.prismatic[side] = torch.as_tensor(m.jnt_type[ids] == 2)
            path = e.hands[side].wrist_pos
            self.box[side] = (path.min(0).values - cfg.workspace_margin, path.max(0).values + cfg.workspace_margin)
        self.lifted = (e.obj_pos[:, 2] - e.obj_pos[0, 2]) > cfg.lift_height  # (T,) the expert holds it up

    def limits(self, sim: SimTensors) -> str | None:
        """Why the measured hand state violates a limit (a description), or None."""
        c = self.cfg
        for side, h in sim.hands.items():
            q, lo, hi = h.joint_pos[0], self.ranges[side][:, 0], self.ranges[side][:, 1]
            over = self.limited[side] & ((q < lo - c.joint_tolerance) | (q > hi + c.joint_tolerance))
            if over.any():
                j = int(torch.nonzero(over)[0])
                return f"{side} finger joint {j} at {float(q[j]):.3f}, range [{float(lo[j]):.3f}, {float(hi[j]):.3f}]"
            speed = h.joint_vel[0].abs() * torch.where(self.prismatic[side], 10.0, 1.0)
            if speed.numel() and float(speed.max()) > c.max_joint_speed:
                j = int(speed.argmax())
                return f"{side} finger joint {j} moving at {float(speed[j]):.1f} (limit {c.max_joint_speed})"
            v, w = float(h.wrist_qvel[0, :3].norm()), float(h.wrist_qvel[0, 3:].abs().max())
            if v > c.max_wrist_speed or w > c.max_wrist_ang_speed:
                return f"{side} wrist moving at {v:.2f} m/s, {w:.1f} rad/s"
            lo_b, hi_b = self.box[side]
            p = h.wrist_pos[0]
            if ((p < lo_b) | (p > hi_b)).any():
                return f"{side} wrist at {np.round(p.numpy(), 3).tolist()} outside the workspace"
        return None

    def check(
        self, sim: SimTensors, penetration: dict[str, tuple[float, float]], frame: int,
        errors: tuple[float, float] | None = None,
    ) -> tuple[str, str] | None:  # fmt: skip
        """(category, description) of the first failure at this measured state, or None; `errors`: the
        object's (`errors(sim, frame)`) when the caller has them already."""
        why = self.limits(sim)
        if why:
            return "joint_limit", why
        for side, (_, table) in penetration.items():
            if table > self.cfg.table_penetration:
                return "table_collision", f"{side} hand {table * 1000:.1f} mm into the table"
        pe, oe = errors if errors is not None else self.errors(sim, frame)
        if pe > self.cfg.pos_tol or oe > self.cfg.rot_tol:
            kind = "object_drop" if bool(self.lifted[: frame + 1].any()) else "hand_object_collision"
            return kind, f"object {pe * 100:.1f} cm / {math.degrees(oe):.0f} deg off the expert at frame {frame}"
        return None

    def errors(self, sim: SimTensors, frame: int) -> tuple[float, float]:
        """The object's position [m] and orientation [rad] error from the expert at `frame`."""
        e = self.targets
        pe = float((sim.obj_pos[0] - e.obj_pos[frame]).norm())
        return pe, float(quat_angle(sim.obj_quat[:1], e.obj_quat[frame][None])[0])
