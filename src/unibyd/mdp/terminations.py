"""Success and failure of an episode (appendix "Success and Failure Criteria").

Training, at trajectory frame `t` (the frame the env's state corresponds to), after `t_min` steps of
the episode:

- imitation phase (`Schedule.strict`): failed if the object is off by more than `delta_pos S^3` or
  `delta_rot S^3`, a key fingertip (thumb, index, middle) by more than its `delta_finger S`, or a
  fingertip touches the object where the expert's does not (unintended contact);
- afterwards: the object deviations, and fewer than `N_min` contact regions of the hand(s) on the
  object (2 for one hand, 3 for two) at a frame where the expert holds it with at least `N_min`
  fingertips; a region is a finger (any of its links) or the palm, counted once however many contact
  points it has (`HandTensors.contact_regions`), and a finger whose fingertip link is within
  `contact_near` of the object counts (`mdp.proximity`: a resting finger has no MuJoCo contact);
  with `contact_lifted` > 0, only where the expert's object is off the table by more than that;
- always: the sanity speed limits (a run-away simulation) and a diverged simulation.
- `C_suc = (t + 1 + T_stable >= T_max) and not failed`: the episode ends successfully `T_stable`
  frames before the trajectory's end.

Thresholds the paper leaves open are ManipTrans's (`../shared/NOTES-peers.md`): `delta_pos = 0.02 /
0.343` m and `delta_rot = 30 deg / 0.343` (2 cm and 30 deg once `S = 0.7`), fingertips `d / 0.7`
with d = 4 / 4.5 / 5 cm for thumb / index / middle, `t_min = 8`, the speed limits. One departure:
ManipTrans's unintended contact is a fingertip *within 5 mm* of the object; here it is a fingertip
*touching* it (the contact sensor; `epsilon_coll = 0`), which needs no distance query per fingertip
and step. The sensor sees the whole fingertip *link*, which reaches 2-3 cm behind the fingertip
point, so the expert "has contact" where the human finger touches *or* the retargeted fingertip point
is within `expert_touch` = 3 cm of the object: measured on the synthetic handover, a gripper that
follows the expert within 2 mm brushes the object with its jaw while the expert's fingertip point is
2.5 cm away and the human's finger has not touched yet. A long fingertip link can lie along the
object with its fingertip point farther still, so the expert also "has contact" where its fingertip
link (in the expert's kinematic pose) is within `expert_link` = 1 cm of it (the paper's `c_target` is
the demonstration's contact; the retargeted hand's own links are part of that demonstration).
Measured (GRAB `cubesmall_lift`, the Barrett, whose distal links are 6 cm long): the index finger
follows a human index that hovers beside the cube, its link 0.6-6.4 mm off the cube at 117 frames
within 5 mm while its fingertip point is 3-7 cm away, and the expert's own actions at `beta = 1`
ended on this test from 34 of 63 start frames (16 succeeded); counting the expert's links within
5 mm or 1 cm, 24 succeed and 17 end on it; with the home-start expert (`IKConfig(init="home",
hinge_lever=None, smooth_weight=10)`) 1 cm leaves none ending on it, 5 mm 30. The Inspire's and the
Panda's experts have no such frame. Of those 17, 16 came a frame or two after the human let go
(the physical finger still on the cube, the PD's lag), so the expert also counts as at the object
for `expert_touch_window` = 0.1 s around each frame where it is: 1 ends on it, and the rest end on
the fingertip test where the expert's joints jump (the IK switches posture between frames: the
Barrett's middle-finger spread by 1.57 rad in one frame at frame 222).

`N_contact`: the paper counts "effective contact points on the object's surface" in the phase that
frees the policy from the expert's fingertip positions, so every region of the hand counts, not only
the fingertip links: a grasp against a finger's middle link or the palm is a grasp. Several contact
points of one finger or of the palm count once (a fingertip pressed flat on a face has up to 4).

Evaluation uses only the fixed test: PE <= 3 cm and OE <= 30 deg at every step (`bench.metrics`).
"""

from __future__ import annotations

import dataclasses
import math
from typing import Literal

import torch
from torch import Tensor

from unibyd.bench.metrics import POS_TOL_M, ROT_TOL_RAD

KEY_ROLES = ("thumb", "index", "middle")


@dataclasses.dataclass(frozen=True)
class TerminationConfig:
    """Failure thresholds and the success window."""

    t_min: int = 8
    """Steps of an episode before any failure counts."""
    obj_pos: float = 0.02 / 0.343
    """`delta_pos` [m]."""
    obj_rot: float = math.radians(30.0) / 0.343
    """`delta_rot` [rad]."""
    tip_thumb: float = 0.04 / 0.7
    """`delta_finger` of the thumb [m]; the index and middle below."""
    tip_index: float = 0.045 / 0.7
    """`delta_finger` of the index [m]."""
    tip_middle: float = 0.05 / 0.7
    """`delta_finger` of the middle and the other fingers [m]."""
    tip_check_near: float = 0.10
    """Fingertip deviation is checked only for expert fingertips this close to the object [m] (not in
    ManipTrans, which checks always). Measured (GRAB cubesmall_lift, Panda): after the release the
    human hand leaves at 1 m/s, the PD wrist lags 5.6 cm at the window's last frame, and every
    training episode failed 3 frames before its success (expert actions at beta 0.3: 1 of 34 start
    frames succeeded; the object was within 0.6 mm). A lagging hand far from the object changes
    nothing about the task."""
    expert_touch: float = 0.03
    """An expert fingertip this close to the object [m] counts as the expert being at the object,
    besides the human's contact flag (see the module docstring)."""
    expert_link: float = 0.01
    """So does an expert fingertip *link* this close to the object [m] (its collision surface in the
    expert's kinematic pose, `HandTargets.tiplink_distance`); 0: off. See the module docstring."""
    expert_touch_window: float = 0.1
    """...and the expert counts as at the object this many seconds before and after a frame where it
    is (the controller's lag when a finger lets go); 0: that frame only."""
    n_min_one_hand: int = 2
    """`N_min`: contacts a one-hand task's goal phase needs while the expert holds the object."""
    n_min_two_hands: int = 3
    """`N_min` of a two-hand task."""
    contact_count: Literal["regions", "points"] = "regions"
    """What `N_contact` counts: `regions` (default, the `contact_regions` extension: each finger and
    the palm once, see the module docstring) or `points` (the appendix's "effective contact points":
    MuJoCo's hand-object contacts)."""
    contact_near: float = 0.005
    """In the contact count, a finger also counts where its fingertip link is within this distance
    [m] of the object (`mdp.proximity`; ManipTrans's 5 mm for "in contact"); 0: touching only."""
    contact_lifted: float = 0.0
    """With > 0, the contact count applies only at frames where the expert's object is more than
    this [m] above its height at the window's first frame (off the table: only then does it need a
    grasp); 0: at every frame where the expert holds it with `N_min` fingertips. Measured (two-hand
    synthetic lift, UniBYD seed 0's kept checkpoint, which succeeds in every evaluation trial): from
    frame 0 its greedy policy touches the box at step 44 and holds it with 3 regions from step ~80,
    where the expert has 4 fingertips on it from frame 18, so in the goal phase every one of its 64
    training episodes from frame 0 ended on this test at step 18. Trained with 1 cm (the
    `lifted_contacts` bench method, seeds 0-1) the annealing engages, but the policy loses the task
    once the support is gone (24 % on seed 1), hence off by default (docs/results.md). At fixed
    weights (`lifted_fixed`) it collapses the same way: the test does it, not the annealing."""
    t_stable: int = 3
    """`T_stable` [frames]."""
    max_wrist_speed: float = 100.0
    """Sanity limits (SI units, ManipTrans's), always on: wrist speed [m/s]."""
    max_wrist_ang_speed: float = 200.0
    """Wrist angular speed limit [rad/s]."""
    max_joint_speed: float = 100.0
    """Finger joint speed limit [rad/s or m/s]."""
    max_obj_speed: float = 100.0
    """Object speed limit [m/s]."""
    max_obj_ang_speed: float = 200.0
    """Object angular speed limit [rad/s]."""


def object_deviation(pe: Tensor, oe: Tensor, scale: float, cfg: TerminationConfig) -> Tensor:
    """`|p - p^E| > delta_pos S^3 or theta > delta_rot S^3`, from errors (N,) [m], [rad]."""
    s3 = scale**3
    return (pe > cfg.obj_pos * s3) | (oe > cfg.obj_rot * s3)


def fingertip_deviation(
    tip_err: Tensor, roles: list[str], scale: float, cfg: TerminationConfig, checked: Tensor | None = None
) -> Tensor:
    """A key fingertip (thumb / index / middle) farther than `delta_finger S` from the expert's; `tip_err`
    (N, F) [m] in `roles` order; `checked` (N, F) bool: the fingertips to check (default all)."""
    out = torch.zeros(tip_err.shape[0], dtype=torch.bool)
    for f, role in enumerate(roles):
        if role in KEY_ROLES:
            over = tip_err[:, f] > getattr(cfg, f"tip_{role}") * scale
            out |= over if checked is None else over & checked[:, f]
    return out


def expert_touching(
    contacts: Tensor, tip_distance: Tensor, tiplink_distance: Tensor, cfg: TerminationConfig, fps: float
) -> Tensor:
    """(T, F) bool: where the expert is at the object for the unintended-contact test, from its
    per-frame (T, F) human contact labels, fingertip-point and fingertip-link distances [m] (see
    `TerminationConfig.expert_touch`, `expert_link`, `expert_touch_window`)."""
    at = contacts | (tip_distance < cfg.expert_touch) | (tiplink_distance < cfg.expert_link)
    w = round(cfg.expert_touch_window * fps)
    if w <= 0:
        return at
    # any frame within w of t: a max-pool over time, per fingertip
    pooled = torch.nn.functional.max_pool1d(at.T.float()[None], 2 * w + 1, stride=1, padding=w)[0]
    return pooled.T > 0


def unintended_contact(touching: Tensor, expert_contact: Tensor) -> Tensor:
    """A fingertip touches the object where the expert's does not; both (N, F) bool."""
    return (touching & ~expert_contact).any(-1)


def too_few_contacts(n_contact: Tensor, n_expert: Tensor, n_min: int) -> Tensor:
    """`N_contact < N_min` at frames where the expert holds the object with `>= N_min` fingertips; (N,)
    counts (`N_contact`: the robot's contact regions, `n_expert`: the expert's fingertips in contact)."""
    return (n_expert >= n_min) & (n_contact < n_min)


def lifted_frames(obj_pos: Tensor, above: float) -> Tensor:
    """(T,) bool: the expert's object (T, 3) [m] is more than `above` [m] higher than at frame 0."""
    return obj_pos[:, 2] - obj_pos[0, 2] > above


def episode_succeeds(frame: Tensor, t_max: Tensor | int, failed: Tensor, t_stable: int) -> Tensor:
    """`C_suc = (t + 1 + T_stable >= T_max) and not failed`, frames (N,)."""
    return (frame + 1 + t_stable >= t_max) & ~failed


def evaluation_failure(pe: Tensor, oe: Tensor) -> Tensor:
    """The fixed test violated: `PE > 3 cm or OE > 30 deg` (N,)."""
    return (pe > POS_TOL_M) | (oe > ROT_TOL_RAD)
