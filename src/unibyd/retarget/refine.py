"""Physics-verified grasp refinement: re-pose an expert's held segments until they hold in simulation.

Keypoint retargeting copies where the human's fingers are, not whether the robot's grasp holds: a
hand of another shape can touch the object where the human does and still not oppose it. GRAB
`cubesmall_lift` on the Inspire hand: at 3 of the 4 first lifted grasp frames the thumb's distal
link lies on the cube's top face and presses down while the index presses a side face (its tip
cannot curl onto the face the human's thumb is on: the distal joint follows the pitch at 0.667 x,
at most 0.4 rad), and the cube falls as soon as the support lets go.

Per held segment (a run of frames where `min_fingers` or more fingers touch the object and it is
lifted `lift` or more above its start), `samples` candidate offsets are drawn uniformly: the wrist
moved by up to `trans` [m] and turned by up to `rot` [rad] in its own frame, and every finger
variable moved by up to `fingers` x its range; candidate 0 is no offset. Each candidate is replayed
in physics, without support, from `starts` frames spread over the segment (its first included) for
`horizon` seconds: the hand starts posed as the offset expert at that frame, moving as the expert
does, and follows the offset expert's position targets with the grip preload (`sim.replay`'s
actions, so what the Retarget baseline, the shadow engine's expert actions and the training's
mid-trajectory starts see). A candidate's score is the worst object position error against the
demonstration over all its replays; the smallest offset (in units of the box) that keeps it under
`tol` is applied to the whole segment, ramped in and out over `ramp` seconds; where none does, the
one with the least error, if it beats no offset. Measured: see docs/retarget.md.

One-hand experts only (a two-hand segment's hold depends on both hands at once).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from typing import Any

import numpy as np
from scipy.spatial.transform import Rotation

from unibyd.hands.spec import HandModel
from unibyd.human.objects import ObjectShape
from unibyd.human.rotations import from_matrices, matrices, to_local
from unibyd.retarget.expert import ExpertHand, ExpertTrajectory
from unibyd.retarget.kinematics import HandKinematics


@dataclasses.dataclass(frozen=True)
class RefineConfig:
    """How held segments are searched (see the module docstring)."""

    samples: int = 256
    """Candidate offsets per segment (candidate 0: none)."""
    starts: int = 3
    """Frames of a segment every candidate is replayed from (the first, and spread over the rest)."""
    horizon: float = 1.0
    """Seconds of each replay (cut at the trajectory's end)."""
    trans: float = 0.01
    """Wrist translation range [m] per axis, in the wrist's frame."""
    rot: float = 0.15
    """Wrist rotation range [rad] per axis (rotation vector), in the wrist's frame."""
    fingers: float = 0.3
    """Finger variable range as a fraction of each joint's range."""
    tol: float = 0.01
    """Largest object position error against the demonstration [m] that counts as held (evaluation's
    test is 3 cm)."""
    ramp: float = 0.5
    """Seconds over which a segment's offset is ramped in before it and out after it."""
    min_fingers: int = 2
    lift: float = 0.01
    """A frame counts as lifted with the object this much above its start height [m]."""
    min_seconds: float = 0.25
    """Shorter held segments are left as they are."""
    seed: int = 0


@dataclasses.dataclass
class SegmentReport:
    start: int
    end: int  # exclusive
    starts: list[int]
    error_before_mm: float  # worst object position error over the replays, no offset
    error_after_mm: float  # the same with the chosen offset
    held_candidates: int  # candidates under `tol` in every replay
    offset: list[float]  # wrist dp [m] (3), rotation vector [rad] (3), finger variables [rad or m]


def held_segments(contacts: np.ndarray, obj_z: np.ndarray, cfg: RefineConfig, fps: float) -> list[tuple[int, int]]:
    """`[start, end)` runs of frames where `cfg.min_fingers` or more fingers touch (`contacts` (T, F)
    bool), at least `cfg.min_seconds` long, with a frame lifted `cfg.lift` above `obj_z[0]` (T,)."""
    touching = np.concatenate([[False], contacts.sum(axis=1) >= cfg.min_fingers, [False]])
    edges = np.flatnonzero(np.diff(touching.astype(np.int8)))
    runs = list(zip(edges[::2].tolist(), edges[1::2].tolist(), strict=True))
    lifted = obj_z - obj_z[0] >= cfg.lift
    return [(a, b) for a, b in runs if b - a >= cfg.min_seconds * fps and lifted[a:b].any()]


def _posed(
    hand: HandModel, kin: HandKinematics, eh: ExpertHand, expert: ExpertTrajectory, shape: ObjectShape,
    frames: np.ndarray, offsets: np.ndarray,
) -> ExpertTrajectory:  # fmt: skip
    """A one-hand 'trajectory' whose rows are `frames` (R,) of `expert` with `offsets` (R, 6 + V) applied."""
    return posed(hand, kin, eh, expert, shape, frames, *_apply(kin, eh, frames, offsets))


def posed(
    hand: HandModel, kin: HandKinematics, eh: ExpertHand, expert: ExpertTrajectory, shape: ObjectShape,
    frames: np.ndarray, p: np.ndarray, rot: np.ndarray, q: np.ndarray,
) -> ExpertTrajectory:  # fmt: skip
    """A one-hand 'trajectory' whose rows are `frames` (R,) of `expert` with the wrist at `p` (R, 3),
    `rot` (R, 3, 3) and the finger variables `q` (R, V): its fingertips, actuator targets and
    fingertip-object distances recomputed."""
    from unibyd.retarget.outputs import pose_outputs

    qpos = kin.qpos(p, rot, q)
    ctrl, tips = pose_outputs(hand, qpos)
    dist = shape.signed_distance(to_local(tips, expert.obj_pos[frames], expert.obj_quat[frames]), exact_within=0.02)
    rows = dataclasses.replace(
        eh, wrist_pos=p, wrist_quat=from_matrices(rot), qpos=qpos, ctrl=ctrl, fingertips=tips,
        human_tips=eh.human_tips[frames], contacts=eh.contacts[frames], tip_distance=dist,
    )  # fmt: skip
    return dataclasses.replace(
        expert, t=expert.t[frames], hands=(rows,), obj_pos=expert.obj_pos[frames], obj_quat=expert.obj_quat[frames],
        obj_linvel=expert.obj_linvel[frames], obj_angvel=expert.obj_angvel[frames],
    )  # fmt: skip


def _apply(
    kin: HandKinematics, eh: ExpertHand, frames: np.ndarray, offsets: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Wrist positions (R, 3), rotations (R, 3, 3) and finger variables (R, V) of `frames` moved by `offsets`."""
    rot0 = matrices(eh.wrist_quat[frames])
    p = eh.wrist_pos[frames] + np.einsum("rij,rj->ri", rot0, offsets[:, :3])
    rot = rot0 @ Rotation.from_rotvec(offsets[:, 3:6]).as_matrix()
    q = eh.qpos[frames][:, kin.var_qpos_adr] + offsets[:, 6:]
    q = np.clip(q, kin.lower.numpy(), kin.upper.numpy())
    return p, rot, q


def _ramp_weights(segments: list[tuple[int, int]], n: int, ramp: int) -> np.ndarray:
    """(S, T): 1 inside each segment, falling linearly to 0 over `ramp` frames on either side."""
    t = np.arange(n)
    w = np.zeros((len(segments), n))
    for i, (a, b) in enumerate(segments):
        before = np.clip(1 - (a - t) / max(ramp, 1), 0, 1)
        after = np.clip(1 - (t - (b - 1)) / max(ramp, 1), 0, 1)
        w[i] = np.where(t < a, before, np.where(t >= b, after, 1.0))
    return w


def replay_errors(
    scene: Any, hand: HandModel, kin: HandKinematics, expert: ExpertTrajectory, shape: ObjectShape, grip: Any,
    starts: np.ndarray, horizon: int, unit_offsets: np.ndarray, nthread: int | None = None,
) -> np.ndarray:  # fmt: skip
    """Worst object position error [m] (C,) of each candidate offset (C, 6 + V) over replays from `starts` (S,)."""
    import torch

    from unibyd.sim.backend import make_backend
    from unibyd.sim.replay import expert_ctrl
    from unibyd.sim.state import StateLayout, expert_state

    eh = expert.hands[0]
    c, n = len(unit_offsets), len(starts)
    steps = np.minimum(starts[:, None] + np.arange(horizon + 1)[None], expert.num_steps - 1)  # (S, H+1)
    rows = np.broadcast_to(steps[None], (c, n, horizon + 1)).reshape(-1)
    offsets = np.repeat(unit_offsets, n * (horizon + 1), axis=0)
    posed = _posed(hand, kin, eh, expert, shape, rows, offsets)
    ctrl = expert_ctrl(scene, posed, shape, grip).reshape(c * n, horizon + 1, -1)
    lay = StateLayout.of(scene.model)
    adr = lay.qpos.start + scene.hand_qpos[eh.side]
    base = np.stack([expert_state(scene, expert, int(f)) for f in starts])  # (S, nstate)
    states = np.repeat(base[None], c, axis=0).reshape(c * n, -1)
    states[:, adr] = posed.hands[0].qpos.reshape(c * n, horizon + 1, -1)[:, 0]
    backend = make_backend(scene, c * n, nthread=nthread)
    backend.reset(np.arange(c * n), states)
    target = torch.as_tensor(np.tile(expert.obj_pos[steps], (c, 1, 1)))  # (C*S, H+1, 3)
    worst = torch.zeros(c * n, dtype=torch.float64)
    for k in range(1, horizon + 1):
        backend.set_ctrl(ctrl[:, k])
        backend.step()
        err = torch.linalg.norm(backend.tensors.obj_pos.double() - target[:, k], dim=-1)
        worst = torch.maximum(worst, torch.nan_to_num(err, nan=1e3))
    return worst.numpy().reshape(c, n).max(axis=1)


def replay_scene(expert: ExpertTrajectory, hand: HandModel, shape: ObjectShape, table: Any, physics: Any) -> Any:
    """The one-hand task scene that a segment's replay runs in: `physics` (`PhysicsConfig`, default
    the task's) at the expert's control rate and timestep, the object where the expert starts it."""
    from unibyd.sim.physics import PhysicsConfig
    from unibyd.sim.scene import build_scene

    physics = (physics or PhysicsConfig()).at_rate(expert.fps)
    return build_scene({expert.hands[0].side: hand}, shape, table, expert.obj_pos[0], physics=physics)


def refine_expert(
    expert: ExpertTrajectory, hands: dict[str, HandModel], shape: ObjectShape, table: Any = None,
    cfg: RefineConfig = RefineConfig(), physics: Any = None, grip: Any = None,
    progress: Callable[[int], None] | None = None, nthread: int | None = None,
) -> tuple[ExpertTrajectory, list[SegmentReport]]:  # fmt: skip
    """`expert` with its held segments re-posed to keep the object on its path in physics, and a
    report per segment; `table` (`sim.table.Table`), `physics` (`PhysicsConfig`, its control rate
    set to the expert's) and `grip` (`GripConfig`) as the task scene has them. A two-hand expert
    comes back unchanged."""
    from unibyd.sim.grip import GripConfig

    if len(expert.hands) != 1:
        return expert, []
    eh = expert.hands[0]
    hand = hands[eh.side]
    kin = HandKinematics(hand)
    scene = replay_scene(expert, hand, shape, table, physics)
    span = np.where(np.isfinite((kin.upper - kin.lower).numpy()), (kin.upper - kin.lower).numpy(), 1.0)
    box = np.concatenate([np.full(3, cfg.trans), np.full(3, cfg.rot), cfg.fingers * span])
    rng = np.random.default_rng(cfg.seed)
    segments = held_segments(eh.contacts, expert.obj_pos[:, 2], cfg, expert.fps)
    horizon = max(1, round(cfg.horizon * expert.fps))
    chosen, reports = [], []
    for a, b in segments:
        starts = np.unique(np.linspace(a, b - 1, cfg.starts).round().astype(int))
        unit = rng.uniform(-1.0, 1.0, (cfg.samples, len(box)))
        unit[0] = 0.0
        grip = grip or GripConfig()
        worst = replay_errors(scene, hand, kin, expert, shape, grip, starts, horizon, unit * box, nthread)
        ok = worst < cfg.tol
        size = np.abs(unit).max(axis=1)
        best = int(np.flatnonzero(ok)[np.argmin(size[ok])]) if ok.any() else int(np.argmin(worst))
        if not ok.any() and worst[best] >= worst[0]:
            best = 0
        chosen.append(unit[best] * box)
        reports.append(SegmentReport(a, b, starts.tolist(), 1e3 * float(worst[0]), 1e3 * float(worst[best]),
                                     int(ok.sum()), (unit[best] * box).tolist()))  # fmt: skip
        if progress is not None:
            progress(1)
    if not segments:
        return expert, reports
    w = _ramp_weights(segments, expert.num_steps, round(cfg.ramp * expert.fps))
    offsets = np.einsum("st,sk->tk", w, np.array(chosen)) / np.maximum(w.sum(axis=0), 1.0)[:, None]
    return _posed(hand, kin, eh, expert, shape, np.arange(expert.num_steps), offsets), reports
