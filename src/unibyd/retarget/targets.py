"""The IK's targets from the human keypoints: the robot / human size factor, the virtual finger's
weights (a robot finger that follows several human ones), the fingers' opposition to the thumb, and
fingertip targets kept on the object's surface (`retarget.pipeline`)."""

from __future__ import annotations

from typing import TYPE_CHECKING

import mujoco
import numpy as np
import torch

from unibyd.hands.spec import HandModel
from unibyd.human.rotations import to_local, to_world
from unibyd.human.skeleton import FINGER_KEYPOINTS, FINGERS
from unibyd.retarget.contact import TorchSdf
from unibyd.retarget.mapping import Mapping, human_finger, human_groups

if TYPE_CHECKING:
    from unibyd.retarget.pipeline import RetargetConfig


def hand_scale(hand: HandModel, mapping: Mapping, joints: np.ndarray) -> float:
    """Robot / human finger length: palm site -> finger joints -> tip on the robot, wrist -> MCP ->
    ... -> tip on the human (median over the demo's frames), averaged over the non-thumb fingers.

    `joints`: human keypoints (T, 21, 3) [m]."""
    m = hand.model
    data = mujoco.MjData(m)
    data.qpos[:] = hand.home_qpos()
    mujoco.mj_kinematics(m, data)
    groups = human_groups(hand)
    robot, human = [], []
    for f in hand.morphology.fingers:
        if f.role == "thumb" and hand.morphology.n_fingers > 1:
            continue
        names = ["kp_palm", *(f"kp_{f.role}_{k}" for k in range(len(f.bodies))), f"tip_{f.role}"]
        pts = np.array([data.site_xpos[m.site(n).id] for n in names])
        robot.append(np.linalg.norm(np.diff(pts, axis=0), axis=1).sum())
        lengths = []
        for g in groups[f.role]:
            chain = joints[:, [0, *FINGER_KEYPOINTS[g]]]
            lengths.append(np.median(np.linalg.norm(np.diff(chain, axis=1), axis=2).sum(axis=1)))
        human.append(float(np.mean(lengths)))
    return float(np.clip(np.mean(robot) / np.mean(human), 0.3, 3.0))


def virtual_finger_weights(distance: np.ndarray, temperature: float) -> np.ndarray:
    """Per-frame weights (T, G) of G human fingers forming one virtual finger, from their fingertips'
    signed distances to the object (T, G) [m]: `w_g ∝ exp(-(d_g - d_min) / (temperature + d_min))`
    with `d = max(d, 0)` and `d_min` the nearest finger's. Near the object the nearest fingers dominate
    (a finger 5 cm further off than the nearest one weighs e^-5 at 1 cm temperature); far from it
    (approach, release) the scale grows with `d_min` and the weights tend to the plain mean. Smooth in
    the distances, so the target does not jump when the grasping finger changes."""
    d = np.maximum(np.asarray(distance, dtype=np.float64), 0.0)
    d_min = d.min(axis=1, keepdims=True)
    w = np.exp(-(d - d_min) / (temperature + d_min))
    return w / w.sum(axis=1, keepdims=True)


def _grid_normals(sdf: TorchSdf, local: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Signed distance (...) [m] (+inf off the grid) and unit outward normal (..., 3) of the collision
    shape's distance grid at object-frame points (..., 3)."""
    d, grad = sdf.query(torch.as_tensor(local, dtype=sdf.origin.dtype))
    n = grad / grad.norm(dim=-1, keepdim=True).clamp_min(1e-12)
    return d.numpy(), n.numpy()


def thumb_opposition(sdf: TorchSdf, local_tips: np.ndarray, near: float) -> np.ndarray:
    """How each human fingertip opposes the thumb, (T, 5) in [-1, 1]: `-n_g . n_thumb` of the outward
    surface normals at the fingertips (object-frame points (T, 5, 3), `FINGERS` order; the object's
    distance grid `sdf`) — 1 on the face opposite the thumb's, 0 on a face beside it, -1 on its side;
    1 in frames where the thumb tip is farther than `near` [m] from the object (no grasp to oppose)
    and for fingertips off the grid."""
    dist, normal = _grid_normals(sdf, local_tips)
    out = -(normal * normal[:, :1]).sum(axis=-1)
    out[(dist[:, :1] > near) | ~np.isfinite(dist[:, :1]) | ~np.isfinite(dist)] = 1.0
    return out


def grasp_distance(sdf: TorchSdf, local_tips: np.ndarray, distance: np.ndarray, config: RetargetConfig) -> np.ndarray:
    """Effective distances (T, 5) [m] of the human fingertips (object-frame points (T, 5, 3), `FINGERS`
    order) to the object for `virtual_finger_weights`: their signed distances `distance` (T, 5), at
    least 0, plus `vf_opposition (1 - o) / 2` with `o` the finger's opposition to the thumb."""
    d = np.maximum(distance, 0.0)
    if config.vf_opposition > 0:
        d = d + config.vf_opposition * (1.0 - thumb_opposition(sdf, local_tips, config.vf_thumb_near)) / 2.0
    return d


def surface_targets(sdf: TorchSdf, points: np.ndarray, obj_pos: np.ndarray, obj_quat: np.ndarray) -> np.ndarray:
    """World points (T, K, 3) with those inside the object (its distance grid `sdf`) moved onto its
    surface along the outward normal, `p + (-d) n` (object pose (T, 3), (T, 4)); others unchanged."""
    local = to_local(points, obj_pos, obj_quat)
    dist, normal = _grid_normals(sdf, local)
    inside = (dist < 0)[..., None]
    return to_world(np.where(inside, local - np.where(inside, dist[..., None], 0.0) * normal, local), obj_pos, obj_quat)


def human_targets(
    mapping: Mapping, joints: np.ndarray, scale: float, about: str, tip_distance: np.ndarray | None = None,
    temperature: float = 0.01,
) -> tuple[np.ndarray, np.ndarray]:  # fmt: skip
    """(targets (T, K, 3), unscaled (T, K, 3)) of the mapping's links from keypoints (T, 21, 3).

    A link that follows several human keypoints (a virtual finger) takes their mean, or with
    `tip_distance` (T, 5) [m], each human finger's (effective) fingertip-object distance in `FINGERS`
    order, the mean weighted by `virtual_finger_weights` of the fingers the keypoints belong to."""
    links = []
    for lk in mapping.links:
        pts = joints[:, list(lk.human)]
        fingers = [human_finger(h) for h in lk.human]
        if len(lk.human) > 1 and tip_distance is not None and None not in fingers:
            w = virtual_finger_weights(tip_distance[:, [FINGERS.index(f) for f in fingers if f]], temperature)
            links.append((pts * w[..., None]).sum(axis=1))
        else:
            links.append(pts.mean(axis=1))
    raw = np.stack(links, axis=1)
    tips = mapping.tips
    if about == "wrist":
        centre = joints[:, 0:1]
        return centre + scale * (raw - centre), raw
    w = mapping.weights()[tips]
    centre = (raw[:, tips] * w[None, :, None]).sum(axis=1, keepdims=True) / w.sum()
    out = centre + scale * (raw - centre)
    out[:, tips] = raw[:, tips]
    return out, raw
