"""Morphology of a robot hand, derived from its kinematic tree and collision geometry.

Definitions (the same for every hand, no per-hand tables):

- *Rigid body*: a group of links welded together (MuJoCo's `body_weldid`): fixed URDF joints merge
  a link into its parent. The *root group* is the hand base; it carries the floating wrist.
- *Trunk* (wrist joints of the source model): from the root, as long as the tree has a single moving
  child below which the fingers still branch, that child belongs to the trunk. Its joints (Shadow's
  WRJ1/WRJ2) are redundant with the 6-DoF floating wrist and are locked at zero by the loader, so
  their links join the root group.
- *Palm*: the group where the fingers branch (the root itself for most hands).
- *Palm segment*: a moving group hanging from the palm (through single-child groups) below which two
  or more chains of at least two moving groups each branch off, not tied by an equality constraint:
  a jointed palm part that carries fingers (e.g. a metacarpal arch carrying the ring and little
  fingers, on a joint coupled to the thumb). Its joints are *palm joints*; each chain below it is a
  finger of its own.
- *Finger*: a chain palm (or palm segment) -> leaf of moving groups; chains that share a group or
  are closed by an equality constraint (four-bar linkages) are one finger.
- *Fingertip*: the far end of the leaf group's collision geometry along the finger's distal
  direction (finger base -> leaf geometry centroid); the mean of the surface points within a thin band
  of that extreme.
- *Roles*: from names where they exist (thumb/index/middle/ring/little and Shadow's TH/FF/MF/RF/LF);
  otherwise from geometry: the thumb is the finger whose closing direction (home fingertip -> centre
  of the hand's fingertip workspace) opposes the others most; the rest are ordered along the line of
  their fingertips starting at the thumb's end: index, middle, ring, little.
- *D_h*: actuated finger and palm joints: joints driven by an actuator of the source model if it has
  any, otherwise every hinge/slide joint that is neither in the trunk nor a mimic follower.
- *N_body*: rigid bodies (weld groups) of the hand other than the root group. Shadow: 22, Allegro:
  16, Inspire: 12, Barrett: 8, Panda gripper: 2.
- Descriptor `v_morph = [N_finger, D_h, N_body]` (paper, Sec. "Unified Morphological Representation").
"""

from __future__ import annotations

import dataclasses
import re
from collections.abc import Sequence

import mujoco
import numpy as np

from unibyd.errors import HandError
from unibyd.hands.geometry import FloatArray, body_collision_points, to_body_frame

ROLES: tuple[str, ...] = ("thumb", "index", "middle", "ring", "little")

_MOVING = (int(mujoco.mjtJoint.mjJNT_HINGE), int(mujoco.mjtJoint.mjJNT_SLIDE))
_ROLE_PATTERNS: dict[str, re.Pattern[str]] = {
    "thumb": re.compile(r"thumb|\bth(?:j?\d*|base|proximal|hub|middle|distal|tip)\b"),
    "index": re.compile(r"index|\bff(?:j?\d*|knuckle|proximal|middle|distal|tip)\b|\bfore"),
    "middle": re.compile(r"\bmiddle|\bmf(?:j?\d*|knuckle|proximal|middle|distal|tip)\b"),
    "ring": re.compile(r"\bring|\brf(?:j?\d*|knuckle|proximal|middle|distal|tip)\b"),
    "little": re.compile(r"little|pinky|pinkie|\blf(?:j?\d*|metacarpal|knuckle|proximal|middle|distal|tip)\b"),
}


@dataclasses.dataclass(frozen=True)
class Fingertip:
    """A fingertip point: `local_pos` (3,) [m] in the frame of link `body`."""

    role: str
    body: str
    local_pos: tuple[float, float, float]


@dataclasses.dataclass(frozen=True)
class Finger:
    """One finger: its moving links from palm to tip, its joints (base -> tip) and its fingertip."""

    role: str
    bodies: tuple[str, ...]
    joints: tuple[str, ...]
    tip: Fingertip
    role_source: str  # "name" or "geometry"


@dataclasses.dataclass(frozen=True)
class MimicJoint:
    """`q_follower = c0 + c1 q_leader + c2 q_leader^2 + ...` (a MuJoCo joint equality)."""

    follower: str
    leader: str
    polycoef: tuple[float, ...]


@dataclasses.dataclass(frozen=True)
class Morphology:
    """What a hand is made of; see the module docstring for every definition."""

    root: str
    palm: str
    fingers: tuple[Finger, ...]
    actuated_joints: tuple[str, ...]
    mimic: tuple[MimicJoint, ...]
    n_bodies: int
    palm_joints: tuple[str, ...] = ()
    """Joints of the palm segments (jointed palm parts that carry fingers; see the module docstring)."""

    @property
    def n_fingers(self) -> int:
        """N_finger."""
        return len(self.fingers)

    @property
    def dof(self) -> int:
        """D_h: actuated finger joints (wrist and mimic followers excluded)."""
        return len(self.actuated_joints)

    @property
    def descriptor(self) -> FloatArray:
        """`v_morph = [N_finger, D_h, N_body]`, (3,)."""
        return np.array([self.n_fingers, self.dof, self.n_bodies], dtype=np.float64)

    def finger(self, role: str) -> Finger:
        """The finger with `role`; raises KeyError listing the roles this hand has."""
        for f in self.fingers:
            if f.role == role:
                return f
        raise KeyError(f"no finger with role {role!r}; this hand has {[f.role for f in self.fingers]}")


# ----------------------------------------------------------------------------- tree structure


@dataclasses.dataclass
class _Tree:
    """Weld groups of a compiled hand model (group id = id of its top body)."""

    model: mujoco.MjModel
    root: int  # root body (child of the world)
    group_of: list[int]  # body -> group id
    children: dict[int, list[int]]  # group -> child groups
    members: dict[int, list[int]]  # group -> bodies

    def leaves_below(self, g: int) -> int:
        kids = self.children[g]
        return 1 if not kids else sum(self.leaves_below(k) for k in kids)

    def paths(self, g: int) -> list[list[int]]:
        kids = self.children[g]
        if not kids:
            return [[g]]
        return [[g, *p] for k in kids for p in self.paths(k)]

    def joints(self, g: int) -> list[int]:
        m = self.model
        return [j for b in self.members[g] for j in range(m.body_jntadr[b], m.body_jntadr[b] + m.body_jntnum[b])]


def _tree(model: mujoco.MjModel) -> _Tree:
    roots = [b for b in range(1, model.nbody) if model.body_parentid[b] == 0]
    if not roots:
        raise HandError("the model has no bodies; a hand needs a base link and fingers")
    if len(roots) > 1:
        names = [model.body(b).name for b in roots]
        raise HandError(f"the model has {len(roots)} root bodies {names}; a hand must be a single kinematic tree")
    root = roots[0]
    group_of = [0] * model.nbody
    for b in range(1, model.nbody):
        w = int(model.body_weldid[b])
        group_of[b] = root if w == 0 else w
    children: dict[int, list[int]] = {g: [] for g in set(group_of[1:])}
    members: dict[int, list[int]] = {g: [] for g in children}
    for b in range(1, model.nbody):
        members[group_of[b]].append(b)
        if group_of[b] == b and b != root:
            children[group_of[int(model.body_parentid[b])]].append(b)
    return _Tree(model, root, group_of, children, members)


def trunk_joints(model: mujoco.MjModel) -> list[str]:
    """Names of the wrist joints of the source model (joints above the branching palm)."""
    tree = _tree(model)
    g, out = tree.root, []
    while len(tree.children[g]) == 1 and tree.leaves_below(tree.children[g][0]) >= 2:
        g = tree.children[g][0]
        out.extend(model.joint(j).name for j in tree.joints(g))
    return out


def _finger_chains(model: mujoco.MjModel, tree: _Tree, palm: int) -> tuple[list[list[int]], list[int]]:
    """The chains (palm -> leaf groups) that fingers are made of, and the palm segments' groups:
    below a palm segment each branch is a chain of its own (see the module docstring)."""
    tied = set()
    for e in range(model.neq):
        if (
            model.eq_type[e] in (int(mujoco.mjtEq.mjEQ_CONNECT), int(mujoco.mjtEq.mjEQ_WELD))
            and model.eq_objtype[e] == mujoco.mjtObj.mjOBJ_BODY
        ):
            tied |= {tree.group_of[int(model.eq_obj1id[e])], tree.group_of[max(int(model.eq_obj2id[e]), 0)]}

    def segment(g: int) -> list[int] | None:
        """The groups of a palm segment starting at `g` (down to where it branches), or None."""
        groups = [g]
        while len(tree.children[groups[-1]]) == 1:
            groups.append(tree.children[groups[-1]][0])
        below = tree.children[groups[-1]]
        fingers = [k for k in below if max(len(p) for p in tree.paths(k)) >= 2]
        closed = any(x in tied for k in below for p in tree.paths(k) for x in p)
        return groups if len(fingers) >= 2 and not closed else None

    chains: list[list[int]] = []
    segments: list[int] = []

    def add(g: int) -> None:
        seg = segment(g)
        if seg is None:
            chains.extend(tree.paths(g))
            return
        segments.extend(seg)
        for k in tree.children[seg[-1]]:
            add(k)

    for k in tree.children[palm]:
        add(k)
    return chains, segments


def _palm(tree: _Tree) -> int:
    g = tree.root
    while len(tree.children[g]) == 1 and tree.leaves_below(tree.children[g][0]) >= 2:
        g = tree.children[g][0]
    return g


# ----------------------------------------------------------------------------- home pose


def mimic_joints(model: mujoco.MjModel) -> list[MimicJoint]:
    """Active joint-coupling equalities (`q_follower = poly(q_leader)`)."""
    out = []
    for e in range(model.neq):
        if model.eq_type[e] == mujoco.mjtEq.mjEQ_JOINT and model.eq_obj2id[e] >= 0 and model.eq_active0[e]:
            out.append(
                MimicJoint(
                    follower=model.joint(int(model.eq_obj1id[e])).name,
                    leader=model.joint(int(model.eq_obj2id[e])).name,
                    polycoef=tuple(float(c) for c in model.eq_data[e][:5]),
                )
            )
    return out


def apply_mimic(model: mujoco.MjModel, qpos: FloatArray) -> FloatArray:
    """`qpos` with every mimic follower set from its leader (leaders first, in constraint order)."""
    q = qpos.copy()
    for mj in mimic_joints(model):
        lead = q[model.jnt_qposadr[model.joint(mj.leader).id]]
        value = sum(c * lead**k for k, c in enumerate(mj.polycoef))
        q[model.jnt_qposadr[model.joint(mj.follower).id]] = value
    return q


def home_qpos(model: mujoco.MjModel) -> FloatArray:
    """The construction pose: every limited hinge/slide joint at 0 clamped into its range, (nq,)."""
    q = model.qpos0.copy()
    for j in range(model.njnt):
        if model.jnt_type[j] in _MOVING:
            lo, hi = model.jnt_range[j]
            adr = model.jnt_qposadr[j]
            q[adr] = float(np.clip(0.0, lo, hi)) if model.jnt_limited[j] else 0.0
    return apply_mimic(model, q)


def random_qpos(model: mujoco.MjModel, rng: np.random.Generator) -> FloatArray:
    """A uniform sample of every limited hinge/slide joint in its range, mimic applied, (nq,)."""
    q = home_qpos(model)
    for j in range(model.njnt):
        if model.jnt_limited[j] and model.jnt_type[j] in _MOVING:
            lo, hi = model.jnt_range[j]
            q[model.jnt_qposadr[j]] = rng.uniform(lo, hi)
    return apply_mimic(model, q)


# ----------------------------------------------------------------------------- roles


def _name_role(names: Sequence[str]) -> str | None:
    """The role that the names of a finger's links and joints point to, if they agree."""
    votes: dict[str, int] = {}
    for raw in names:
        text = re.sub(r"[^a-z0-9]+", " ", raw.lower())
        hits = [(m.start(), role) for role, pat in _ROLE_PATTERNS.items() if (m := pat.search(text))]
        if hits:
            role = min(hits)[1]
            votes[role] = votes.get(role, 0) + 1
    if not votes:
        return None
    best = max(votes.values())
    winners = [r for r, v in votes.items() if v == best]
    return winners[0] if len(winners) == 1 else None


def _geometric_roles(tips: FloatArray, bases: FloatArray, centre: FloatArray, thumb: int | None) -> list[str]:
    """Roles from geometry: `tips`, `bases` (F, 3) in the palm frame, `centre` (3,) workspace centre."""
    n = len(tips)
    if n == 1:
        return ["index"]
    if thumb is None:
        closing = centre - tips
        closing /= np.maximum(np.linalg.norm(closing, axis=1, keepdims=True), 1e-9)
        cos = closing @ closing.T
        opposition = [(np.mean(np.delete(cos[i], i)), i) for i in range(n)]
        thumb = min(opposition)[1]
    rest = [i for i in range(n) if i != thumb]
    if len(rest) >= 2:
        # the line the other fingertips spread along; the thumb's base marks the index end of it
        pts = tips[rest] - tips[rest].mean(axis=0)
        axis = np.linalg.svd(pts, full_matrices=False)[2][0]
        side = float((bases[thumb] - bases[rest].mean(axis=0)) @ axis)
        if side < 0:
            axis = -axis
        rest.sort(key=lambda i: -float(tips[i] @ axis))
    names = [*ROLES[1:], *(f"finger{k}" for k in range(6, 6 + n))]
    roles = [""] * n
    roles[thumb] = "thumb"
    for k, i in enumerate(rest):
        roles[i] = names[k]
    return roles


# ----------------------------------------------------------------------------- analysis


def _union_chains(model: mujoco.MjModel, tree: _Tree, chains: list[list[int]]) -> list[list[int]]:
    """Indices of chains merged into fingers: chains sharing a group or closed by a constraint."""
    parent = list(range(len(chains)))

    def find(i: int) -> int:
        while parent[i] != i:
            i = parent[i]
        return i

    owner: dict[int, set[int]] = {}
    for i, c in enumerate(chains):
        for g in c:
            owner.setdefault(g, set()).add(i)
    links = [sorted(s) for s in owner.values() if len(s) > 1]
    for e in range(model.neq):
        if (
            model.eq_type[e] in (int(mujoco.mjtEq.mjEQ_CONNECT), int(mujoco.mjtEq.mjEQ_WELD))
            and model.eq_objtype[e] == mujoco.mjtObj.mjOBJ_BODY
        ):
            a, b = (tree.group_of[int(model.eq_obj1id[e])], tree.group_of[max(int(model.eq_obj2id[e]), 0)])
            links.append(sorted(owner.get(a, set()) | owner.get(b, set())))
    for group in links:
        for i in group[1:]:
            parent[find(i)] = find(group[0])
    fingers: dict[int, list[int]] = {}
    for i in range(len(chains)):
        fingers.setdefault(find(i), []).append(i)
    return list(fingers.values())


def _tip_point(points: FloatArray, base: FloatArray) -> FloatArray:
    """Far end of `points` (P, 3) along base -> centroid, world frame (3,) [m]."""
    centroid = points.mean(axis=0)
    d = centroid - base
    if np.linalg.norm(d) < 1e-6:
        return centroid
    d /= np.linalg.norm(d)
    proj = points @ d
    band = float(np.clip(0.1 * (proj.max() - proj.min()), 5e-4, 3e-3))
    return points[proj >= proj.max() - band].mean(axis=0)


def analyse(model: mujoco.MjModel, name: str = "hand") -> Morphology:
    """Derive the morphology of a compiled hand model whose trunk joints are already locked."""
    if model.njnt == 0:
        raise HandError(f"hand {name!r} has no joints; a hand needs at least one moving finger")
    for j in range(model.njnt):
        if model.jnt_type[j] not in _MOVING:
            raise HandError(
                f"hand {name!r}: joint {model.joint(j).name!r} is a ball or free joint; "
                "only hinge (revolute) and slide (prismatic) finger joints are supported"
            )
    tree = _tree(model)
    palm = _palm(tree)
    chains, segments = _finger_chains(model, tree, palm)
    if not chains:
        raise HandError(f"hand {name!r}: no moving link hangs from the palm; no finger can be found")
    data = mujoco.MjData(model)
    data.qpos[:] = home_qpos(model)
    mujoco.mj_kinematics(model, data)
    palm_pos, palm_rot = data.xpos[palm].copy(), data.xmat[palm].reshape(3, 3).copy()

    def base_point(chain: list[int]) -> FloatArray:
        js = tree.joints(chain[0])
        return data.xanchor[js[0]].copy() if js else data.xpos[chain[0]].copy()

    raw: list[tuple[list[int], list[int], FloatArray]] = []  # (chain, joints, tip world)
    for members in _union_chains(model, tree, chains):
        best: tuple[float, list[int], FloatArray] | None = None
        for i in members:
            chain = chains[i]
            leaf = chain[-1]
            pts = body_collision_points(model, data, tree.members[leaf])
            if len(pts) == 0:
                continue
            base = palm_pos if len(chain) == 1 else base_point(chain)
            tip = _tip_point(pts, base)
            reach = float(np.linalg.norm(tip - palm_pos))
            if best is None or reach > best[0]:
                best = (reach, chain, tip)
        if best is None:
            leaves = [model.body(chains[i][-1]).name for i in members]
            raise HandError(
                f"hand {name!r}: the finger ending in link(s) {leaves} has no collision geometry on its last "
                "link, so no fingertip can be placed; give that link a collision shape"
            )
        joints = sorted({j for i in members for g in chains[i] for j in tree.joints(g)})
        raw.append((best[1], joints, best[2]))

    # roles
    name_roles = [_name_role([model.body(g).name for g in c] + [model.joint(j).name for j in js]) for c, js, _ in raw]
    to_palm = lambda p: (p - palm_pos) @ palm_rot
    if None not in name_roles and len(set(name_roles)) == len(name_roles):
        roles, source = [str(r) for r in name_roles], "name"
    else:
        rng = np.random.default_rng(0)
        samples = []
        probe = mujoco.MjData(model)
        tip_bodies = [c[-1] for c, _, _ in raw]
        local_tips = [to_body_frame(data, b, t[None])[0] for b, (_, _, t) in zip(tip_bodies, raw, strict=True)]
        for _ in range(64):
            probe.qpos[:] = random_qpos(model, rng)
            mujoco.mj_kinematics(model, probe)
            for b, lt in zip(tip_bodies, local_tips, strict=True):
                samples.append(probe.xmat[b].reshape(3, 3) @ lt + probe.xpos[b])
        centre = to_palm(np.mean(samples, axis=0))
        tips = np.array([to_palm(t) for _, _, t in raw])
        bases = np.array([to_palm(base_point(c)) for c, _, _ in raw])
        thumbs = [i for i, r in enumerate(name_roles) if r == "thumb"]
        roles = _geometric_roles(tips, bases, centre, thumbs[0] if len(thumbs) == 1 else None)
        source = "geometry"

    fingers = []
    for (chain, joints, tip), role in zip(raw, roles, strict=True):
        leaf = chain[-1]
        local = to_body_frame(data, leaf, tip[None])[0]
        fingers.append(
            Finger(
                role=role,
                bodies=tuple(model.body(g).name for g in chain),
                joints=tuple(model.joint(j).name for j in joints),
                tip=Fingertip(role, model.body(leaf).name, (float(local[0]), float(local[1]), float(local[2]))),
                role_source=source,
            )
        )
    order = {r: i for i, r in enumerate(ROLES)}
    fingers.sort(key=lambda f: (order.get(f.role, len(ROLES)), f.role))

    mimic = mimic_joints(model)
    followers = {m.follower for m in mimic}
    palm_joints = [model.joint(j).name for g in segments for j in tree.joints(g)]
    finger_joints = {j for f in fingers for j in f.joints} | set(palm_joints)
    driven = [
        model.joint(int(model.actuator_trnid[a, 0])).name
        for a in range(model.nu)
        if model.actuator_trntype[a] == mujoco.mjtTrn.mjTRN_JOINT
    ]
    if model.nu:
        actuated = [j for f in fingers for j in f.joints if j in driven] + [j for j in palm_joints if j in driven]
        actuated += [
            model.actuator(a).name for a in range(model.nu) if model.actuator_trntype[a] != mujoco.mjtTrn.mjTRN_JOINT
        ]
    else:
        actuated = [j for f in fingers for j in f.joints if j not in followers]
        actuated += [j for j in palm_joints if j not in followers]
    extra = sorted(set(model.joint(j).name for j in range(model.njnt)) - finger_joints)
    if extra:
        raise HandError(f"hand {name!r}: joints {extra} belong to no finger below the palm {model.body(palm).name!r}")
    n_bodies = sum(1 for g in tree.children if g != tree.root)
    attach = [int(model.body_parentid[c[0]]) for c, _, _ in raw]
    palm_body = max(set(attach), key=attach.count)  # the link the fingers hang from
    return Morphology(
        root=model.body(tree.root).name,
        palm=model.body(palm_body).name,
        fingers=tuple(fingers),
        actuated_joints=tuple(actuated),
        mimic=tuple(mimic),
        n_bodies=n_bodies,
        palm_joints=tuple(palm_joints),
    )
