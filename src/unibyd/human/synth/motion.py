"""Motion primitives on a timeline: hands and object move by minimum-jerk profiles.

A `Timeline` holds the current pose of the object and of each hand (wrist pose and the six hand
parameters of `synth.hand`). Each primitive appends frames at the timeline's rate:

- `move_hand`: a free hand travels to a wrist pose (and hand pose): reach, approach, retreat;
- `shape_hand`: the fingers close or open in place: grasp, release;
- `move_object`: the object travels to a pose, and every attached hand moves rigidly with it:
  lift, move, rotate, tilt/pour, place;
- `attach` / `detach`: a hand starts or stops holding the object (no frames);
- `wait`: nothing moves.

Positions follow the minimum-jerk profile `s(u) = 10 u^3 - 15 u^4 + 6 u^5` (zero velocity and
acceleration at both ends: the classic model of smooth human reaching), orientations the same `s` through
spherical linear interpolation, hand parameters the same `s` linearly.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import numpy.typing as npt
from scipy.spatial.transform import Slerp

from unibyd.errors import DemoError
from unibyd.human.demo import HandTrack, Side
from unibyd.human.rotations import matrices, quat_wxyz, rotation, to_world
from unibyd.human.synth.hand import hand_keypoints

FloatArray = npt.NDArray[np.float64]


def min_jerk(u: FloatArray) -> FloatArray:
    """Minimum-jerk progress s(u) for u in [0, 1]."""
    u = np.clip(u, 0.0, 1.0)
    return u**3 * (10.0 - 15.0 * u + 6.0 * u**2)


def compose(
    pos: FloatArray, quat: FloatArray, rel_pos: FloatArray, rel_quat: FloatArray
) -> tuple[FloatArray, FloatArray]:
    """The pose (pos, quat) of a frame given relative to the frame (pos, quat)."""
    return pos + matrices(quat) @ rel_pos, quat_wxyz(rotation(quat) * rotation(rel_quat))


def relative(pos: FloatArray, quat: FloatArray, other_pos: FloatArray, other_quat: FloatArray):
    """The pose of frame `other` in frame (pos, quat): the inverse of `compose`."""
    r = matrices(quat)
    return r.T @ (other_pos - pos), quat_wxyz(rotation(quat).inv() * rotation(other_quat))


@dataclasses.dataclass
class _Hand:
    pos: FloatArray
    quat: FloatArray
    pose: FloatArray
    grip: tuple[FloatArray, FloatArray] | None = None
    """The wrist pose in the object frame while attached."""
    frames: list[tuple[FloatArray, FloatArray, FloatArray]] = dataclasses.field(default_factory=list)


class Timeline:
    """Frames of one synthetic demonstration, built primitive by primitive."""

    def __init__(self, fps: float, obj_pos: npt.ArrayLike, obj_quat: npt.ArrayLike) -> None:
        self.fps = fps
        self.obj_pos, self.obj_quat = np.asarray(obj_pos, float), np.asarray(obj_quat, float)
        self.hands: dict[Side, _Hand] = {}
        self.obj_frames: list[tuple[FloatArray, FloatArray]] = []
        self.phases: list[tuple[str, int, int]] = []

    def add_hand(self, side: Side, pos: npt.ArrayLike, quat: npt.ArrayLike, pose: npt.ArrayLike) -> None:
        if self.obj_frames:
            raise DemoError("hands are added before the first frame")
        self.hands[side] = _Hand(np.asarray(pos, float), np.asarray(quat, float), np.asarray(pose, float))

    @property
    def num_frames(self) -> int:
        return len(self.obj_frames)

    def _steps(self, duration: float) -> FloatArray:
        if not self.obj_frames:  # the first frame: the initial state
            self._record()
        n = max(1, round(duration * self.fps))
        return min_jerk(np.arange(1, n + 1) / n)

    def _record(self) -> None:
        self.obj_frames.append((self.obj_pos.copy(), self.obj_quat.copy()))
        for hand in self.hands.values():
            if hand.grip is not None:
                hand.pos, hand.quat = compose(self.obj_pos, self.obj_quat, *hand.grip)
            hand.frames.append((hand.pos.copy(), hand.quat.copy(), hand.pose.copy()))

    def _phase(self, name: str, start: int) -> None:
        self.phases.append((name, start, self.num_frames))

    def wait(self, duration: float, name: str = "wait") -> None:
        start = self.num_frames
        for _ in self._steps(duration):
            self._record()
        self._phase(name, start)

    def move_hand(
        self,
        side: Side,
        pos: npt.ArrayLike,
        quat: npt.ArrayLike,
        duration: float,
        pose: npt.ArrayLike | None = None,
        name: str = "move_hand",
    ) -> None:
        """A free hand travels to the wrist pose (pos, quat), its hand parameters to `pose`."""
        hand = self.hands[side]
        if hand.grip is not None:
            raise DemoError(f"the {side} hand holds the object: move the object, or detach the hand first")
        start = self.num_frames
        p0, p1 = hand.pos.copy(), np.asarray(pos, float)
        h0, h1 = hand.pose.copy(), hand.pose.copy() if pose is None else np.asarray(pose, float)
        slerp = Slerp([0.0, 1.0], rotation(np.stack([hand.quat, np.asarray(quat, float)])))
        for s in self._steps(duration):
            hand.pos, hand.quat, hand.pose = p0 + s * (p1 - p0), quat_wxyz(slerp([s]))[0], h0 + s * (h1 - h0)
            self._record()
        self._phase(name, start)

    def shape_hand(self, side: Side, pose: npt.ArrayLike, duration: float, name: str = "shape_hand") -> None:
        """The hand parameters of `side` go to `pose` while the wrist stays (or follows the object)."""
        hand = self.hands[side]
        start = self.num_frames
        h0, h1 = hand.pose.copy(), np.asarray(pose, float)
        for s in self._steps(duration):
            hand.pose = h0 + s * (h1 - h0)
            self._record()
        self._phase(name, start)

    def move_object(self, pos: npt.ArrayLike, quat: npt.ArrayLike, duration: float, name: str = "move_object") -> None:
        """The object travels to (pos, quat); attached hands move rigidly with it."""
        if not any(h.grip is not None for h in self.hands.values()):
            raise DemoError("the object cannot move on its own: attach a hand first")
        start = self.num_frames
        p0, p1 = self.obj_pos.copy(), np.asarray(pos, float)
        slerp = Slerp([0.0, 1.0], rotation(np.stack([self.obj_quat, np.asarray(quat, float)])))
        for s in self._steps(duration):
            self.obj_pos, self.obj_quat = p0 + s * (p1 - p0), quat_wxyz(slerp([s]))[0]
            self._record()
        self._phase(name, start)

    def attach(self, side: Side) -> None:
        hand = self.hands[side]
        hand.grip = relative(self.obj_pos, self.obj_quat, hand.pos, hand.quat)

    def detach(self, side: Side) -> None:
        self.hands[side].grip = None

    def tracks(self) -> tuple[tuple[HandTrack, ...], FloatArray, FloatArray]:
        """The hand tracks (keypoints by forward kinematics) and the object trajectory (T, 3), (T, 4)."""
        tracks = []
        for side, hand in self.hands.items():
            pos = np.stack([f[0] for f in hand.frames])
            quat = np.stack([f[1] for f in hand.frames])
            joints = to_world(hand_keypoints(np.stack([f[2] for f in hand.frames]), side), pos, quat)
            tracks.append(HandTrack(side, joints, pos, quat))
        return (
            tuple(tracks),
            np.stack([f[0] for f in self.obj_frames]),
            np.stack([f[1] for f in self.obj_frames]),
        )
