"""The paper's iterative retargeting loop: propose a mapping -> validate it -> retarget -> judge the
result -> propose again, until a mapping is accepted or the rounds run out.

Three roles behind small interfaces, each with a rule-based default and an MLLM implementation in
`retarget.llm` (the paper uses Gemini 2.5 Pro):

- `Mapper.propose(hand, context, history) -> Mapping | None` (None: nothing left to propose);
  `RuleMapper` proposes the morphology-derived mapping first, then the other assignments of the
  robot's non-thumb fingers to human fingers (roles found from geometry can be mirrored with respect
  to the human hand), then other virtual fingers for a single opposing finger.
- `Validator.validate(mapping, hand, trial0) -> Validation` (the paper's GO / REGENERATE with
  `failed_check_type`): `RuleValidator` runs the kinematic and DoF checks of `retarget.mapping` and
  the initial feasibility check on a solve of the first grasp frame (no interpenetration beyond
  `feasibility_penetration`, fingertips within `feasibility_reach` of their targets).
- `Judge.judge(trial, hand) -> Verdict` (ACCEPT / REGENERATE with `failed_criteria`): `RuleJudge`
  scores the paper's three criteria on the retargeted sample frames: Visual Quality (penetration of
  object or table), Embodied Appropriateness (fingertips reach their targets; the robot uses as many
  fingers as the human does, up to its own count), Grasp Stability (opposing fingertip contacts:
  two touching fingertips whose object normals point against each other).

When no mapping is accepted the best-scored one is used and the report says so.
"""

from __future__ import annotations

import dataclasses
import itertools
from collections.abc import Sequence
from typing import Any, Literal, Protocol

import mujoco
import numpy as np
import numpy.typing as npt
import torch

from unibyd.hands.spec import HandModel
from unibyd.human.demo import HumanDemo
from unibyd.human.objects import ObjectShape
from unibyd.human.rotations import matrices
from unibyd.human.skeleton import FINGER_KEYPOINTS, FINGERS
from unibyd.retarget.mapping import Link, Mapping, check_dof, check_kinematic, default_mapping

Image = npt.NDArray[np.uint8]


@dataclasses.dataclass
class Trial:
    """One mapping retargeted on sample frames of the demo (S frames)."""

    mapping: Mapping
    frames: np.ndarray  # (S,) indices into the prepared demo
    tip_err: np.ndarray  # (S, F) robot tip to the human tip it follows [m]
    penetration: float  # deepest hand-object penetration [m] (MuJoCo, collision pieces)
    table_penetration: float  # deepest hand-table penetration [m]
    tip_distance: np.ndarray  # (S, F) signed robot fingertip-object distance [m]
    tip_normal: np.ndarray  # (S, F, 3) object outward normal nearest each fingertip (world)
    human_contact: np.ndarray  # (S, F) the human finger(s) each robot finger follows touch the object
    qpos: np.ndarray  # (S, nq) hand-model configurations
    views: dict[str, Image] | None = None  # four views of the first sample frame (for an MLLM judge)

    def score(self) -> float:
        """Lower is better: mean fingertip error plus 4x the worst penetration [m]."""
        return float(self.tip_err.mean() + 4.0 * max(self.penetration, self.table_penetration))


@dataclasses.dataclass(frozen=True)
class Validation:
    verdict: Literal["GO", "REGENERATE"]
    reasoning_chain: str
    failed_check_type: Literal["None", "Kinematic", "Geometric", "Feasibility"] = "None"


@dataclasses.dataclass(frozen=True)
class Verdict:
    verdict: Literal["ACCEPT", "REGENERATE"]
    failed_criteria: tuple[str, ...]
    reasoning_summary: str


@dataclasses.dataclass
class Round:
    mapping: Mapping
    validation: Validation
    verdict: Verdict | None
    score: float | None

    def to_dict(self) -> dict[str, Any]:
        return {
            "mapping": self.mapping.note,
            "validation": dataclasses.asdict(self.validation),
            "verdict": dataclasses.asdict(self.verdict) if self.verdict else None,
            "score_mm": None if self.score is None else round(1e3 * self.score, 2),
        }


@dataclasses.dataclass
class LoopResult:
    mapping: Mapping
    accepted: bool
    rounds: list[Round]


@dataclasses.dataclass(frozen=True)
class LoopContext:
    """What the mapper, validator and judge may look at besides the hand."""

    demo: HumanDemo
    side: str
    task: str  # e.g. the demo's source / name
    human_fingers_in_contact: tuple[str, ...]


class Mapper(Protocol):
    def propose(self, hand: HandModel, context: LoopContext, history: Sequence[Round]) -> Mapping | None: ...


class Validator(Protocol):
    def validate(self, mapping: Mapping, hand: HandModel, context: LoopContext, first: Trial | None) -> Validation: ...


class Judge(Protocol):
    wants_views: bool

    def judge(self, trial: Trial, hand: HandModel, context: LoopContext) -> Verdict: ...


# ----------------------------------------------------------------------------- rule-based roles


def _reassign(base: Mapping, assign: dict[str, tuple[str, ...]], note: str) -> Mapping:
    """`base` with each robot finger's links re-pointed at other human finger(s), joint by joint."""
    links: list[Link] = []
    for lk in base.links:
        if lk.finger is None or lk.finger not in assign:
            links.append(lk)
            continue
        pos = _chain_index(lk.human[0])
        links.append(dataclasses.replace(lk, human=tuple(FINGER_KEYPOINTS[g][pos] for g in assign[lk.finger])))
    return Mapping(base.hand, tuple(links), note)


def _chain_index(human: int) -> int:
    for keys in FINGER_KEYPOINTS.values():
        if human in keys:
            return keys.index(human)
    raise ValueError(f"keypoint {human} is not on a finger")


def rule_candidates(hand: HandModel) -> list[Mapping]:
    """The mappings `RuleMapper` proposes, in order."""
    base = default_mapping(hand)
    others = [f.role for f in hand.morphology.fingers if f.role != "thumb"]
    out = [base]
    if len(others) == 1:
        for group in (("index",), ("middle",), ("index", "middle", "ring")):
            out.append(_reassign(base, {others[0]: group}, f"virtual finger {'+'.join(group)}"))
    elif 1 < len(others) < 4 or any(f.role_source == "geometry" for f in hand.morphology.fingers):
        pool = ("index", "middle", "ring", "little")
        for perm in itertools.permutations(pool, len(others)):
            assign = {r: (g,) for r, g in zip(others, perm, strict=True)}
            if all(a == (r,) for r, a in assign.items()):
                continue
            out.append(_reassign(base, assign, "fingers " + ", ".join(f"{r}->{g}" for r, (g,) in assign.items())))
    return out


class RuleMapper:
    """Proposes `rule_candidates` one after the other."""

    def __init__(self, limit: int = 8):
        self.limit = limit

    def propose(self, hand: HandModel, context: LoopContext, history: Sequence[Round]) -> Mapping | None:
        tried = {r.mapping.to_json() for r in history}
        for cand in rule_candidates(hand)[: self.limit]:
            if cand.to_json() not in tried:
                return cand
        return None


@dataclasses.dataclass
class RuleValidator:
    """Kinematic and DoF checks, then initial feasibility on the first grasp frame."""

    feasibility_penetration: float = 0.01
    """Deepest penetration [m] allowed at the first grasp frame."""
    feasibility_reach: float = 0.03
    """Largest mean fingertip error [m] at the first grasp frame (beyond: unreachable)."""

    def validate(self, mapping: Mapping, hand: HandModel, context: LoopContext, first: Trial | None) -> Validation:
        for check in (check_kinematic(mapping, hand), check_dof(mapping, hand)):
            if not check.ok:
                return Validation("REGENERATE", f"{check.kind} check failed: {check.detail}", check.kind)
        if first is not None:
            pen = max(first.penetration, first.table_penetration)
            reach = float(first.tip_err.mean())
            if pen > self.feasibility_penetration:
                why = f"{1e3 * pen:.1f} mm interpenetration at the first grasp frame"
                return Validation("REGENERATE", f"Feasibility check failed: {why}", "Feasibility")
            if reach > self.feasibility_reach:
                why = f"fingertips {1e3 * reach:.1f} mm from their targets at the first grasp frame (unreachable)"
                return Validation("REGENERATE", f"Feasibility check failed: {why}", "Feasibility")
        return Validation("GO", "kinematic order, DoF / joint types and first-frame feasibility all pass")


@dataclasses.dataclass
class RuleJudge:
    """The paper's three criteria, measured."""

    max_penetration: float = 0.005
    """Visual Quality: deepest object or table penetration [m]."""
    max_tip_error: float = 0.02
    """Embodied Appropriateness: mean fingertip error [m]."""
    finger_use: float = 0.6
    """Embodied Appropriateness: share of the fingers the human uses (up to the robot's count) that
    must touch in the held frames."""
    contact_dist: float = 0.012
    """A robot fingertip within this distance of the surface [m] touches."""
    oppose_cos: float = -0.3
    """Grasp Stability: two touching fingertips oppose when their object normals' cosine is below this."""
    oppose_share: float = 0.5
    """Grasp Stability: share of held frames that must show an opposing pair."""
    wants_views: bool = False

    def judge(self, trial: Trial, hand: HandModel, context: LoopContext) -> Verdict:
        failed, notes = [], []
        pen = max(trial.penetration, trial.table_penetration)
        if pen > self.max_penetration:
            failed.append("Visual Quality")
            notes.append(f"interpenetration {1e3 * pen:.1f} mm")
        err = float(trial.tip_err.mean())
        touching = trial.tip_distance < self.contact_dist
        held = trial.human_contact.sum(axis=1) >= 2
        if err > self.max_tip_error:
            failed.append("Embodied Appropriateness")
            notes.append(f"fingertips {1e3 * err:.1f} mm from the human's")
        elif held.any():
            want = np.minimum(trial.human_contact[held].sum(axis=1), touching.shape[1])
            used = (touching[held] & trial.human_contact[held]).sum(axis=1)
            share = float((used / np.maximum(want, 1)).mean())
            if share < self.finger_use:
                failed.append("Embodied Appropriateness")
                notes.append(f"only {share:.0%} of the fingers the human grasps with touch the object")
        if held.any():
            opposing = []
            for t in np.flatnonzero(held):
                n = trial.tip_normal[t][touching[t]]
                opposing.append(len(n) >= 2 and float((n @ n.T).min()) < self.oppose_cos)
            share = float(np.mean(opposing))
            if share < self.oppose_share:
                failed.append("Grasp Stability")
                notes.append(f"opposing fingertip contacts in only {share:.0%} of the held frames")
        if failed:
            return Verdict("REGENERATE", tuple(dict.fromkeys(failed)), "Failure: " + "; ".join(notes) + ".")
        why = f"fingertips {1e3 * err:.1f} mm from the human's, {1e3 * pen:.1f} mm deepest penetration"
        return Verdict("ACCEPT", ("None",), f"Success: {why}, opposing contacts.")


# ----------------------------------------------------------------------------- the loop


def sample_frames(held: np.ndarray, n: int) -> np.ndarray:
    """`n` frame indices spread over the held frames (the first grasp frame first), or over all."""
    idx = np.flatnonzero(held)
    if len(idx) == 0:
        idx = np.arange(len(held))
    pick = np.unique(np.linspace(0, len(idx) - 1, n).round().astype(int))
    return idx[pick] if len(pick) >= 2 else idx[:2] if len(idx) >= 2 else np.array([0, min(1, len(held) - 1)])


def tip_link_distance(
    hand: HandModel, qpos: np.ndarray, sdf: Any, obj_pos: np.ndarray, obj_quat: np.ndarray, parts: Sequence[Any] = ()
) -> tuple[np.ndarray, np.ndarray]:
    """Signed distance (S, F) [m] from each fingertip's link (its collision surface points) to the
    object, and the object's outward normal (S, F, 3) (world) at the nearest point, for hand-model
    configurations (S, nq), object poses (S, 3) and (S, 4) (w, x, y, z), the object's `TorchSdf`
    and its further parts (`ik_rows.PartTrack`s over the same S frames: an articulated object's lid).
    The link, not the tip site: a gripper's tip site sits at the jaw's end, 10-12 mm from the face
    that holds the object (Panda on GRAB `cubesmall_lift`)."""
    from unibyd.retarget.contact import hand_surface_points

    m = hand.model
    body, local = hand_surface_points(hand)
    tip_bodies = m.site_bodyid[hand.fingertip_sites]
    data = mujoco.MjData(m)
    dist = np.full((len(qpos), len(tip_bodies)), np.inf)
    normal = np.zeros((len(qpos), len(tip_bodies), 3))
    base_rot = matrices(obj_quat)
    surfaces = [(sdf, obj_pos, base_rot)] + [(p.sdf, p.pos.numpy(), p.rot.numpy()) for p in parts]
    for t, q in enumerate(qpos):
        data.qpos[:] = q
        mujoco.mj_kinematics(m, data)
        for f, b in enumerate(tip_bodies):
            pts = local[body == b]
            if len(pts) == 0:
                continue
            world = data.xpos[b] + pts @ data.xmat[b].reshape(3, 3).T
            for grid, pos, rot in surfaces:
                d, g = grid.query(torch.as_tensor((world - pos[t]) @ rot[t]))
                k = int(torch.argmin(d))
                if float(d[k]) < dist[t, f]:
                    dist[t, f] = float(d[k])
                    n = rot[t] @ g[k].numpy()
                    normal[t, f] = n / max(float(np.linalg.norm(n)), 1e-9)
    return dist, normal


def run_trial(
    demo: HumanDemo, side: str, hand: HandModel, shape: ObjectShape | None, mapping: Mapping, frames: np.ndarray,
    config: Any, human_contact: np.ndarray, views: bool = False,
) -> Trial:  # fmt: skip
    """Retarget `frames` of `demo` (no smoothing across them) with `mapping` and measure them."""
    return solve_trial(demo, side, hand, shape, mapping, frames, config, human_contact).trial(views=views)


@dataclasses.dataclass
class SolvedTrial:
    """The IK of a trial's frames and what measuring them needs; `trial(rows)` measures a subset."""

    mapping: Mapping
    frames: np.ndarray  # (S,)
    sub: HumanDemo
    side: str
    scene: Any  # sim.scene.Scene
    qpos: np.ndarray  # (S, nq)
    fingertips: np.ndarray  # (S, F, 3)
    human_tips: np.ndarray  # (S, F, 3)
    tip_distance: np.ndarray  # (S, F)
    tip_normal: np.ndarray  # (S, F, 3)
    contacts: np.ndarray  # (S, F)

    def trial(self, rows: slice = slice(None), views: bool = False) -> Trial:
        """The `Trial` of the solved frames `rows` (each frame is solved on its own: no smoothing)."""
        side, qpos = self.side, self.qpos[rows]
        obj_pos, obj_quat = self.sub.obj_pos[rows], self.sub.obj_quat[rows]
        angle = None if self.sub.obj_angle is None else self.sub.obj_angle[rows]
        sdata = mujoco.MjData(self.scene.model)
        pen, table = self.scene.worst_penetration(sdata, {side: qpos}, obj_pos, obj_quat, angle)[side]
        image_views = None
        if views:
            from unibyd.viz.scene_views import render_scene_views

            self.scene.set_pose(sdata, {side: qpos[0]}, obj_pos[0], obj_quat[0], None if angle is None else angle[0])
            mujoco.mj_forward(self.scene.model, sdata)
            image_views = render_scene_views(self.scene, sdata, centre=obj_pos[0])
        tip_err = np.linalg.norm(self.fingertips[rows] - self.human_tips[rows], axis=-1)
        return Trial(self.mapping, self.frames[rows], tip_err, pen, table, self.tip_distance[rows],
                     self.tip_normal[rows], self.contacts[rows], qpos, image_views)  # fmt: skip


def solve_trial(
    demo: HumanDemo, side: str, hand: HandModel, shape: ObjectShape | None, mapping: Mapping, frames: np.ndarray,
    config: Any, human_contact: np.ndarray,
) -> SolvedTrial:  # fmt: skip
    """The IK of `frames` of `demo` with `mapping`, smoothing off (each frame on its own)."""
    from unibyd.retarget.ik import IKConfig
    from unibyd.retarget.outputs import hand_outputs
    from unibyd.retarget.pipeline import moving_parts, object_sdf, retarget_track
    from unibyd.sim.scene import build_scene
    from unibyd.sim.table import table_of

    sub = demo.frames(frames)
    cfg = dataclasses.replace(config, ik=dataclasses.replace(config.ik or IKConfig(), smooth_weight=0.0))
    track = sub.hand(side)  # type: ignore[arg-type]
    p, rot, q, mapping, _, _, raw = retarget_track(
        sub, track, hand, shape, cfg, mapping, human_contact=human_contact[frames]
    )
    eh = hand_outputs(hand, side, p, rot, q, mapping, raw, human_contact[frames], None, sub)
    if shape is not None:  # distance and outward normal at each fingertip link's surface, from the object's grid
        parts = moving_parts(sub, shape, config.sdf_step)
        sdf = object_sdf(shape, config.sdf_step)
        dist, normal = tip_link_distance(hand, eh.qpos, sdf, sub.obj_pos, sub.obj_quat, parts)
    else:
        dist, normal = eh.tip_distance, np.zeros((*eh.contacts.shape, 3))
    scene = build_scene({side: hand}, shape, table_of(demo, shape), demo.obj_pos[0])
    return SolvedTrial(mapping, np.asarray(frames), sub, side, scene, eh.qpos, eh.fingertips, eh.human_tips, dist,
                       normal, eh.contacts)  # fmt: skip


def run_loop(
    demo: HumanDemo, side: str, hand: HandModel, shape: ObjectShape | None, config: Any, human_contact: np.ndarray,
    held: np.ndarray, mapper: Mapper | None = None, validator: Validator | None = None, judge: Judge | None = None,
    max_rounds: int = 6, sample: int = 12, progress: bool = False,
) -> LoopResult:  # fmt: skip
    """Search a mapping for `hand` on the prepared `demo` (its `side` hand); see the module docstring.
    `progress`: a bar over the rounds, with each round's verdict."""
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=max_rounds, desc=f"mapping {hand.name}", unit="round", leave=False)
    try:
        return _search(demo, side, hand, shape, config, human_contact, held, mapper, validator, judge, max_rounds,
                       sample, bar)  # fmt: skip
    finally:
        if bar is not None:
            bar.close()


def _search(
    demo: HumanDemo, side: str, hand: HandModel, shape: ObjectShape | None, config: Any, human_contact: np.ndarray,
    held: np.ndarray, mapper: Mapper | None, validator: Validator | None, judge: Judge | None, max_rounds: int,
    sample: int, bar: Any,
) -> LoopResult:  # fmt: skip
    mapper = mapper or RuleMapper()
    validator = validator or RuleValidator()
    judge = judge or RuleJudge()
    frames = sample_frames(held, sample)
    fingers = tuple(
        n
        for n, c in zip(
            FINGERS,
            np.asarray(human_contact[held].any(axis=0) if held.any() else np.zeros(5, bool)).tolist(),
            strict=True,
        )
        if c
    )
    context = LoopContext(demo, side, demo.source or "demo", fingers)
    rounds: list[Round] = []
    best: tuple[float, Mapping] | None = None

    def record(r: Round) -> None:
        rounds.append(r)
        if bar is not None:
            bar.update()
            bar.set_postfix_str(f"{r.mapping.note[:30]}: {r.verdict.verdict if r.verdict else r.validation.verdict}")

    for _ in range(max_rounds):
        mapping = mapper.propose(hand, context, rounds)
        if mapping is None:
            break
        pre = validator.validate(mapping, hand, context, None)
        if pre.verdict != "GO":
            record(Round(mapping, pre, None, None))
            continue
        # one solve of the sample frames: the validator sees its first two, the judge all of them. Each
        # frame is solved on its own, so the first two are what solving them alone gives (bit for bit on
        # the synthetic lift; on GRAB cubesmall_lift and mug_drink_1 with 7 hands every round's score and
        # every chosen mapping were the same as with a separate solve, one borderline validation of the
        # built-in three-finger hand flipped to REGENERATE in 2 of its 6 rounds: the hand scale is a
        # median over the frames solved)
        solved = solve_trial(demo, side, hand, shape, mapping, frames, config, human_contact)
        validation = validator.validate(mapping, hand, context, solved.trial(slice(0, 2)))
        if validation.verdict != "GO":
            record(Round(mapping, validation, None, None))
            continue
        trial = solved.trial(views=judge.wants_views)
        verdict = judge.judge(trial, hand, context)
        score = trial.score()
        record(Round(mapping, validation, verdict, score))
        if best is None or score < best[0]:
            best = (score, mapping)
        if verdict.verdict == "ACCEPT":
            return LoopResult(mapping, True, rounds)
    if best is None:
        return LoopResult(default_mapping(hand), False, rounds)
    return LoopResult(best[1], False, rounds)
