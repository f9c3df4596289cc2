"""Contact analysis and the manipulation window of a demo.

Per hand, fingertip and frame: the signed distance of the fingertip keypoint to the object surface
(negative inside) and a contact label. A hand *holds* the object where at least `grasp_fingers`
fingertips touch it for `stable_s` seconds or more, or where it *carries* it: the object off the
table, the hand near it, and the object still in the hand's wrist frame (a power grasp on a handle
or in the palm, whichever links touch it) for `stable_s` or more. The manipulation window runs from the first
stable grasp during which the object moves to the release that ends the last one, widened by
margins. Frames where the object is off the table with no hand near it are
physically impossible for the hands in the data (GRAB `offhand`/`pass`: the object was handed to a
person who is not recorded); `crop_to_window` cuts them or rejects the demo with the reason.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import numpy.typing as npt

from unibyd.errors import DemoError
from unibyd.human.articulation import (
    hull_vertices,
    part_approximate_distance,
    part_signed_distance,
    posed_surface_points,
)
from unibyd.human.demo import HumanDemo, Side
from unibyd.human.kinematics import angular_velocity, linear_velocity
from unibyd.human.objects import ObjectShape
from unibyd.human.rotations import from_matrices, matrices, to_local
from unibyd.human.skeleton import FINGERS, TIPS

FloatArray = npt.NDArray[np.float64]
BoolArray = npt.NDArray[np.bool_]


@dataclasses.dataclass(frozen=True)
class ContactConfig:
    """Thresholds of the contact analysis."""

    contact_dist: float = 0.012
    """A fingertip within this distance of the surface touches it [m] (tips are skin vertices; GRAB
    tips on a held object sit 0-10 mm out)."""
    near_dist: float = 0.04
    """The hand is near the object when a keypoint is within this distance of the surface [m]."""
    grasp_fingers: int = 2
    """Fingertips in contact for a grasp."""
    stable_s: float = 0.15
    """A grasp lasts at least this long [s]."""
    gap_s: float = 0.1
    """Contact gaps shorter than this are bridged [s]."""
    moving_speed: float = 0.03
    """The object moves above this speed [m/s] ..."""
    moving_ang_speed: float = 0.3
    """... or this angular speed [rad/s]."""
    lifted_height: float = 0.01
    """The object is off the table when its lowest point is this far above the table [m]."""
    impossible_s: float = 0.1
    """Shorter runs of impossible frames are treated as noise [s]."""
    margin_before_s: float = 0.5
    """Frames kept before the first grasp (the approach) [s]."""
    margin_after_s: float = 0.25
    """Frames kept after the release [s]."""
    exact_within: float = 0.02
    """Fingertip distances are exact up to this distance from the surface [m]; beyond, within ~1 mm."""
    carry: bool = True
    """Count as held the frames where the hand carries the object (see the module docstring), not
    only those where `grasp_fingers` fingertips touch it."""
    carry_speed: float = 0.03
    """The object is still in the wrist frame below this speed in it [m/s] ..."""
    carry_ang_speed: float = 0.3
    """... and this angular speed relative to the wrist [rad/s]."""


@dataclasses.dataclass
class ContactAnalysis:
    """The contact analysis of one demo; arrays are per frame (T, ...)."""

    fps: float
    distance: dict[Side, FloatArray]
    """Signed fingertip-surface distance per hand (T, 5) [m], fingers in `skeleton.FINGERS` order."""
    contact: dict[Side, BoolArray]
    """Fingertip contact labels per hand (T, 5)."""
    held: dict[Side, BoolArray]
    """Frames where each hand holds the object (T,)."""
    near: BoolArray
    """Some keypoint of some hand is near the object (T,)."""
    moving: BoolArray
    """The object moves (T,)."""
    height: FloatArray
    """Height of the object's lowest point above the table (T,) [m]."""
    impossible: list[tuple[int, int]]
    """Runs [start, end) where the object floats above the table with no hand near it."""
    window: tuple[int, int] | None
    """Manipulation window [start, end) with margins, or None when the hands never move the object."""

    @property
    def held_any(self) -> BoolArray:
        return np.logical_or.reduce(list(self.held.values()))

    def contact_fraction(self, side: Side) -> dict[str, float]:
        """Share of the window's frames in which each fingertip touches the object."""
        start, end = self.window or (0, len(self.near))
        frac = self.contact[side][start:end].mean(axis=0) if end > start else np.zeros(len(FINGERS))
        return {f: round(float(v), 3) for f, v in zip(FINGERS, frac, strict=True)}


def analyse_contacts(
    demo: HumanDemo, shape: ObjectShape | None = None, config: ContactConfig | None = None
) -> ContactAnalysis:
    """Contact labels, held frames, impossible segments and the manipulation window of `demo`."""
    cfg = config or ContactConfig()
    shape = shape or demo.shape()
    fps = demo.fps
    distance, contact, held = {}, {}, {}
    near = np.zeros(demo.num_frames, dtype=bool)
    height = object_height(demo, shape)
    for hand in demo.hands:
        local = to_local(hand.joints, demo.obj_pos, demo.obj_quat)  # (T, 21, 3)
        tips = local[:, list(TIPS)]
        distance[hand.side] = part_signed_distance(shape, tips, demo.obj_angle, cfg.exact_within)
        touching = _bridge(distance[hand.side] < cfg.contact_dist, round(cfg.gap_s * fps))
        contact[hand.side] = touching
        grasp = touching.sum(axis=1) >= cfg.grasp_fingers
        hand_near = part_approximate_distance(shape, local, demo.obj_angle).min(axis=1) < cfg.near_dist
        if cfg.carry:
            grasp |= carried(demo, hand.side, height, cfg) & hand_near
        held[hand.side] = _drop_short(_bridge(grasp, round(cfg.gap_s * fps)), round(cfg.stable_s * fps))
        near |= hand_near
    speed = np.linalg.norm(linear_velocity(demo.obj_pos, fps), axis=1)
    ang_speed = np.linalg.norm(angular_velocity(demo.obj_quat, fps), axis=1)
    moving = (speed > cfg.moving_speed) | (ang_speed > cfg.moving_ang_speed)
    unsupported = (height > cfg.lifted_height) & ~near
    impossible = _runs(_drop_short(unsupported, round(cfg.impossible_s * fps)))
    held_any = np.logical_or.reduce(list(held.values()))
    window = _window(held_any, moving | (height > cfg.lifted_height), cfg, fps)
    return ContactAnalysis(fps, distance, contact, held, near, moving, height, impossible, window)


def carried(demo: HumanDemo, side: Side, height: FloatArray, config: ContactConfig | None = None) -> BoolArray:
    """Frames (T,) where the object is off the table (`height` (T,) [m] above `lifted_height`) and
    still in the wrist frame of hand `side`: its position and orientation relative to the wrist
    change slower than `carry_speed` / `carry_ang_speed` (velocities smoothed as `linear_velocity`)."""
    cfg = config or ContactConfig()
    hand = demo.hand(side)
    wrist = matrices(hand.wrist_quat)  # (T, 3, 3)
    rel_pos = np.einsum("tji,tj->ti", wrist, demo.obj_pos - hand.wrist_pos)
    rel_rot = np.einsum("tji,tjk->tik", wrist, matrices(demo.obj_quat))
    speed = np.linalg.norm(linear_velocity(rel_pos, demo.fps), axis=1)
    ang_speed = np.linalg.norm(angular_velocity(from_matrices(rel_rot), demo.fps), axis=1)
    return (height > cfg.lifted_height) & (speed < cfg.carry_speed) & (ang_speed < cfg.carry_ang_speed)


def object_height(demo: HumanDemo, shape: ObjectShape, table_tolerance: float = 0.02) -> FloatArray:
    """Height of the object's lowest surface point above the table top (T,) [m] (of either part of an
    articulated object).

    The table top is the object's lowest point at frame 0 when that is within `table_tolerance` of
    `table_pos` (the object starts resting on the table: in GRAB this is more accurate than
    `table_pos`, which lies ~5 mm lower), else `table_pos`'s height.
    """
    if demo.obj_angle is not None:
        posed = posed_surface_points(shape, demo.obj_angle, hull=True)  # (T, P, 3)
        z = np.einsum("tj,tkj->tk", matrices(demo.obj_quat)[:, 2, :], posed) + demo.obj_pos[:, 2:3]
    else:
        pts = hull_vertices(shape.surface_points)
        z = np.einsum("tj,kj->tk", matrices(demo.obj_quat)[:, 2, :], pts) + demo.obj_pos[:, 2:3]
    lowest = z.min(axis=1)
    table = float(demo.table_pos[2])
    if abs(lowest[0] - table) < table_tolerance:
        table = float(lowest[0])
    return lowest - table


def crop_to_window(
    demo: HumanDemo,
    object_dirs: Sequence[Path | str] = (),
    config: ContactConfig | None = None,
    analysis: ContactAnalysis | None = None,
) -> HumanDemo:
    """The manipulation window of `demo`, with impossible frames cut off its end (or start).

    Raises `DemoError` with the reason when no feasible manipulation remains.
    """
    cfg = config or ContactConfig()
    ana = analysis or analyse_contacts(demo, demo.shape(object_dirs), cfg)
    if ana.window is None:
        raise DemoError(f"{_name(demo)}: the hands never hold the object while it moves; nothing to imitate")
    start, end = ana.window
    cuts = []
    for a, b in ana.impossible:
        if b <= start or a >= end:
            continue
        first_grasp = start + int(np.argmax(ana.held_any[start:end]))
        if a > first_grasp:  # the object leaves the recorded hands: keep what comes before
            cuts.append((a, end))
            end = a
        else:
            cuts.append((start, b))
            start = b
    if end - start < int(cfg.stable_s * demo.fps) or not ana.held_any[start:end].any():
        why = "; ".join(f"frames {a}-{b}" for a, b in ana.impossible)
        raise DemoError(
            f"{_name(demo)}: the object moves with no hand near it ({why}) and no feasible "
            "manipulation remains; a one-hand task cannot reproduce it"
        )
    return demo.frames(slice(start, end), crop={"start": start, "end": end, "cut": cuts})


def _name(demo: HumanDemo) -> str:
    return demo.path.name if demo.path is not None else demo.source or "demo"


def _window(held: BoolArray, displaced: BoolArray, cfg: ContactConfig, fps: float) -> tuple[int, int] | None:
    grasps = [(a, b) for a, b in _runs(held) if displaced[a:b].any()]
    if not grasps:
        return None
    start = max(0, grasps[0][0] - round(cfg.margin_before_s * fps))
    end = min(len(held), grasps[-1][1] + round(cfg.margin_after_s * fps))
    return start, end


def _runs(mask: BoolArray) -> list[tuple[int, int]]:
    """[start, end) of each run of True in a (T,) mask."""
    padded = np.concatenate([[False], mask, [False]]).astype(np.int8)
    edges = np.flatnonzero(np.diff(padded))
    return [(int(a), int(b)) for a, b in zip(edges[::2], edges[1::2], strict=True)]


def _bridge(mask: BoolArray, gap: int) -> BoolArray:
    """Fill runs of False shorter than `gap` frames between True frames, along axis 0."""
    if gap <= 0:
        return mask
    flat = mask.copy().reshape(len(mask), -1)
    for k in range(flat.shape[1]):
        runs = _runs(~flat[:, k])
        for a, b in runs:
            if a > 0 and b < len(flat) and b - a < gap:
                flat[a:b, k] = True
    return flat.reshape(mask.shape)


def _drop_short(mask: BoolArray, length: int) -> BoolArray:
    """Remove runs of True shorter than `length` frames from a (T,) mask."""
    out = mask.copy()
    for a, b in _runs(mask):
        if b - a < length:
            out[a:b] = False
    return out
