"""Grasp-hold check: does a retargeted grasp carry its object without any support force?

The scene is posed at frames of the expert (hand and object, at rest; one env per frame), without the
table; the wrist servos hold each frame's wrist pose and the fingers its joint targets (with the grip
preload of `sim.grip`). For `settle` seconds the full object support holds the object where the demo
has it while the fingers close on it (a retargeted fingertip starts a few mm off the surface, and an
object let go at once falls before a finger arrives); then the support is switched off and the grasp
alone carries the object for `seconds`. Slip = how far the object moves in the wrist's frame from the
moment of release [m].
"""

from __future__ import annotations

import dataclasses

import numpy as np
import torch

from unibyd.hands.spec import HandModel
from unibyd.human.objects import ObjectShape
from unibyd.human.rotations import to_local
from unibyd.retarget.expert import ExpertTrajectory
from unibyd.sim.backend import make_backend
from unibyd.sim.grip import GripConfig
from unibyd.sim.physics import PhysicsConfig
from unibyd.sim.replay import expert_ctrl
from unibyd.sim.scene import build_scene
from unibyd.sim.state import StateLayout, expert_state
from unibyd.sim.support import ObjectTarget


@dataclasses.dataclass(frozen=True)
class HoldResult:
    """Per held frame (K,): the frame, final and largest slip [m], fall in world z [m], mean contacts."""

    frames: np.ndarray
    seconds: float
    slip_m: np.ndarray
    max_slip_m: np.ndarray
    drop_m: np.ndarray
    contacts: np.ndarray

    def held(self, tol: float = 0.005) -> np.ndarray:
        """(K,) bool: the object slipped less than `tol` [m] over the whole hold."""
        return self.max_slip_m < tol


def grasp_frames(expert: ExpertTrajectory, count: int = 8, min_fingers: int = 2) -> np.ndarray:
    """Up to `count` frames, evenly spread over those where at least `min_fingers` fingers of a hand
    touch the object and the object is off its start height by 1 cm or more (lifted)."""
    touching = np.max([h.contacts.sum(axis=1) for h in expert.hands], axis=0) >= min_fingers
    lifted = expert.obj_pos[:, 2] - expert.obj_pos[0, 2] >= 0.01
    cand = np.flatnonzero(touching & lifted)
    if not len(cand):
        raise ValueError("the expert never lifts the object with enough fingers on it")
    return cand[np.unique(np.linspace(0, len(cand) - 1, count).round().astype(int))]


def hold(
    hands: dict[str, HandModel], shape: ObjectShape, expert: ExpertTrajectory, physics: PhysicsConfig,
    frames: np.ndarray | None = None, seconds: float = 5.0, grip: GripConfig = GripConfig(), settle: float = 0.5,
    nthread: int | None = None,
) -> HoldResult:  # fmt: skip
    """Hold the grasps of `frames` (default: `grasp_frames`), all at once, one env per frame."""
    frames = grasp_frames(expert) if frames is None else np.asarray(frames, dtype=np.int64)
    n = len(frames)
    scene = build_scene(hands, shape, None, expert.obj_pos[frames[0]], physics=physics)
    backend = make_backend(scene, n, nthread=nthread)
    lay = StateLayout.of(scene.model)
    states = np.stack([expert_state(scene, expert, int(f)) for f in frames])
    states[:, lay.qvel] = 0.0
    backend.reset(np.arange(n), states)
    backend.set_ctrl(expert_ctrl(scene, expert, shape, grip, frames))
    ten = backend.tensors
    hand = ten.hands[next(iter(scene.hands))]

    def local() -> np.ndarray:
        obj, wrist, quat = (x.numpy().astype(np.float64) for x in (ten.obj_pos, hand.wrist_pos, hand.wrist_quat))
        return to_local(obj[:, None], wrist, quat)[:, 0]

    backend.set_object_support(
        ObjectTarget.at_rest(*(torch.as_tensor(x[frames]) for x in (expert.obj_pos, expert.obj_quat))), 1.0
    )
    for _ in range(round(settle / backend.dt)):
        backend.step()
    backend.set_object_support(ObjectTarget.at_rest(torch.zeros((n, 3)), torch.zeros((n, 4))), 0.0)
    start, z0 = local(), ten.obj_pos[:, 2].numpy().copy()
    worst, contacts = np.zeros(n), np.zeros(n)
    steps = round(seconds / backend.dt)
    for _ in range(steps):
        backend.step()
        worst = np.maximum(worst, np.linalg.norm(local() - start, axis=1))
        contacts += hand.object_contacts.numpy()
    slip = np.linalg.norm(local() - start, axis=1)
    return HoldResult(frames, seconds, slip, worst, z0 - ten.obj_pos[:, 2].numpy(), contacts / steps)
