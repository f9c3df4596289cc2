"""Validation of a demo beyond its structure: problems found, each with a code and a clear message.

Checks (`error`s make `check_demo` raise; `warning`s are reported):
- quaternions of unit norm; quaternions in the other component order (x, y, z, w), found through
  invariants, since a permuted unit quaternion is still a unit quaternion: the palm keypoints must be
  rigid in the wrist frame, and the object mesh must stay out of the table and off the fingertips'
  insides and must not float with no hand near it;
- bone lengths constant over time (`skeleton.BONE_TOLERANCE`);
- impossible speeds (a keypoint or the object jumping);
- the object's geometry can be found;
- an articulated object's joint angle within its limits (a warning) and not jumping;
- the wrist frame follows UniBYD's convention for the tagged side (a mislabelled side shows here);
- the object moving off the table with no hand near it (a warning: `segment.crop_to_window` cuts it).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from pathlib import Path
from typing import Literal

import numpy as np
import numpy.typing as npt

from unibyd.errors import DemoError
from unibyd.human.demo import HandTrack, HumanDemo
from unibyd.human.kinematics import angular_velocity, linear_velocity
from unibyd.human.objects import ObjectShape
from unibyd.human.rotations import rotation, to_local
from unibyd.human.segment import ContactAnalysis, ContactConfig, analyse_contacts, object_height
from unibyd.human.skeleton import BONE_TOLERANCE, BONES, KEYPOINT_NAMES, PALM_KEYPOINTS, bone_lengths

FloatArray = npt.NDArray[np.float64]
Severity = Literal["error", "warning"]


@dataclasses.dataclass(frozen=True)
class ValidationConfig:
    """Limits of the validity checks."""

    unit_tolerance: float = 1e-3
    """Allowed | |q| - 1 | of a quaternion."""
    palm_rigidity: float = 0.005
    """Allowed spread (std) of a palm keypoint in the wrist frame [m]."""
    max_keypoint_speed: float = 15.0
    """Fastest plausible keypoint from one frame to the next [m/s] (GRAB s1 peaks at 8.5 m/s)."""
    max_object_speed: float = 10.0
    """Fastest plausible object from one frame to the next [m/s] (GRAB s1 peaks at 3.4 m/s)."""
    max_object_ang_speed: float = 1000.0
    """Fastest plausible object rotation from one frame to the next [rad/s] (GRAB s1 peaks at 372 rad/s,
    a tracking glitch)."""
    table_penetration: float = 0.015
    """How far the object may go below the table top [m]."""
    table_reach: float = 0.3
    """The table is taken to extend this far [m] around the object's start (its size is not recorded)."""
    deep_inside: float = 0.015
    """A fingertip this far inside the object is implausible [m] (GRAB s1: at most 18.7 mm, in <1% of frames)."""
    implausible_share: float = 0.05
    """Share of frames with implausible object poses that marks the object trajectory as wrong."""
    carry_speed: float = 0.05
    """An object moving this fast [m/s] within `carry_reach` of a wrist is taken as carried by that hand."""
    carry_reach: float = 0.2
    """Largest wrist-object distance [m] of a carried object."""
    max_joint_speed: float = 60.0
    """Fastest plausible articulation (a lid's joint) from one frame to the next [rad/s] (ARCTIC's 65
    sequences peak at 4.3 rad/s in the median, 25.5 at most)."""
    rotation_order_ratio: float = 1.3
    """obj_quat is flagged as x, y, z, w when, read that way, it follows the carrying wrist's rotation this many
    times better (GRAB s1: the true order is never worse than 1.05 times; a swapped order is caught in 91%)."""


@dataclasses.dataclass(frozen=True)
class Problem:
    """One problem found in a demo."""

    code: str
    severity: Severity
    message: str
    frames: tuple[int, int] | None = None
    """[start, end) of the frames concerned, when it is a stretch of the demo."""

    def as_dict(self) -> dict[str, object]:
        return dataclasses.asdict(self)


def validate_demo(
    demo: HumanDemo,
    object_dirs: Sequence[Path | str] = (),
    config: ValidationConfig | None = None,
    contact_config: ContactConfig | None = None,
) -> tuple[list[Problem], ContactAnalysis | None]:
    """All problems found in `demo` and its contact analysis (None when the object cannot be found)."""
    cfg = config or ValidationConfig()
    problems: list[Problem] = []
    for hand in demo.hands:
        problems += _hand_problems(hand, demo.fps, cfg)
    problems += _quat_norm(demo.obj_quat, "obj_quat", cfg)
    speed = np.linalg.norm(np.diff(demo.obj_pos, axis=0), axis=1) * demo.fps
    problems += _too_fast(speed, cfg.max_object_speed, "object_speed", "the object", "m/s")
    rot = rotation(demo.obj_quat)
    ang = (rot[1:] * rot[:-1].inv()).magnitude() * demo.fps
    problems += _too_fast(ang, cfg.max_object_ang_speed, "object_speed", "the object's rotation", "rad/s")
    problems += _joint_problems(demo, cfg)
    try:
        shape = demo.shape(object_dirs)
        _ = shape.surface_points
    except DemoError as err:
        return [*problems, Problem("object_missing", "error", str(err))], None
    analysis = analyse_contacts(demo, shape, contact_config)
    problems += _object_pose_problems(demo, shape, analysis, cfg, contact_config)
    for a, b in analysis.impossible:
        problems.append(
            Problem(
                "object_unsupported",
                "warning",
                f"frames {a}-{b} ({(b - a) / demo.fps:.2f} s): the object is off the table with no recorded hand "
                "near it (handed to someone not in the data); cropping cuts this",
                (a, b),
            )
        )
    if analysis.window is None:
        problems.append(Problem("no_manipulation", "warning", "the hands never hold the object while it moves"))
    return problems, analysis


def check_demo(demo: HumanDemo, object_dirs: Sequence[Path | str] = ()) -> ContactAnalysis:
    """Validate `demo`; raise `DemoError` listing every error found. Returns the contact analysis."""
    problems, analysis = validate_demo(demo, object_dirs)
    errors = [p for p in problems if p.severity == "error"]
    if errors or analysis is None:
        name = demo.path.name if demo.path is not None else demo.source or "demo"
        raise DemoError(f"{name} is not a valid demo:\n" + "\n".join(f"- {p.message}" for p in errors))
    return analysis


def _hand_problems(hand: HandTrack, fps: float, cfg: ValidationConfig) -> list[Problem]:
    side = hand.side
    problems = _quat_norm(hand.wrist_quat, f"{side} wrist_quat", cfg)
    if problems:
        return problems
    spread = _palm_spread(hand.joints, hand.wrist_pos, hand.wrist_quat)
    if spread > cfg.palm_rigidity:
        swapped = _palm_spread(hand.joints, hand.wrist_pos, hand.wrist_quat[:, [3, 0, 1, 2]])
        if swapped <= cfg.palm_rigidity:
            msg = (
                f"{side} wrist_quat is stored in x, y, z, w order: read as w, x, y, z the palm keypoints move "
                f"{spread * 1e3:.1f} mm in the wrist frame, read as x, y, z, w {swapped * 1e3:.2f} mm; "
                "store quaternions as w, x, y, z"
            )
            problems.append(Problem("quat_order", "error", msg))
        else:
            msg = (
                f"{side} keypoints do not follow wrist_pos/wrist_quat: "
                f"the palm keypoints move {spread * 1e3:.1f} mm in the wrist frame"
            )
            problems.append(Problem("wrist_mismatch", "error", msg))
    else:
        problems += _wrist_convention(hand)
    lengths = bone_lengths(hand.joints)
    spreads = np.percentile(lengths, 99.5, axis=0) - np.percentile(lengths, 0.5, axis=0)
    for b in np.flatnonzero(spreads > BONE_TOLERANCE):
        parent, child = BONES[b]
        msg = (
            f"{side} bone {KEYPOINT_NAMES[parent]}-{KEYPOINT_NAMES[child]} changes length by "
            f"{spreads[b] * 1e3:.1f} mm over the demo (allowed {BONE_TOLERANCE[b] * 1e3:.0f} mm; "
            f"median {np.median(lengths[:, b]) * 1e3:.1f} mm)"
        )
        problems.append(Problem("bone_length", "error", msg))
    speed = np.linalg.norm(np.diff(hand.joints, axis=0), axis=-1).max(axis=1) * fps
    return problems + _too_fast(speed, cfg.max_keypoint_speed, "keypoint_speed", f"{side} hand keypoints", "m/s")


def _palm_spread(joints: FloatArray, pos: FloatArray, quat: FloatArray) -> float:
    local = to_local(joints[:, list(PALM_KEYPOINTS)], pos, quat)
    return float(local.std(axis=0).max())


def _wrist_convention(hand: HandTrack) -> list[Problem]:
    local = to_local(hand.joints[:, [1, 9]], hand.wrist_pos, hand.wrist_quat).mean(axis=0)
    thumb, middle = local
    want = 1.0 if hand.side == "right" else -1.0
    if middle[2] > 0.5 * np.linalg.norm(middle) and np.sign(thumb[1]) == want:
        return []
    msg = (
        f"{hand.side} wrist frame differs from UniBYD's (+z to the fingers, +y to the thumb of a right hand, -y of "
        f"a left): middle MCP at {np.round(middle, 3).tolist()}, thumb CMC at {np.round(thumb, 3).tolist()} m; "
        "a wrong 'side' tag shows this way"
    )
    return [Problem("wrist_convention", "warning", msg)]


def _joint_problems(demo: HumanDemo, cfg: ValidationConfig) -> list[Problem]:
    """An articulated object's angle beyond its joint's limits (a warning: the simulated joint is widened to
    the demo's range) or jumping (an error)."""
    joint, angle = demo.obj.joint, demo.obj_angle
    if joint is None or angle is None:
        return []
    speed = np.abs(np.diff(angle)) * demo.fps
    problems = _too_fast(speed, cfg.max_joint_speed, "joint_speed", "the object's joint", "rad/s")
    beyond = (angle > joint.upper + 1e-6) | (angle < joint.lower - 1e-6)
    if beyond.any():
        lo, hi = float(angle.min()), float(angle.max())
        msg = (
            f"the object's joint angle spans {lo:.2f}-{hi:.2f} rad, beyond its limits "
            f"{joint.lower:.2f}-{joint.upper:.2f} in {beyond.mean():.0%} of the frames"
        )
        problems.append(Problem("joint_limit", "warning", msg))
    return problems


def _quat_norm(quat: FloatArray, name: str, cfg: ValidationConfig) -> list[Problem]:
    err = np.abs(np.linalg.norm(quat, axis=1) - 1.0)
    bad = np.flatnonzero(err > cfg.unit_tolerance)
    if not len(bad):
        return []
    norm = np.linalg.norm(quat[bad[0]])
    return [
        Problem(
            "quat_norm",
            "error",
            f"{name} is not a unit quaternion in {len(bad)} frames (frame {bad[0]}: norm {norm:.4f})",
        )
    ]


def _too_fast(speed: FloatArray, limit: float, code: str, what: str, unit: str) -> list[Problem]:
    bad = np.flatnonzero(speed > limit)
    if not len(bad):
        return []
    k = int(bad[np.argmax(speed[bad])])
    msg = f"{what} reach {speed[k]:.1f} {unit} at frame {k} (plausible: up to {limit:g} {unit}); a jump in the data?"
    return [Problem(code, "error", msg, (int(bad[0]), int(bad[-1]) + 1))]


def _implausible_frames(demo: HumanDemo, analysis: ContactAnalysis, shape: ObjectShape, cfg: ValidationConfig):
    """Frames (T,) with the object inside the table, a fingertip deep inside the object, or the object
    floating; and the object's height above the table (T,) [m].

    The table's extent is not recorded: the object counts as inside it only within `table_reach` of
    where it started (GRAB's `pass` sequences hand it to someone beside the table, below its top).
    Whether it started on the table at all (a door knob does not) is for the caller to weigh: reading a
    quaternion in the wrong order often sinks the object into the table from frame 0.
    """
    height = object_height(demo, shape, table_tolerance=0.0)
    over_table = np.linalg.norm(demo.obj_pos[:, :2] - demo.obj_pos[0, :2], axis=1) < cfg.table_reach
    floating = np.zeros(demo.num_frames, dtype=bool)
    for a, b in analysis.impossible:
        floating[a:b] = True
    below = (height < -cfg.table_penetration) & over_table & ~floating
    inside = np.logical_or.reduce([d.min(axis=1) < -cfg.deep_inside for d in analysis.distance.values()])
    return below, inside, floating, height


def _rotation_mismatch(demo: HumanDemo, cfg: ValidationConfig) -> tuple[float, float]:
    """How much the object's angular velocity differs from the carrying wrist's, relative to the wrist's
    (median over carried frames), with obj_quat read as stored and as x, y, z, w. (0, 0) when never carried."""
    speed = np.linalg.norm(linear_velocity(demo.obj_pos, demo.fps), axis=1)
    stored, swapped = np.inf, np.inf
    for hand in demo.hands:
        carried = (speed > cfg.carry_speed) & (np.linalg.norm(demo.obj_pos - hand.wrist_pos, axis=1) < cfg.carry_reach)
        if carried.sum() < demo.fps * 0.25:
            continue
        wrist = angular_velocity(hand.wrist_quat, demo.fps)[carried]
        scale = max(float(np.median(np.linalg.norm(wrist, axis=1))), 1e-6)
        for quat, best in ((demo.obj_quat, "stored"), (demo.obj_quat[:, [3, 0, 1, 2]], "swapped")):
            diff = np.linalg.norm(angular_velocity(quat, demo.fps)[carried] - wrist, axis=1)
            value = float(np.median(diff)) / scale
            if best == "stored":
                stored = min(stored, value)
            else:
                swapped = min(swapped, value)
    return (0.0, 0.0) if np.isinf(stored) else (stored, swapped)


def _object_pose_problems(
    demo: HumanDemo,
    shape: ObjectShape,
    analysis: ContactAnalysis,
    cfg: ValidationConfig,
    contact_config: ContactConfig | None,
) -> list[Problem]:
    follow, follow_swapped = _rotation_mismatch(demo, cfg)
    if follow > cfg.rotation_order_ratio * follow_swapped:
        msg = (
            "obj_quat is stored in x, y, z, w order: while a hand carries the object, its rotation differs from the "
            f"wrist's by {follow:.2f} (relative) read as w, x, y, z but by {follow_swapped:.2f} read as x, y, z, w; "
            "store quaternions as w, x, y, z"
        )
        return [Problem("quat_order", "error", msg)]
    warnings = []
    below, inside, floating, height = _implausible_frames(demo, analysis, shape, cfg)
    start = float(height[0])
    if start < -cfg.table_penetration:
        msg = (
            f"the object starts {-start * 1e2:.1f} cm below the table top (table_pos): a fixed object (a door "
            "knob), or wrong table or object heights; it is not checked against the table"
        )
        warnings.append(Problem("object_below_table", "warning", msg))
    share = float((below | inside | floating).mean())
    if share <= cfg.implausible_share:
        return warnings
    swapped_demo = dataclasses.replace(demo, obj_quat=demo.obj_quat[:, [3, 0, 1, 2]])
    swapped = analyse_contacts(swapped_demo, shape, contact_config)
    s_below, s_inside, s_floating, _ = _implausible_frames(swapped_demo, swapped, shape, cfg)
    s_share = float((s_below | s_inside | s_floating).mean())
    if s_share < share / 3:
        msg = (
            f"obj_quat is stored in x, y, z, w order: read as w, x, y, z the object is implausible in {share:.0%} "
            f"of the frames (in the table, around a fingertip, or floating), read as x, y, z, w in {s_share:.0%}; "
            "store quaternions as w, x, y, z"
        )
        return [Problem("quat_order", "error", msg)]
    out = warnings
    if below.mean() > cfg.implausible_share and not warnings:  # an object that starts below the table is not on it
        out.append(
            Problem("object_in_table", "error", f"the object is inside the table in {below.mean():.0%} of the frames")
        )
    if inside.mean() > cfg.implausible_share:
        out.append(
            Problem("object_in_hand", "error", f"a fingertip is inside the object in {inside.mean():.0%} of the frames")
        )
    return out
