"""Ground truth for the hands the tests load: counted by hand from the URDF/MJCF sources.

N_body = rigid bodies after fixed links merge, root (wrist base) excluded; see hands.morphology.
"""

from __future__ import annotations

# file (relative to shared/assets/hands) -> (N_finger, D_h, N_body, roles)
SHARED_HANDS: dict[str, tuple[int, int, int, tuple[str, ...]]] = {
    "panda_gripper/panda_gripper_glb.urdf": (2, 1, 2, ("thumb", "index")),
    "barrett_hand/bhand_model.urdf": (3, 8, 8, ("thumb", "index", "middle")),
    "allegro_hand/allegro_hand_right.urdf": (4, 16, 16, ("thumb", "index", "middle", "ring")),
    "allegro_hand/allegro_hand_left.urdf": (4, 16, 16, ("thumb", "index", "middle", "ring")),
    "inspire_hand/inspire_hand_right.urdf": (5, 6, 12, ("thumb", "index", "middle", "ring", "little")),
    "inspire_hand/inspire_hand_left.urdf": (5, 6, 12, ("thumb", "index", "middle", "ring", "little")),
    # Shadow: 24 joints; WRJ1/WRJ2 sit above the palm and are locked (the floating wrist replaces them)
    "shadow_hand/shadow_hand_right.urdf": (5, 22, 22, ("thumb", "index", "middle", "ring", "little")),
    "shadow_hand/shadow_hand_left.urdf": (5, 22, 22, ("thumb", "index", "middle", "ring", "little")),
}

# the thumb / opposing finger's leaf link of every shared hand, checked by eye in the renders
SHARED_THUMB_LINK: dict[str, str] = {
    "panda_gripper/panda_gripper_glb.urdf": "panda_leftfinger",
    "barrett_hand/bhand_model.urdf": "finger_3_dist_link",
    "allegro_hand/allegro_hand_right.urdf": "link_15.0",
    "inspire_hand/inspire_hand_right.urdf": "thumb_distal",
    "shadow_hand/shadow_hand_right.urdf": "thdistal",
}

BUILTIN: dict[str, tuple[int, int, int]] = {
    "parallel_gripper": (2, 1, 2),
    "three_finger": (3, 10, 11),
    "five_finger_underactuated": (5, 6, 12),
    "five_finger_dexterous": (5, 20, 20),
}
