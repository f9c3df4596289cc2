"""The observation: the unified morphological representation (UMR) of each hand plus the task
observation, one fixed-size vector for every hand and task (paper, "Unified Morphological
Representation"; the task part is this implementation's, the paper leaves it open).

Per hand slot (`actions.SLOTS`: right, left; an absent hand's block is zeros with `present = 0`):

- `present` (1): 1 if the task has this hand;
- `base` (13), `s_base`: wrist position [m] from the object's start, quaternion (w >= 0), linear and
  angular velocity (world frame);
- `joint` (4 D_max), `s_joint_pad`: q, cos q, sin q, qdot of the D_h actuated joints, each block
  zero-padded to D_max;
- `morph` (3): `v_morph = [N_finger, D_h, N_body]` / [5, D_max, 30] (fixed scale);
- `object` (13): object position, orientation, linear and angular velocity in the wrist frame;
- `tips` (15): fingertip positions relative to the object, wrist frame, in role slots thumb..little;
- `tip_force` (5): log(1 + ||F||) of each fingertip's contact force on the object [N];
- `tip_touch` (5): the fingertip touches the object; `tip_mask` (5): the hand has this fingertip;
- `future` (K (26 + D_max)): per look-ahead frame, the expert's wrist offset and rotation vector
  (wrist frame), joint offsets (padded), fingertip offsets (wrist frame) and contacts.

Then the task block: `phase` (frame / last frame), the object relative to its start and its world
velocities (9), and per look-ahead frame the expert object's offset and rotation vector (world, 6).

A scene without an object (a hand-only task, ManipTrans's first stage) observes zeros in every part
about the object (`OBJECT_PARTS`, `ObsLayout.hand_columns`).

`present`, `morph`, `tip_mask` and `phase` are left out of running normalisation (`norm_mask` False):
with one hand `v_morph` is a constant whose running variance is 0, and a mixed-hand batch must not
have its descriptor rescaled by the mix of the batch.
"""

from __future__ import annotations

import dataclasses

import torch
from torch import Tensor

from unibyd.hands.morphology import ROLES
from unibyd.mdp.actions import D_MAX, SLOTS, SpaceError
from unibyd.mdp.targets import ExpertTargets
from unibyd.sim.quat import quat_conj, quat_mul, quat_to_matrix, quat_to_rotvec
from unibyd.sim.scene import Scene
from unibyd.sim.tensors import SimTensors

MORPH_SCALE = (5.0, float(D_MAX), 30.0)
OBJECT_PARTS = ("object", "tips", "tip_force", "tip_touch", "object_future")
"""The observation parts (per hand slot or task) about the object."""
F_SLOTS = len(ROLES)


@dataclasses.dataclass(frozen=True)
class ObsConfig:
    """What the task observation contains."""

    future: tuple[int, ...] = (1, 2, 3)
    """Look-ahead frames of expert targets (1 = the next frame, the step's target)."""
    d_max: int = D_MAX
    """`D_max`: joint slots of `s_joint_pad`."""
    morph: bool = True
    """Observe `v_morph` (False: zeros there, the appendix's ablation "without v_morph")."""


@dataclasses.dataclass(frozen=True)
class ObsLayout:
    """Named parts of the observation vector and which of them running statistics may rescale."""

    parts: dict[str, slice]
    size: int
    norm_mask: Tensor  # (size,) bool

    @classmethod
    def of(cls, cfg: ObsConfig) -> ObsLayout:
        d, k = cfg.d_max, len(cfg.future)
        spec: list[tuple[str, int, bool]] = []
        for s in SLOTS:
            spec += [
                (f"{s}/present", 1, False), (f"{s}/base", 13, True), (f"{s}/joint", 4 * d, True),
                (f"{s}/morph", 3, False), (f"{s}/object", 13, True), (f"{s}/tips", 3 * F_SLOTS, True),
                (f"{s}/tip_force", F_SLOTS, True), (f"{s}/tip_touch", F_SLOTS, True),
                (f"{s}/tip_mask", F_SLOTS, False), (f"{s}/future", k * (6 + d + 4 * F_SLOTS), True),
            ]  # fmt: skip
        spec += [("phase", 1, False), ("object", 9, True), ("object_future", 6 * k, True)]
        parts, mask, start = {}, [], 0
        for name, n, norm in spec:
            parts[name] = slice(start, start + n)
            mask += [norm] * n
            start += n
        return cls(parts, start, torch.tensor(mask, dtype=torch.bool))

    def hand_columns(self) -> Tensor:
        """(size,) bool: False on the parts about the object (its pose and velocities, the fingertips
        relative to it, fingertip forces and touches, its future): what a hand-only task observes as
        zeros and a residual policy's base never sees."""
        out = torch.ones(self.size, dtype=torch.bool)
        for name, sl in self.parts.items():
            if name.split("/")[-1] in OBJECT_PARTS:
                out[sl] = False
        return out


def to_frame(rot: Tensor, v: Tensor) -> Tensor:
    """World vectors `v` (N, ..., 3) in the frame of rotations `rot` (N, 3, 3): `R^T v`."""
    shape = v.shape
    flat = v.reshape(shape[0], -1, 3)
    return torch.einsum("nji,nkj->nki", rot, flat).reshape(shape)


def canonical(q: Tensor) -> Tensor:
    """The quaternion of each pair `+-q` with `w >= 0`."""
    return torch.where(q[..., :1] < 0, -q, q)


def joint_features(q: Tensor, qdot: Tensor, d_max: int) -> Tensor:
    """`s_joint_pad = [q 0, cos q 0, sin q 0, qdot 0]`, each block padded from D_h to `d_max`; (N, 4 d_max)."""
    n, d = q.shape
    out = torch.zeros((n, 4, d_max), dtype=q.dtype)
    out[:, 0, :d], out[:, 1, :d], out[:, 2, :d], out[:, 3, :d] = q, torch.cos(q), torch.sin(q), qdot
    return out.reshape(n, 4 * d_max)


class ObsBuilder:
    """Observations (N, size) of the envs of one scene and expert."""

    def __init__(self, scene: Scene, targets: ExpertTargets, cfg: ObsConfig) -> None:
        self.cfg = cfg
        self.layout = ObsLayout.of(cfg)
        self.targets = targets
        self.origin = targets.obj_pos[0]
        self.has_object = scene.object_qpos >= 0
        self.hand_columns = self.layout.hand_columns()
        self.tip_slots: dict[str, Tensor] = {}
        self.joint_cols: dict[str, Tensor] = {}
        self.morph: dict[str, Tensor] = {}
        for side, hand in scene.hands.items():
            unknown = [r for r in hand.fingertip_roles if r not in ROLES]
            if unknown:
                raise SpaceError(
                    f"hand {hand.name!r}: fingertip roles {unknown} have no observation slot; slots: {ROLES}"
                )
            self.tip_slots[side] = torch.tensor([ROLES.index(r) for r in hand.fingertip_roles])
            m = hand.model
            cols = [int(m.jnt_qposadr[m.joint(j).id]) - 6 for j in hand.morphology.actuated_joints]
            if len(cols) > cfg.d_max:
                raise SpaceError(f"hand {hand.name!r} has D_h = {len(cols)} > D_max = {cfg.d_max}; raise --obs.d-max")
            self.joint_cols[side] = torch.tensor(cols, dtype=torch.long)
            self.morph[side] = torch.as_tensor(hand.morphology.descriptor, dtype=torch.float32) / torch.tensor(
                MORPH_SCALE
            )

    def _slots(self, side: str, x: Tensor) -> Tensor:
        """Per-fingertip values (N, F, ...) into the role slots (N, 5, ...), zeros where absent."""
        out = torch.zeros((x.shape[0], F_SLOTS, *x.shape[2:]), dtype=x.dtype)
        out[:, self.tip_slots[side]] = x
        return out

    def __call__(self, sim: SimTensors, frame: Tensor) -> Tensor:
        """Observations (N, size) of envs at trajectory frames `frame` (N,) long."""
        lay, p, cfg, e = self.layout, self.layout.parts, self.cfg, self.targets
        n, last = frame.shape[0], e.num_frames - 1
        obs = torch.zeros((n, lay.size), dtype=torch.float32)
        ahead = [(frame + k).clamp(max=last) for k in cfg.future]
        for side, h in sim.hands.items():
            et = e.hands[side]
            rot = quat_to_matrix(h.wrist_quat)
            cols = self.joint_cols[side]
            q, qd = h.joint_pos[:, cols], h.joint_vel[:, cols]
            d = len(cols)
            wq = canonical(h.wrist_quat)
            obs[:, p[f"{side}/present"]] = 1.0
            obs[:, p[f"{side}/base"]] = torch.cat([h.wrist_pos - self.origin, wq, h.wrist_linvel, h.wrist_angvel], -1)
            obs[:, p[f"{side}/joint"]] = joint_features(q, qd, cfg.d_max)
            if cfg.morph:
                obs[:, p[f"{side}/morph"]] = self.morph[side]
            obj_q = canonical(quat_mul(quat_conj(h.wrist_quat), sim.obj_quat))
            local = to_frame(rot, torch.stack([sim.obj_pos - h.wrist_pos, sim.obj_linvel, sim.obj_angvel], 1))
            obs[:, p[f"{side}/object"]] = torch.cat([local[:, 0], obj_q, local[:, 1], local[:, 2]], -1)
            tips = to_frame(rot, h.fingertip_pos - sim.obj_pos[:, None])
            obs[:, p[f"{side}/tips"]] = self._slots(side, tips).flatten(1)
            obs[:, p[f"{side}/tip_force"]] = self._slots(side, torch.log1p(h.fingertip_force.norm(dim=-1)))
            obs[:, p[f"{side}/tip_touch"]] = self._slots(side, (h.fingertip_contacts > 0).float())
            obs[:, p[f"{side}/tip_mask"]] = self._slots(side, torch.ones_like(h.fingertip_contacts))
            future = []
            for f in ahead:
                dq = torch.zeros((n, cfg.d_max))
                dq[:, :d] = et.joint_pos[f][:, cols] - q
                future += [
                    to_frame(rot, et.wrist_pos[f] - h.wrist_pos),
                    quat_to_rotvec(quat_mul(quat_conj(h.wrist_quat), et.wrist_quat[f])),
                    dq,
                    self._slots(side, to_frame(rot, et.fingertips[f] - h.fingertip_pos)).flatten(1),
                    self._slots(side, et.contacts[f].float()),
                ]
            obs[:, p[f"{side}/future"]] = torch.cat(future, -1)
        obs[:, p["phase"]] = (frame.float() / max(last, 1))[:, None]
        obs[:, p["object"]] = torch.cat([sim.obj_pos - self.origin, sim.obj_linvel, sim.obj_angvel], -1)
        obs[:, p["object_future"]] = torch.cat(
            [
                torch.cat(
                    [e.obj_pos[f] - sim.obj_pos, quat_to_rotvec(quat_mul(e.obj_quat[f], quat_conj(sim.obj_quat)))], -1
                )
                for f in ahead
            ],
            -1,
        )
        if not self.has_object:  # a hand-only task: nothing about an object to observe
            obs[:, ~self.hand_columns] = 0.0
        return obs
