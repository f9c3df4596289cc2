"""Robot link <-> human keypoint correspondence, derived from the morphology, and its checks.

Default mapping (`default_mapping`), the same rule for every hand:

- Each robot finger follows the human finger of its role; a hand with a single finger opposing the
  thumb (a 2-finger gripper) follows a *virtual finger* of index and middle, weighted per frame toward
  the one nearer the object (`targets.virtual_finger_weights`; their mean without an object). The
  thumb (the finger that opposes the others, by name or geometry) follows the human thumb.
- Fingertip site `tip_<role>` <-> the human fingertip(s): weight 28 for thumb and index on 5-finger
  hands and 22 for the other three; 28 for the thumb and 25 for the rest on other hands (paper: 20-30,
  thumb and index highest).
- Joint sites `kp_<role>_<k>` <-> the human joint at the nearest fraction of the finger's length
  (robot: along its joint sites to the tip; human: along MCP-PIP-DIP-tip, thumb CMC-MCP-IP-tip):
  weight 1 (paper: 1-5; on GRAB `cubesmall_lift` at 30 Hz, weights 2 / 1 / 0.5 gave Shadow 3.4 /
  2.5 / 1.7 mm and Inspire 9.3 / 8.0 / 7.5 mm mean fingertip error; 1 keeps the posture terms).
  Sites within 2 mm of an earlier one of the same
  finger are skipped (Shadow's knuckle and proximal joints share a point). A finger moved only by
  slides (a gripper jaw) cannot flex, so only its base is mapped.
- `kp_palm` <-> the human wrist, weight 1.

`check_mapping` implements the paper's first two validation checks (kinematic plausibility and
DoF / joint-type compatibility); the third (initial feasibility) needs a solve and lives in
`retarget.loop`.
"""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Sequence
from typing import Literal

import mujoco
import numpy as np

from unibyd.errors import UniBYDError
from unibyd.hands.spec import HandModel
from unibyd.human.skeleton import BONE_LENGTHS, FINGER_KEYPOINTS, FINGERS, KEYPOINT_NAMES, PALM_KEYPOINTS, TIPS

LinkKind = Literal["tip", "link", "palm"]
LINK_WEIGHT = 1.0
"""Weight of every non-fingertip finger link (paper: 1-5; 1 measured best for fingertip accuracy)."""


class MappingError(UniBYDError, ValueError):
    """A link <-> keypoint mapping is malformed or fails a validation check."""


@dataclasses.dataclass(frozen=True)
class Link:
    """One correspondence: robot site <-> the mean of human keypoints `human` (indices into MANO-21)."""

    site: str
    human: tuple[int, ...]
    weight: float
    kind: LinkKind
    finger: str | None = None  # the robot finger's role; None for the palm

    @property
    def human_name(self) -> str:
        return "+".join(KEYPOINT_NAMES[i] for i in self.human)


@dataclasses.dataclass(frozen=True)
class Mapping:
    """The correspondence of one robot hand; `links` in a fixed order (tips first)."""

    hand: str
    links: tuple[Link, ...]
    note: str = "default"

    @property
    def tips(self) -> list[int]:
        """Indices into `links` of the fingertip correspondences."""
        return [i for i, link in enumerate(self.links) if link.kind == "tip"]

    def weights(self) -> np.ndarray:
        return np.array([link.weight for link in self.links])

    def to_json(self) -> str:
        """The paper's format: robot site -> human keypoint name (virtual fingers joined by '+'),
        plus the weights."""
        return json.dumps(
            {
                "mapping": {link.site: link.human_name for link in self.links},
                "weights": {link.site: link.weight for link in self.links},
                "note": self.note,
            },
            indent=1,
        )

    def reweighted(self, factor: dict[str, float], note: str) -> Mapping:
        """A copy with the weights of the named sites multiplied by `factor[site]`."""
        links = tuple(dataclasses.replace(lk, weight=lk.weight * factor.get(lk.site, 1.0)) for lk in self.links)
        return Mapping(self.hand, links, note)


def human_groups(hand: HandModel) -> dict[str, tuple[str, ...]]:
    """Which human finger(s) each robot finger follows (role -> human fingers)."""
    roles = [f.role for f in hand.morphology.fingers]
    others = [r for r in roles if r != "thumb"]
    out: dict[str, tuple[str, ...]] = {}
    for role in roles:
        if role == "thumb":
            out[role] = ("thumb",)
        elif len(others) == 1:
            out[role] = ("index", "middle")
        else:
            out[role] = (role,)
    return out


def _human_fractions(finger: str) -> np.ndarray:
    """Fractions (4,) of the human finger's length at its base joint, two middle joints and tip."""
    k = FINGERS.index(finger)
    bones = BONE_LENGTHS[4 * k + 1 : 4 * k + 4]  # base->j1, j1->j2, j2->tip
    return np.concatenate([[0.0], np.cumsum(bones) / bones.sum()])


def _site_positions(hand: HandModel) -> dict[str, np.ndarray]:
    model = hand.model
    data = mujoco.MjData(model)
    data.qpos[:] = hand.home_qpos()
    mujoco.mj_kinematics(model, data)
    return {model.site(s).name: data.site_xpos[s].copy() for s in range(model.nsite)}


def _slide_only(hand: HandModel, joints: Sequence[str]) -> bool:
    m = hand.model
    return all(int(m.jnt_type[m.joint(j).id]) == int(mujoco.mjtJoint.mjJNT_SLIDE) for j in joints)


def default_mapping(hand: HandModel) -> Mapping:
    """The morphology-derived mapping (module docstring)."""
    morph = hand.morphology
    groups = human_groups(hand)
    five = morph.n_fingers == 5
    sites = _site_positions(hand)
    tips: list[Link] = []
    links: list[Link] = []
    for f in morph.fingers:
        group = groups[f.role]
        strong = ("thumb", "index") if five else ("thumb",)
        w_tip = 28.0 if f.role in strong else 22.0 if five else 25.0
        tips.append(Link(f"tip_{f.role}", tuple(FINGER_KEYPOINTS[g][3] for g in group), w_tip, "tip", f.role))
        chain = [sites[f"kp_{f.role}_{k}"] for k in range(len(f.bodies))] + [sites[f"tip_{f.role}"]]
        seg = np.linalg.norm(np.diff(chain, axis=0), axis=1)
        if seg.sum() < 1e-6:
            continue
        robot_frac = np.concatenate([[0.0], np.cumsum(seg)]) / seg.sum()
        human_frac = np.mean([_human_fractions(g) for g in group], axis=0)
        slide = _slide_only(hand, f.joints)
        kept: list[np.ndarray] = []
        for k in range(len(f.bodies)):
            if any(np.linalg.norm(chain[k] - c) < 0.002 for c in kept):
                continue
            kept.append(chain[k])
            j = int(np.argmin(np.abs(human_frac[:3] - robot_frac[k])))
            if abs(human_frac[j] - robot_frac[k]) > 0.2 or (slide and j > 0):
                continue
            human = tuple(FINGER_KEYPOINTS[g][j] for g in group)
            links.append(Link(f"kp_{f.role}_{k}", human, LINK_WEIGHT, "link", f.role))
    palm = [Link("kp_palm", (0,), 1.0, "palm")]
    return Mapping(hand.name, tuple(tips + links + palm))


def mapping_from_json(hand: HandModel, text: str, note: str = "user") -> Mapping:
    """A mapping in the paper's format `{robot body or site: human keypoint}` (a virtual finger as
    'index_tip+middle_tip'); optional `weights` `{robot: w}`. Bodies become their tip / joint / palm
    site. Raises `MappingError` naming what is unknown."""
    try:
        raw = json.loads(text)
    except json.JSONDecodeError as e:
        raise MappingError(f"mapping is not JSON: {e}") from None
    table = raw.get("mapping", raw) if isinstance(raw, dict) else None
    if not isinstance(table, dict) or not table:
        raise MappingError("mapping must be a JSON object {robot_link: human_keypoint}")
    weights = raw.get("weights", {}) if isinstance(raw.get("weights", {}), dict) else {}
    site_of = _body_sites(hand)
    site_names = {hand.model.site(i).name for i in range(hand.model.nsite)}
    names = {n: i for i, n in enumerate(KEYPOINT_NAMES)}
    links: list[Link] = []
    for robot, human in table.items():
        site = robot if robot in site_names else site_of.get(robot)
        if site is None:
            raise MappingError(f"unknown robot link {robot!r}; known: {sorted(site_of)} or sites {sorted(site_names)}")
        parts = str(human).split("+")
        bad = [p for p in parts if p not in names]
        if bad:
            raise MappingError(f"unknown human keypoint(s) {bad}; known: {list(KEYPOINT_NAMES)}")
        idx = tuple(names[p] for p in parts)
        kind: LinkKind = "tip" if site.startswith("tip_") else "palm" if site == "kp_palm" else "link"
        finger = None if kind == "palm" else site.split("_")[1]
        default_w = 25.0 if kind == "tip" else 1.0 if kind == "palm" else 2.0
        links.append(Link(site, idx, float(weights.get(robot, default_w)), kind, finger))
    links.sort(key=lambda lk: lk.kind != "tip")
    return Mapping(hand.name, tuple(links), note)


def _body_sites(hand: HandModel) -> dict[str, str]:
    """Robot body name -> the site that represents it (tip, joint keypoint, palm)."""
    out = {hand.morphology.palm: "kp_palm", hand.morphology.root: "kp_palm"}
    for f in hand.morphology.fingers:
        for k, body in enumerate(f.bodies):
            out[body] = f"kp_{f.role}_{k}"
        out[f.tip.body] = f"tip_{f.role}"
    return out


# ----------------------------------------------------------------------------- validation checks


@dataclasses.dataclass(frozen=True)
class Check:
    """Outcome of one validation check: `kind` is the paper's failed_check_type when it fails."""

    kind: Literal["Kinematic", "Geometric", "Feasibility"]
    ok: bool
    detail: str


def _chain_position(human: int) -> int:
    """0 (base) .. 3 (tip) along a finger, -1 for palm keypoints."""
    for keys in FINGER_KEYPOINTS.values():
        if human in keys:
            return keys.index(human)
    return -1


def human_finger(human: int) -> str | None:
    """The human finger (`FINGERS` name) a keypoint index belongs to; None for the wrist."""
    for name, keys in FINGER_KEYPOINTS.items():
        if human in keys:
            return name
    return None


def check_kinematic(mapping: Mapping, hand: HandModel) -> Check:
    """Kinematic plausibility: tips to tips, the palm to palm keypoints, each finger to one human
    finger group, and the order along every chain preserved (no distal link on a proximal joint)."""
    problems: list[str] = []
    sites = {hand.model.site(s).name for s in range(hand.model.nsite)}
    per_finger: dict[str, list[tuple[int, Link]]] = {}
    for link in mapping.links:
        if link.site not in sites:
            problems.append(f"{link.site} is not a site of {hand.name}")
            continue
        pos = {_chain_position(h) for h in link.human}
        if link.kind == "tip" and not all(h in TIPS for h in link.human):
            problems.append(f"fingertip {link.site} maps to {link.human_name}, not a human fingertip")
        if link.kind == "palm" and not all(h in PALM_KEYPOINTS for h in link.human):
            problems.append(f"palm {link.site} maps to {link.human_name}, not the wrist or a knuckle")
        if link.kind != "palm" and -1 in pos:
            problems.append(f"finger link {link.site} maps to the wrist")
        if len(pos) > 1:
            problems.append(f"{link.site} averages keypoints at different chain positions ({link.human_name})")
        if link.finger is not None:
            order = (
                len(hand.morphology.finger(link.finger).bodies)
                if link.kind == "tip"
                else int(link.site.rsplit("_", 1)[1])
            )
            per_finger.setdefault(link.finger, []).append((order, link))
    for finger, items in per_finger.items():
        items.sort(key=lambda x: x[0])
        fingers = {human_finger(h) for _, lk in items for h in lk.human}
        groups = {tuple(sorted(human_finger(h) or "" for h in lk.human)) for _, lk in items}
        if len(groups) > 1:
            problems.append(f"robot {finger} finger maps to several human fingers {sorted(f or '' for f in fingers)}")
        chain = [max(_chain_position(h) for h in lk.human) for _, lk in items]
        for (_, l1), (_, l2), c1, c2 in zip(items, items[1:], chain, chain[1:], strict=False):
            if c2 < c1:
                problems.append(
                    f"order broken on the {finger} finger: distal {l2.site} -> {l2.human_name} is proximal of "
                    f"{l1.site} -> {l1.human_name}"
                )
    if not mapping.tips:
        problems.append("no fingertip is mapped")
    return Check("Kinematic", not problems, "; ".join(problems) or "chain order preserved on every finger")


def check_dof(mapping: Mapping, hand: HandModel) -> Check:
    """DoF / joint-type compatibility: every mapped finger has a free joint to follow with, and a
    finger moved only by slides (it cannot flex) maps no human joint between its base and tip."""
    problems: list[str] = []
    followers = {mj.follower for mj in hand.morphology.mimic}
    mapped = {lk.finger for lk in mapping.links if lk.finger is not None}
    for role in sorted(mapped):
        try:
            finger = hand.morphology.finger(role)
        except KeyError:
            problems.append(f"{role} finger does not exist on {hand.name}")
            continue
        free = [j for j in finger.joints if j not in followers]
        coupled = [
            mj for mj in hand.morphology.mimic if mj.follower in finger.joints and mj.leader not in finger.joints
        ]
        if not free and not coupled:
            problems.append(f"{role} finger has no joint to move it")
        if _slide_only(hand, finger.joints):
            mids = [
                lk for lk in mapping.links if lk.finger == role and any(_chain_position(h) in (1, 2) for h in lk.human)
            ]
            if mids:
                problems.append(
                    f"{role} finger only slides (prismatic) but {mids[0].site} maps the flexing joint "
                    f"{mids[0].human_name}"
                )
    detail = (
        "; ".join(problems)
        or f"{hand.morphology.dof} actuated joints, {len(mapped)} mapped fingers, joint types compatible"
    )
    return Check("Geometric", not problems, detail)
