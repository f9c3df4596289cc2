"""Per held segment, the IK solution that holds in physics: one expert stitched from several.

LM finds a local minimum, and where the keypoints leave a joint nearly free (the Barrett's spread)
the start decides which: on GRAB `cubesmall_lift` the Barrett's expert started from the hand's home
pose holds the cube through the first lift, the one started at mid-range through seven of the other
eleven, neither through both (docs/retarget.md, "How LM meets the smoothness"). So the IK is solved
from each start (`RetargetConfig.choose_starts`), and each held segment (`refine.held_segments`: a
run of frames where two or more fingers touch and the object is lifted) keeps the candidate whose
own actions, replayed without support from the segment's first frame to its end (posed as that
candidate, the object where the demonstration has it: `refine.replay_errors`), keeps the object
within `TOL` of the demonstration (the worst position error over the replay) where the first
candidate does not; among several, the one with the least error. Elsewhere the first candidate is
kept: each switch adds a blend between two postures, and on the Barrett's lift switching at every
segment to the least error (4 of 12 segments, each within a few mm of the first candidate's or
failing both) left the expert's own actions at `beta = 1` succeeding from 21 of 63 start frames
instead of 51 with the one switch that turns a dropped segment into a held one.

Between two segments the wrist (position linearly, orientation by slerp) and the finger variables
blend from one segment's candidate to the next one's over the free frames; before the first segment
the first one's candidate is used, after the last the last one's. The segments' own frames are the
chosen candidate's, unchanged. One-hand experts only (a two-hand segment's hold depends on both).
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np
from scipy.spatial.transform import Rotation, Slerp

from unibyd.hands.spec import HandModel
from unibyd.human.objects import ObjectShape
from unibyd.human.rotations import matrices
from unibyd.retarget.expert import ExpertTrajectory
from unibyd.retarget.kinematics import HandKinematics
from unibyd.retarget.refine import RefineConfig, held_segments, posed, replay_errors, replay_scene

TOL = 0.02
"""Worst object position error [m] of a segment's replay that counts as held."""


Plan = tuple[np.ndarray, np.ndarray, np.ndarray]
"""Per frame: the candidate blended from, the one blended to, the fraction of the second."""


@dataclasses.dataclass
class SegmentChoice:
    start: int
    end: int  # exclusive
    error_mm: list[float]  # per candidate: worst object position error of its replay over the segment
    chosen: int  # index into the candidates


def frame_plan(segments: list[tuple[int, int]], chosen: list[int], n: int) -> Plan:
    """Per frame (n,): the candidate blended from, the one blended to, and the fraction `f` in [0, 1]
    of the second (0 inside a segment and outside the first and last, rising linearly over the free
    frames between two segments)."""
    a = np.full(n, chosen[0] if chosen else 0)
    b, f = a.copy(), np.zeros(n)
    for (_, e0), (s1, _), c0, c1 in zip(segments, segments[1:], chosen, chosen[1:], strict=False):
        a[e0:s1], b[e0:s1] = c0, c1
        f[e0:s1] = (np.arange(e0, s1) - e0 + 1) / (s1 - e0 + 1)
    for (s, e), c in zip(segments, chosen, strict=True):
        a[s:e], b[s:e], f[s:e] = c, c, 0.0
    if segments:
        a[segments[-1][1] :], b[segments[-1][1] :] = chosen[-1], chosen[-1]
    return a, b, f


def stitch(candidates: list[ExpertTrajectory], hand: HandModel, shape: ObjectShape, plan: Plan) -> ExpertTrajectory:
    """One-hand expert whose frame t blends candidate `plan[0][t]` into `plan[1][t]` by `plan[2][t]`;
    the fingertips, actuator targets and fingertip-object distances are recomputed."""
    kin = HandKinematics(hand)
    src, dst, f = plan
    t = np.arange(len(f))
    hs = [c.hands[0] for c in candidates]
    pos = np.stack([h.wrist_pos for h in hs])  # (C, T, 3)
    rot = np.stack([matrices(h.wrist_quat) for h in hs])  # (C, T, 3, 3)
    var = np.stack([h.qpos[:, kin.var_qpos_adr] for h in hs])  # (C, T, V)
    p = (1 - f)[:, None] * pos[src, t] + f[:, None] * pos[dst, t]
    q = (1 - f)[:, None] * var[src, t] + f[:, None] * var[dst, t]
    r = rot[src, t].copy()
    for i in np.flatnonzero(f > 0):
        r[i] = Slerp([0.0, 1.0], Rotation.from_matrix(np.stack([rot[src[i], i], rot[dst[i], i]])))(f[i]).as_matrix()
    return posed(hand, kin, hs[0], candidates[0], shape, t, p, r, q)


def choose_per_segment(
    candidates: list[ExpertTrajectory], hands: dict[str, HandModel], shape: ObjectShape, table: Any = None,
    cfg: RefineConfig | None = None, physics: Any = None, grip: Any = None, nthread: int | None = None,
) -> tuple[ExpertTrajectory, list[SegmentChoice]]:  # fmt: skip
    """The candidates (one-hand experts of the same demo and rate) stitched per held segment (module
    docstring), and each segment's errors and choice; `cfg` finds the segments (`RefineConfig`'s
    `min_fingers`, `lift`, `min_seconds`); `table`, `physics` (`PhysicsConfig`), `grip` (`GripConfig`)
    as the task scene has them. A two-hand expert, or a single candidate, comes back
    as the first candidate."""
    from unibyd.sim.grip import GripConfig

    first = candidates[0]
    if len(candidates) < 2 or len(first.hands) != 1:
        return first, []
    eh = first.hands[0]
    hand = hands[eh.side]
    kin = HandKinematics(hand)
    scene = replay_scene(first, hand, shape, table, physics)
    segments = held_segments(eh.contacts, first.obj_pos[:, 2], cfg or RefineConfig(), first.fps)
    none = np.zeros((1, 6 + kin.nv))
    grip = grip or GripConfig()
    out: list[SegmentChoice] = []
    for a, b in segments:
        err = [1e3 * float(replay_errors(scene, hand, kin, c, shape, grip, np.array([a]), b - a, none, nthread)[0])
               for c in candidates]  # fmt: skip
        held = [k for k, e in enumerate(err) if e < 1e3 * TOL]
        pick = 0 if err[0] < 1e3 * TOL or not held else min(held, key=lambda k: err[k])
        out.append(SegmentChoice(a, b, err, pick))
    if not out or all(s.chosen == 0 for s in out):
        return first, out
    plan = frame_plan(segments, [s.chosen for s in out], first.num_steps)
    return stitch(candidates, hand, shape, plan), out
