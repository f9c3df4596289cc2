"""The MANO-21 hand skeleton: keypoint names, topology, wrist frame and measured human proportions.

Keypoint order (MANO / manopth): 0 wrist; 1-4 thumb CMC, MCP, IP, tip; 5-8 index MCP, PIP, DIP,
tip; 9-12 middle; 13-16 ring; 17-20 little. The tips are MANO surface vertices.

Wrist frame (the frame of `wrist_quat`) for a right hand: +z from the wrist toward the fingers,
+x out of the palm (the side the fingers flex to), +y toward the thumb. A left hand is the mirror
image: the same +z and +x, and +y away from the thumb. This is the frame of the GRAB data and of
UniBYD's built-in robot hands.

Proportions and joint ranges below were measured from the GRAB subject-s1 keypoints
(`benchmarks/human_grab_stats.py` measures the bones' spread and the palm's rigidity on them).
"""

from __future__ import annotations

import numpy as np

NUM_KEYPOINTS = 21
FINGERS: tuple[str, ...] = ("thumb", "index", "middle", "ring", "little")
_JOINTS = {"thumb": ("cmc", "mcp", "ip", "tip")} | {f: ("mcp", "pip", "dip", "tip") for f in FINGERS[1:]}
KEYPOINT_NAMES: tuple[str, ...] = ("wrist", *(f"{finger}_{joint}" for finger in FINGERS for joint in _JOINTS[finger]))
PARENTS: tuple[int, ...] = (-1, 0, 1, 2, 3, 0, 5, 6, 7, 0, 9, 10, 11, 0, 13, 14, 15, 0, 17, 18, 19)
"""Parent keypoint of each keypoint (-1 for the wrist)."""
FINGER_KEYPOINTS: dict[str, tuple[int, int, int, int]] = {
    finger: (1 + 4 * k, 2 + 4 * k, 3 + 4 * k, 4 + 4 * k) for k, finger in enumerate(FINGERS)
}
"""The four keypoints of each finger, proximal to distal."""
TIPS: tuple[int, ...] = (4, 8, 12, 16, 20)
"""Fingertip keypoints in `FINGERS` order."""
PALM_KEYPOINTS: tuple[int, ...] = (0, 1, 5, 9, 13, 17)
"""Keypoints rigid in the wrist frame (wrist, thumb CMC, the four MCPs): the pose invariant."""
BONES: tuple[tuple[int, int], ...] = tuple((PARENTS[k], k) for k in range(1, NUM_KEYPOINTS))
"""(parent, child) keypoint pairs; bone i ends at keypoint i + 1."""
TIP_BONES: tuple[int, ...] = tuple(k - 1 for k in TIPS)
"""Indices into `BONES` of the last bone of each finger (ending at a surface vertex)."""

# Measured on GRAB s1: palm keypoints in the wrist frame [m] (constant within 0.01 mm in the data).
PALM_TEMPLATE = np.array(
    [
        [0.0, 0.0, 0.0],
        [0.0144, 0.0281, 0.0218],
        [0.0042, 0.0204, 0.0846],
        [0.0021, -0.0043, 0.0931],
        [0.0055, -0.0281, 0.0817],
        [0.0109, -0.0447, 0.0683],
    ]
)
"""Positions of `PALM_KEYPOINTS` in the right-hand wrist frame [m]."""

BONE_LENGTHS = 1e-3 * np.array(
    [
        *(38.3, 31.2, 27.2, 36.2),  # thumb: wrist-CMC, CMC-MCP, MCP-IP, IP-tip
        *(87.2, 33.4, 23.4, 26.4),  # index: wrist-MCP, MCP-PIP, PIP-DIP, DIP-tip
        *(93.3, 31.8, 24.7, 28.9),  # middle
        *(86.6, 29.4, 24.8, 26.5),  # ring
        *(82.4, 20.4, 20.0, 25.3),  # little
    ]
)
"""Median length of each bone in `BONES` order over the 142 GRAB s1 sequences [m]."""

BONE_TOLERANCE = np.where(np.isin(np.arange(len(BONES)), TIP_BONES), 6e-3, 2e-3)
BONE_TOLERANCE[TIP_BONES[-1]] = 20e-3
"""Allowed spread (99.5th minus 0.5th percentile) of a bone's length within one demo [m].

Joint-to-joint bones are exactly rigid in MANO data (spread 0.0 mm in GRAB s1); the last bone ends
at a surface vertex and stretches with the skin: up to 4.2 mm for the thumb to ring fingers and up
to 14.3 mm for the little finger in GRAB s1.
"""

# Joint ranges [rad] of the procedural hand, inside the 0.5-99.5 percentiles measured on GRAB s1
# (MCP flexion -61..129 deg with a crude rest axis, PIP 4..105, DIP 1..53, thumb MCP 3..40, IP 3..46).
FINGER_FLEX_LIMITS = np.radians(np.array([[-20.0, 90.0], [0.0, 105.0], [0.0, 55.0]]))
"""(MCP, PIP, DIP) flexion ranges of the four long fingers [rad]."""
FINGER_ABDUCTION_LIMIT = np.radians(20.0)
"""MCP abduction range of the long fingers, +/- [rad]."""
THUMB_FLEX_LIMITS = np.radians(np.array([[-20.0, 60.0], [0.0, 40.0], [0.0, 46.0]]))
"""(CMC, MCP, IP) flexion ranges of the thumb [rad]."""
THUMB_OPPOSITION_LIMITS = np.radians(np.array([0.0, 70.0]))
"""CMC opposition range of the thumb (rotation toward the palm) [rad]."""


def bone_lengths(joints: np.ndarray) -> np.ndarray:
    """Bone lengths of keypoints `joints` (..., 21, 3) [m] -> (..., 20) [m], in `BONES` order."""
    parents = np.asarray(PARENTS[1:])
    return np.linalg.norm(joints[..., 1:, :] - joints[..., parents, :], axis=-1)
