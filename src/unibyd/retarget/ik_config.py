"""Settings of the keypoint IK (`retarget.ik.solve`)."""

from __future__ import annotations

import dataclasses
from typing import Literal

MIN_LEVER = 0.03
"""The smallest hinge lever [m] in the smoothness term (a joint that moves no mapped keypoint far)."""


@dataclasses.dataclass(frozen=True)
class IKConfig:
    """Settings of the keypoint IK."""

    solver: Literal["lm", "adam"] = "lm"
    """`lm`: batched Levenberg-Marquardt on analytic Jacobians; `adam`: the paper's Adam solver."""
    max_iters: int = 25
    """LM iterations per batch for the keypoints."""
    contact_iters: int = 25
    """LM iterations per batch for the penetration stage that follows (it starts converged)."""
    tol: float = 1e-3
    """LM: a frame has settled (and is frozen) when an accepted step improves its cost by less than
    this fraction; a batch stops when 99 % of its frames have. (On GRAB `cubesmall_lift`, Shadow:
    1e-5 / 1e-4 / 1e-3 gave 1.1 / 1.1 / 1.2 mm mean fingertip error in 5.4 / 4.7 / 3.9 s.)"""
    adam_tol: float = 1e-5
    """Adam: stop when the mean loss improves by less than this in 20 iterations (paper: 1e-5)."""
    adam_iters: int = 4000
    """Adam iterations per batch at most (paper: 4,000)."""
    lr_wrist: float = 8e-4
    """Adam learning rate of the wrist position and 6-D rotation (paper: 8e-4)."""
    lr_joints: float = 4e-4
    """Adam learning rate of the joint angles (paper: 4e-4)."""
    smooth_weight: float = 2.0
    """Weight of the temporal smoothness term [1/m^2]; wrist rotations count with a 10 cm lever and
    hinge joints with `hinge_lever`, so that all terms are in metres of keypoint motion. (At 10 with
    the hinges' own levers the Barrett's expert on GRAB `cubesmall_lift` has 9 frames of 666 with a
    finger joint over 10 rad/s instead of 58, but the built-in three-finger hand's synthetic pour
    has 31 mm fingertip error instead of 17 and its expert, fully supported, fails from 19 of 20
    start frames: see docs/retarget.md "Where the IK starts, and how smooth it is". That is the
    Jacobi sweep not settling: with `sweep="red_black"` and 50 iterations the pour has 14.7 mm and its
    supported expert succeeds from every start frame.)"""
    hinge_lever: float | None = 0.03
    """Lever [m] of every hinge joint in the smoothness term; None: each hinge's own, the fastest
    mapped keypoint per radian of that joint at mid-range (at least `MIN_LEVER`). 3 cm understates
    the Barrett's spread joints, which swing a 12 cm finger; their own levers alone change little
    (Barrett `cubesmall_lift`, 30 Hz: 62 -> 38 frames with a finger joint over 10 rad/s)."""
    rest_weight: float = 1e-7
    """Weight of the pull to the middle of each joint's range [1/rad^2]: negligible beside 0.1 mm
    of fingertip error, it only picks a posture where the keypoints leave joints undetermined."""
    init: Literal["mid", "home"] = "mid"
    """Joint angles the first frame's solve starts from (later batches start from the frame before):
    `mid`, the middle of each joint's range, or `home`, the construction pose (every joint at 0
    clamped into its range: the hand as its designer drew it). On GRAB `cubesmall_lift` the Barrett's
    index finger, started at mid-range (its spread at 90 deg, a saddle), curls on to 2.2-2.8 rad
    beside the thumb and presses the cube into the table (a lower fingertip error than opposing the
    thumb: 12.8 against 23.5 mm); from home it closes towards the thumb, and the expert's own actions keep
    the cube on its track for 63 steps instead of 24 (Retarget replay, 30 Hz). Neither start is
    better everywhere: grasps that hold (`benchmarks/grasp_hold.py`, 4 lifted GRAB sequences x 5 hands
    x 8 frames) 65 of 160 from home, 59 from mid, but the built-in three-finger hand's synthetic pour
    has 40 mm fingertip error from home against 17 from mid."""
    penetration_weight: float = 3000.0
    """Weight of penetration into the object and the table [1/m^2]."""
    penetration_margin: float = 0.003
    """Distance [m] kept between the hand's collision points and the object / table. (GRAB
    `cubesmall_lift`, Shadow: 2 / 3 mm gave 5.4 / 3.5 mm deepest MuJoCo penetration at 3.2 / 3.6 mm
    mean fingertip error.)"""
    attract_weight: float = 0.0
    """Weight [1/m^2] of a pull that brings a finger the human touches the object with onto its
    surface (`Contact.attract`): its link's nearest collision point to `penetration_margin` from the
    surface; LM only. Keypoints put a robot fingertip where the human's is, a pad's thickness and a
    finger's shape off the object. Off by default: at 300, GRAB `cubesmall_lift` / Inspire has the
    middle finger's link within 4 mm of the cube in 98 % of its contact frames (76 % without), but
    the grasps that hold in physics (`benchmarks/grasp_hold.py`, 5 hands x 4 objects x 8 grasps) go
    from 59 to 61 of 160 (Barrett 12 -> 9, Allegro 13 -> 16) while the IK takes 7-75 % longer."""
    attract_reach: float = 0.03
    """Pull only links whose nearest point is within this distance of the object [m] (a human finger
    on the object can leave a robot finger of another shape far from it; pulling it across would
    wreck the rest of the pose)."""
    batch_frames: int = 512
    """Frames optimised together."""
    sweep: Literal["jacobi", "red_black"] = "jacobi"
    """How LM (one small system per frame) meets the smoothness term, which couples each frame to its
    neighbours: `jacobi` moves every frame at once towards its neighbours' current solutions;
    `red_black` moves the even frames, then the odd ones towards the even ones' new solutions (a
    Gauss-Seidel sweep, each frame moving every other iteration)."""
    repair_iters: int = 25
    """LM iterations of the repair stage (0: none; LM only): after the contact stage, the frames where
    MuJoCo's collision of the hand's convex geoms with the object's pieces and the table finds a
    penetration deeper than `repair_depth` are solved again with MuJoCo's contacts as the rows in
    place of the distance-field ones (a thin object part can cross a link between two of the
    distance-field points; `retarget.collide`)."""
    repair_depth: float = 0.005
    """Penetration [m] by MuJoCo's collision above which a frame is repaired. At 1 mm every GRAB
    `cubesmall_lift` expert came out under 1 mm deep (from 1.8-3.5 mm), but UniBYD trained on the
    Panda's repaired expert stayed at 0 % through 500 epochs (seed 0) where the unrepaired one, run
    as a control the same day, reached 100 %: shallow penetrations are left as they are (the
    issue's bar is 5 mm), deep ones repaired."""
