"""Grasp synthesis: place the procedural hand on an object and close every finger to contact.

For a candidate wrist orientation (palm normal along the approach direction, fingers along a
second direction, rolled about the approach) the palm is brought in along the approach until its
keypoints are `palm_gap` from the surface (keypoints are joint centres, about a centimetre under the
skin); then each finger curls, by a scan and bisection of its curl, until its tip is `tip_gap` from
the surface or one of its joints would come closer than `joint_gap`. Candidates are scored by the
fingertips in contact, the thumb among them, and how well the thumb opposes the other contacts
(surface normals pointing against each other); the best one wins. Everything is deterministic.
"""

from __future__ import annotations

import dataclasses
import itertools

import numpy as np
import numpy.typing as npt

from unibyd.errors import DemoError
from unibyd.human.demo import Side
from unibyd.human.objects import ObjectShape
from unibyd.human.rotations import from_matrices
from unibyd.human.skeleton import FINGER_KEYPOINTS, FINGERS, PALM_KEYPOINTS, PALM_TEMPLATE, TIPS
from unibyd.human.synth.hand import OPEN, hand_keypoints

FloatArray = npt.NDArray[np.float64]
_HAND_GAP = 0.01
"""Extra clearance kept from the other hand's bone points [m] (on top of `joint_gap`)."""
_EXACT_WITHIN = 0.016
"""Distances beyond this [m] need not be exact to place a hand (all gaps are ~1 cm)."""


@dataclasses.dataclass(frozen=True)
class GraspConfig:
    """Distances of a synthetic grasp [m] and the candidates searched."""

    palm_gap: float = 0.013
    """Palm keypoints stop this far from the surface (palm skin is ~1 cm out of them)."""
    tip_gap: float = 0.002
    """A closing fingertip (a skin vertex) stops this far from the surface."""
    joint_gap: float = 0.008
    """Finger joint centres stay this far from the surface (the finger's radius)."""
    contact_tol: float = 0.004
    """A fingertip this close to the surface is in contact."""
    rolls_deg: tuple[float, ...] = (-30.0, -15.0, 0.0, 15.0, 30.0)
    """Rotations of the hand about the approach direction tried [deg]."""
    oppositions: tuple[float, ...] = (0.4, 0.7, 1.0)
    """Thumb oppositions tried."""
    shifts: tuple[float, ...] = (-0.02, 0.0, 0.02)
    """Offsets of the palm centre along the finger direction tried [m]."""
    tilts_deg: tuple[float, ...] = (0.0, 30.0, -30.0, 60.0)
    """Tilts of the approach about the finger direction, tried in turn until one gives a grasp [deg]."""


@dataclasses.dataclass(frozen=True)
class Grasp:
    """A hand pose on an object, in the object frame."""

    wrist_pos: FloatArray
    """Wrist position in the object frame (3,) [m]."""
    wrist_quat: FloatArray
    """Wrist orientation in the object frame (4,), w, x, y, z."""
    pose: FloatArray
    """Hand pose (6,): finger curls and thumb opposition (see `synth.hand`)."""
    contacts: tuple[str, ...]
    """Fingers whose tips touch the surface."""
    tip_distance: FloatArray
    """Signed tip-surface distances (5,) [m]."""
    score: float

    @property
    def open_pose(self) -> FloatArray:
        """The same thumb opposition with every finger open: the pre-grasp pose."""
        return np.concatenate([OPEN[:5], self.pose[5:]])


def _palm_points() -> FloatArray:
    """The palm keypoints and points between them (wrist frame, right hand) (N, 3)."""
    pts = [PALM_TEMPLATE]
    for a, b in itertools.combinations(range(len(PALM_KEYPOINTS)), 2):
        pts.append(np.linspace(PALM_TEMPLATE[a], PALM_TEMPLATE[b], 5)[1:-1])
    return np.concatenate(pts)


_PALM = _palm_points()
_PALM_CENTRE = np.array([0.008, 0.0, 0.06])


def _frame(approach: FloatArray, fingers: FloatArray, roll: float) -> FloatArray:
    """Wrist rotation (3, 3): +x along `approach`, +z along `fingers` (made orthogonal) rolled about +x."""
    x = approach / np.linalg.norm(approach)
    z = fingers - x * (fingers @ x)
    if np.linalg.norm(z) < 1e-6:
        raise DemoError("grasp: the finger direction is parallel to the approach direction")
    z /= np.linalg.norm(z)
    c, s = np.cos(roll), np.sin(roll)
    y = np.cross(z, x)
    y, z = c * y + s * z, -s * y + c * z
    return np.stack([x, y, z], axis=1)


def synthesize_grasp(
    shape: ObjectShape,
    approach: npt.ArrayLike,
    fingers: npt.ArrayLike,
    side: Side = "right",
    target: npt.ArrayLike = (0.0, 0.0, 0.0),
    config: GraspConfig | None = None,
    floor: tuple[npt.ArrayLike, float] | None = None,
    avoid: npt.ArrayLike | None = None,
) -> Grasp:
    """The best grasp of `shape` with the palm facing `approach` (object frame, from the hand into the
    object) and the fingers along `fingers`; the palm centre aims at `target` (object frame) [m].
    `floor` = (n, c): the table as the plane n.p = c in the object frame (unit n pointing up), which
    every keypoint keeps `joint_gap` above. `avoid` (N, 3): points along the other hand's bones (object
    frame), which every keypoint keeps `joint_gap + 1 cm` from.

    Raises `DemoError` when no candidate touches the object with the thumb and another finger.
    """
    cfg = config or GraspConfig()
    approach, fingers, target = (np.asarray(v, dtype=np.float64) for v in (approach, fingers, target))
    obstacles = _Obstacles(shape, floor, None if avoid is None else np.asarray(avoid, dtype=np.float64))
    best: Grasp | None = None
    for tilt in cfg.tilts_deg:
        tilted = _frame(approach, fingers, 0.0) @ [np.cos(np.radians(tilt)), np.sin(np.radians(tilt)), 0.0]
        for roll, opposition, shift in itertools.product(cfg.rolls_deg, cfg.oppositions, cfg.shifts):
            rot = _frame(tilted, fingers, np.radians(roll))
            grasp = _candidate(obstacles, rot, target + rot[:, 2] * shift, opposition, side, cfg)
            if grasp is not None and (best is None or grasp.score > best.score):
                best = grasp
        if best is not None and _valid(best):
            break
    if best is None or not _valid(best):
        raise DemoError(
            f"grasp: no hand placement touches object {shape.geometry.name!r} with the thumb and another finger "
            f"(approach {approach.round(2).tolist()}, best contacts: {best.contacts if best else 'none'})"
        )
    return best


def _valid(grasp: Grasp) -> bool:
    return "thumb" in grasp.contacts and len(grasp.contacts) >= 2


class _Obstacles:
    """The object and, optionally, the table plane: `signed_distance` is the distance to the nearer."""

    def __init__(
        self, shape: ObjectShape, floor: tuple[npt.ArrayLike, float] | None, avoid: FloatArray | None = None
    ) -> None:
        self.shape = shape
        self.floor = None if floor is None else (np.asarray(floor[0], dtype=np.float64), float(floor[1]))
        self.avoid = avoid

    def signed_distance(self, points: FloatArray) -> FloatArray:
        sd = self.shape.signed_distance(points, exact_within=_EXACT_WITHIN)
        if self.floor is not None:
            n, c = self.floor
            sd = np.minimum(sd, points @ n - c)
        if self.avoid is not None and len(self.avoid):
            gap = np.linalg.norm(points[..., None, :] - self.avoid, axis=-1).min(axis=-1) - _HAND_GAP
            sd = np.minimum(sd, gap)
        return sd

    @property
    def radius(self) -> float:
        return self.shape.radius


def _place(shape: _Obstacles, rot: FloatArray, target: FloatArray, pose: FloatArray, side: Side, cfg: GraspConfig):
    """Wrist position bringing the palm in along rot[:, 0] until it is `palm_gap` from the surface."""
    palm = _PALM * ([1.0, -1.0, 1.0] if side == "left" else 1.0)
    fingers = hand_keypoints(pose, side)[[k for k in range(21) if k not in PALM_KEYPOINTS]]
    centre = _PALM_CENTRE * ([1.0, -1.0, 1.0] if side == "left" else 1.0)

    def clearance(t: float) -> float:
        wrist = target - rot[:, 0] * t - rot @ centre
        palm_sd = shape.signed_distance(palm @ rot.T + wrist).min() - cfg.palm_gap
        finger_sd = shape.signed_distance(fingers @ rot.T + wrist).min() - cfg.joint_gap
        return min(palm_sd, finger_sd)

    far = shape.radius + 0.2
    if clearance(far) <= 0:
        return None
    near = 0.0
    if clearance(near) > 0:  # the palm reaches the target without touching: a thin object
        return target - rot @ centre
    for _ in range(16):
        mid = 0.5 * (near + far)
        near, far = (near, mid) if clearance(mid) > 0 else (mid, far)
    return target - rot[:, 0] * far - rot @ centre


def _candidate(
    shape: _Obstacles, rot: FloatArray, target: FloatArray, opposition: float, side: Side, cfg: GraspConfig
) -> Grasp | None:
    pose = np.concatenate([OPEN[:5], [opposition]])
    wrist = _place(shape, rot, target, pose, side, cfg)
    if wrist is None:
        return None
    for k, finger in enumerate(FINGERS):
        pose[k] = _close_finger(shape, rot, wrist, pose, k, finger, side, cfg)
    kp = hand_keypoints(pose, side) @ rot.T + wrist
    tips = shape.shape.signed_distance(kp[list(TIPS)])
    contacts = tuple(f for f, d in zip(FINGERS, tips, strict=True) if d <= cfg.contact_tol)
    score = len(contacts) + (3.0 if "thumb" in contacts else 0.0)
    if "thumb" in contacts and len(contacts) > 1:
        _, normals = shape.shape.surface_normals(kp[list(TIPS)], h=1e-4, exact_within=np.inf)
        others = [normals[FINGERS.index(f)] for f in contacts if f != "thumb"]
        score += 2.0 * max(0.0, -min(float(normals[0] @ n) for n in others))
    return Grasp(wrist, from_matrices(rot), pose.copy(), contacts, tips, score)


def _close_finger(
    shape: _Obstacles,
    rot: FloatArray,
    wrist: FloatArray,
    pose: FloatArray,
    k: int,
    finger: str,
    side: Side,
    cfg: GraspConfig,
) -> float:
    """The curl of finger k at which its tip reaches `tip_gap` or a joint reaches `joint_gap` (1 if never)."""
    kp_index = list(FINGER_KEYPOINTS[finger][1:])

    def margin(curls: FloatArray) -> FloatArray:
        poses = np.repeat(pose[None], len(curls), axis=0)
        poses[:, k] = curls
        kp = hand_keypoints(poses, side)[:, kp_index] @ rot.T + wrist  # (n, 3, 3): two joints and the tip
        sd = shape.signed_distance(kp)
        return np.minimum(sd[:, -1] - cfg.tip_gap, sd[:, :-1].min(axis=1) - cfg.joint_gap)

    grid = np.linspace(pose[k], 1.0, 41)
    m = margin(grid)
    hit = np.flatnonzero(m <= 0)
    if not hit.size:
        return 1.0
    if hit[0] == 0:
        return float(pose[k])
    lo, hi = grid[hit[0] - 1], grid[hit[0]]
    for _ in range(10):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if margin(np.array([mid]))[0] > 0 else (lo, mid)
    return float(lo)
