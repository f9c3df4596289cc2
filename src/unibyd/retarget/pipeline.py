"""Retarget a `HumanDemo` to one or two robot hands -> `ExpertTrajectory` (+ what was measured).

Steps per hand: the mapping (default or given) passes the kinematic and DoF checks; human keypoints
become targets (fingertips unscaled, where the object is touched; every other keypoint scaled by
the hand's size factor about the fingertips' centroid, or about the wrist); keypoint IK with
penetration terms for the object and the table; then the outputs at the control rate and errors:
fingertip error (robot tip to the human tip it follows, unscaled, world frame), keypoint error (every
mapped link to its target) and penetration measured by MuJoCo's collision detection in the scene.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import os
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any, Literal

import numpy as np
import torch

from unibyd.errors import DemoError
from unibyd.hands.spec import HandModel
from unibyd.human.articulation import part_signed_distance
from unibyd.human.demo import HandTrack, HumanDemo, Side
from unibyd.human.kinematics import angular_velocity, linear_velocity
from unibyd.human.objects import ObjectShape
from unibyd.human.prepare import prepare_demo
from unibyd.human.rotations import matrices, to_local
from unibyd.human.segment import analyse_contacts
from unibyd.human.skeleton import FINGERS, TIPS
from unibyd.retarget.collide import MjContacts
from unibyd.retarget.contact import SdfGrid, TorchSdf, hand_surface_points
from unibyd.retarget.expert import ExpertTrajectory
from unibyd.retarget.ik import Contact, IKConfig, solve
from unibyd.retarget.ik_rows import PartTrack
from unibyd.retarget.kinematics import HandKinematics
from unibyd.retarget.loop import Judge, Mapper, Validator, run_loop
from unibyd.retarget.mapping import (
    Mapping,
    MappingError,
    check_dof,
    check_kinematic,
    default_mapping,
    human_finger,
)
from unibyd.retarget.outputs import fingertip_error_mm, hand_outputs, measure_penetration
from unibyd.retarget.refine import RefineConfig, refine_expert
from unibyd.retarget.targets import grasp_distance, hand_scale, human_targets, surface_targets
from unibyd.sim.scene import build_scene
from unibyd.sim.table import table_of

CACHE_VERSION = 5
"""Bumped where the same settings now give another expert (5: the grasp refinement replays at the
task's timestep; the per-segment start choice)."""


@dataclasses.dataclass
class LoopRoles:
    """Mapper, validator and judge of the mapping loop (None: the rule-based one)."""

    mapper: Mapper | None = None
    validator: Validator | None = None
    judge: Judge | None = None


@dataclasses.dataclass(frozen=True)
class RetargetConfig:
    """Settings of a retargeting run (they all enter the cache key)."""

    fps: float = 60.0
    """Control rate [Hz] of the expert trajectory (the demo is resampled to it)."""
    crop: bool = True
    """Cut the demo to its manipulation window first (GRAB hands start far from the object)."""
    scale: float | None = None
    """Human -> robot size factor; None estimates it from the hand's finger length (`hand_scale`)."""
    scale_about: Literal["tips", "wrist"] = "tips"
    """Centre of the scaling of the non-fingertip keypoints: the fingertips' centroid keeps the
    fingertips where the object is touched; `wrist` scales the whole hand about the wrist (fingertip
    targets then move too)."""
    contact: bool = True
    """Penalise penetration of the object and the table."""
    virtual_finger: Literal["contact", "mean"] = "contact"
    """How a robot finger that follows several human fingers (a gripper's jaw: index + middle) combines
    them per frame: `mean` = their plain mean; `contact` = weighted toward the fingers nearest the
    object (`virtual_finger_weights`), so a pinch with the index alone puts the jaw on the index. On GRAB
    `cubesmall_lift` the human pinches with thumb + index for its first lift (middle tip 58 mm off the
    cube) and regrasps with thumb + middle (index 64 mm off): the mean leaves the Panda's jaw 44 mm from
    the cube while the human lifts it."""
    vf_temperature: float = 0.01
    """Distance scale of the `contact` weights [m] (see `virtual_finger_weights`)."""
    vf_opposition: float = 0.0
    """With `contact`, e.g. 0.02: while the human thumb touches the object (within `vf_thumb_near`), a finger
    counts `vf_opposition (1 - o) / 2` [m] farther from the object, `o = -n_finger . n_thumb` its surface
    normal against the thumb's (`thumb_opposition`): 1 cm for a finger on a face beside the thumb's, 2 cm
    on the thumb's own side, nothing opposite it; so a jaw follows the fingers that oppose the thumb.
    On GRAB `cubesmall_lift` (frame 160 at 30 Hz) the human holds the cube with the thumb on one face,
    the middle and ring fingers on the opposite one and the index on a side face 1 mm off, nearer than
    the middle (3 mm): by distance alone the Panda's second jaw went to the side face, its jaws closed on
    the cube's edge and the expert dropped it at every lift. 0 (default): distance alone. Off by default:
    with 0.02 and `surface_tips` the expert holds the cube longer in physics (172 against 104 steps from
    every 10th start frame) but on the `dev` tier's Panda task `base` and UniBYD both stayed at 0 %
    evaluation SR through epoch 400 (`base` on the default expert: 100 % at epoch 225), and `make demo`
    gave 95 % against 97 % (docs/retarget.md)."""
    vf_thumb_near: float = 0.02
    """The thumb tip within this distance of the object [m] is a grasp whose opposition counts."""
    surface_tips: bool = False
    """Fingertip targets inside the object (a mocap finger pad sinks a few mm into it) are moved out
    along the surface normal onto the surface (`surface_targets`), so the contact terms push a robot
    fingertip out through the face the human touched, not through whichever face is nearest to the
    robot's pad. Off (default; see `vf_opposition`): the human's points as they are."""
    refine_grasps: bool = False
    """After the IK, re-pose each held segment by a search in physics until the expert's own actions
    keep the object on its path (`retarget.refine`, settings in `refine`); one-hand demos. Off by
    default (see docs/retarget.md for what it measured)."""
    refine: RefineConfig = dataclasses.field(default_factory=RefineConfig)
    choose_starts: tuple[Literal["mid", "home"], ...] = ()
    """IK starts to solve from besides `ik.init` (e.g. `("home",)`); a held segment whose object the
    `ik.init` solution's own actions drop in physics takes the solution of a start that holds it
    (`retarget.choose`), blended in between segments; one-hand demos. Empty (default): `ik.init`
    alone."""
    search: bool = True
    """Run the propose -> validate -> retarget -> judge loop (`retarget.loop`) for a mapping; off:
    the morphology-derived mapping as it is."""
    max_rounds: int = 6
    """Rounds of that loop at most."""
    sdf_step: float = 0.003
    """Object distance-grid spacing [m]."""
    points_per_body: int = 24
    """Collision points per hand link for the penetration term."""
    ik: IKConfig = dataclasses.field(default_factory=IKConfig)


@dataclasses.dataclass
class HandReport:
    side: str
    hand: str
    scale: float
    fingertip_err_mm: float
    fingertip_err_p95_mm: float
    keypoint_err_mm: float
    max_penetration_mm: float  # into the object
    max_table_penetration_mm: float
    mapping: str
    accepted: bool | None = None  # the loop's judge accepted the mapping (None: no loop ran)
    rounds: list[dict[str, Any]] = dataclasses.field(default_factory=list)


@dataclasses.dataclass
class RetargetReport:
    frames: int
    seconds: float
    hands: list[HandReport]
    cached: bool = False

    def summary(self) -> dict[str, Any]:
        """The JSON the CLI prints: the worst hand's figures at the top level, every hand below."""
        worst = max(self.hands, key=lambda h: h.fingertip_err_mm)
        return {
            "frames": self.frames,
            "seconds": round(self.seconds, 3),
            "frames_per_s": round(self.frames / max(self.seconds, 1e-9), 1),
            "fingertip_err_mm": round(worst.fingertip_err_mm, 2),
            "fingertip_err_p95_mm": round(worst.fingertip_err_p95_mm, 2),
            "keypoint_err_mm": round(max(h.keypoint_err_mm for h in self.hands), 2),
            "max_penetration_mm": round(
                max(max(h.max_penetration_mm, h.max_table_penetration_mm) for h in self.hands), 2
            ),
            "cached": self.cached,
            "hands": [dataclasses.asdict(h) | {"mapping": json.loads(h.mapping)} for h in self.hands],
        }


_SDF_CACHE: dict[str, SdfGrid] = {}


def object_sdf(shape: ObjectShape, step: float, progress: bool = False) -> TorchSdf:
    """The object's distance grid, memoised in memory and on disk (`$XDG_CACHE_HOME/unibyd/sdf`,
    keyed by the geometry, the bytes of its mesh files and the spacing): a many-piece mesh takes
    tens of seconds to sample exactly, once (`progress`: a bar while it does)."""
    h = hashlib.sha256(f"{SdfGrid.VERSION}|{shape.geometry.to_json()}|{step}".encode())
    for f in (shape.mesh_path, *shape.collision_paths):
        if f is not None:
            h.update(Path(f).read_bytes())
    key = h.hexdigest()[:20]
    if key not in _SDF_CACHE:
        path = default_cache_dir().parent / "sdf" / f"{key}.npz"
        grid = SdfGrid.load(path) if path.exists() else None
        if grid is None:
            grid = SdfGrid.build(shape, step=step, progress=progress)
            grid.save(path)
        _SDF_CACHE[key] = grid
    return _SDF_CACHE[key].torch()


def moving_parts(demo: HumanDemo, shape: ObjectShape, step: float) -> tuple[PartTrack, ...]:
    """An articulated object's moving part posed over the demo's frames (its distance grid, world pose
    from the base's pose and the joint angle); () for a rigid object."""
    joint, child = shape.geometry.joint, shape.child
    if joint is None or child is None or demo.obj_angle is None:
        return ()
    pos, rot = joint.child_pose(demo.obj_pos, demo.obj_quat, demo.obj_angle)
    return (PartTrack(object_sdf(child, step), torch.as_tensor(pos), torch.as_tensor(rot), child.radius),)


def retarget_track(
    demo: HumanDemo,
    track: HandTrack,
    hand: HandModel,
    shape: ObjectShape | None,
    config: RetargetConfig,
    mapping: Mapping | None = None,
    progress: Callable[[int], None] | None = None,
    tip_distance: np.ndarray | None = None,
    human_contact: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, Mapping, float, np.ndarray, np.ndarray]:
    """IK of one hand over every frame of `demo`: (wrist pos (T,3), rot (T,3,3), q (T,V), mapping,
    scale, targets (T,K,3), unscaled human points (T,K,3)). `tip_distance` (T, 5) [m]: the human
    fingertips' signed distances to the object (`ContactAnalysis.distance`), computed when needed
    and not given. `human_contact` (T, 5) bool: the human fingers touching the object
    (`ContactAnalysis.contact`); with the contact terms on, the robot fingers that follow them are
    pulled onto the object's surface (`IKConfig.attract_weight`)."""
    mapping = mapping or default_mapping(hand)
    problems = [c for c in (check_kinematic(mapping, hand), check_dof(mapping, hand)) if not c.ok]
    if problems:
        raise MappingError(
            f"mapping for {hand.name} fails validation: " + "; ".join(f"{c.kind}: {c.detail}" for c in problems)
        )
    kin = HandKinematics(hand)
    scale = config.scale if config.scale is not None else hand_scale(hand, mapping, track.joints)
    # the object's distance grid, built (or read from its cache) only where something reads it
    wanted = config.contact or config.surface_tips or config.vf_opposition > 0
    sdf = object_sdf(shape, config.sdf_step) if shape is not None and wanted else None
    articulated = shape is not None and shape.child is not None
    if articulated and config.surface_tips:
        raise DemoError("surface_tips projects onto one rigid surface; it is not available for articulated objects")
    if config.virtual_finger != "contact" or shape is None:
        tip_distance = None  # plain means
    elif any(len(lk.human) > 1 for lk in mapping.links):
        local = to_local(track.joints[:, list(TIPS)], demo.obj_pos, demo.obj_quat)
        if tip_distance is None:
            tip_distance = part_signed_distance(shape, local, demo.obj_angle, 0.02)
        if sdf is not None and not articulated:  # the thumb-opposition term reads one rigid distance grid
            tip_distance = grasp_distance(sdf, local, tip_distance, config)
    targets, raw = human_targets(mapping, track.joints, scale, config.scale_about, tip_distance, config.vf_temperature)
    if config.surface_tips and sdf is not None:
        tips = mapping.tips
        targets[:, tips] = surface_targets(sdf, targets[:, tips], demo.obj_pos, demo.obj_quat)
    m = hand.model
    sid = [m.site(lk.site).id for lk in mapping.links]
    # Kabsch init on the palm and finger bases (rigid in the palm); tips only help when those are too few
    base = np.array([lk.kind == "palm" or lk.site.endswith("_0") for lk in mapping.links])
    init_w = np.where(base, 1.0, 0.3 if base.sum() < 4 else 0.0)
    contact = None
    if config.contact:
        body, local = hand_surface_points(hand, config.points_per_body)
        table = table_of(demo, shape)
        contact = Contact(
            sdf=sdf,
            obj_pos=torch.as_tensor(demo.obj_pos),
            obj_rot=torch.as_tensor(matrices(demo.obj_quat)),
            table=table.terms,
            body=torch.as_tensor(body),
            local=torch.as_tensor(local),
            radius=shape.radius if shape is not None else 0.0,
            attract=attract_bodies(hand, mapping, human_contact) if human_contact is not None else None,
            collide=MjContacts(
                build_scene({"right": hand}, shape, table, demo.obj_pos[0]),
                "right", kin, demo.obj_pos, demo.obj_quat, config.ik.penetration_margin, demo.obj_angle,
            ) if config.ik.repair_iters > 0 and config.ik.solver == "lm" else None,  # only the repair stage reads it
            parts=moving_parts(demo, shape, config.sdf_step) if shape is not None and sdf is not None else (),
        )  # fmt: skip
    res = solve(
        kin, m.site_bodyid[sid], m.site_pos[sid], mapping.weights(), targets, init_w, config.ik, contact, progress
    )
    return res.p, res.rot, res.q, mapping, scale, targets, raw


def attract_bodies(hand: HandModel, mapping: Mapping, human_contact: np.ndarray) -> torch.Tensor:
    """(T, nbody) bool: the fingertip links whose mapped human finger(s) touch the object at frame t,
    from the human contact labels `human_contact` (T, 5) in `FINGERS` order."""
    out = torch.zeros((human_contact.shape[0], hand.model.nbody), dtype=torch.bool)
    for finger in hand.morphology.fingers:
        links = [lk for lk in mapping.links if lk.site == f"tip_{finger.role}"]
        humans = sorted({f for lk in links for h in lk.human if (f := human_finger(h)) is not None})
        if humans:
            touch = human_contact[:, [FINGERS.index(f) for f in humans]].any(axis=1)
            out[:, hand.model.body(finger.tip.body).id] |= torch.as_tensor(touch)
    return out


def cache_key(
    demo: HumanDemo, hands: dict[str, HandModel], config: RetargetConfig, mappings: dict[str, Mapping]
) -> str:
    """Hash of the demo's arrays, the hands' compiled models and every setting."""
    h = hashlib.sha256(f"v{CACHE_VERSION}".encode())
    for arr in (
        demo.obj_pos,
        demo.obj_quat,
        demo.table_pos,
        *(x for t in demo.hands for x in (t.joints, t.wrist_pos, t.wrist_quat)),
        *(() if demo.obj_angle is None else (demo.obj_angle,)),
    ):
        h.update(np.ascontiguousarray(arr, dtype=np.float64).tobytes())
    h.update(demo.obj.to_json().encode() + f"{demo.fps}".encode())
    for side in sorted(hands):
        h.update(side.encode() + hands[side].spec.to_xml().encode())
        if side in mappings:
            h.update(mappings[side].to_json().encode())
    h.update(json.dumps(dataclasses.asdict(config), sort_keys=True, default=str).encode())
    return h.hexdigest()[:20]


def default_cache_dir() -> Path:
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "unibyd" / "experts"


SOLVE_THREADS = 1
"""torch's intra-op threads while retargeting. The solve's tensors are small (a batch of frames
times a few dozen bodies), so threads add more synchronisation than work: on GRAB `cubesmall_lift`
with the Shadow hand (`unibyd retarget --no-cache`, 2 cores with two trainings beside it) 1 thread
took 7.7-7.9 s where torch's default 2 took 23-30 s, for the same expert (3.59 mm fingertip error);
`benchmarks/retarget_speed.py --threads` measures it on an idle machine."""


def retarget_demo(
    demo: HumanDemo,
    hands: dict[str, HandModel],
    config: RetargetConfig | None = None,
    object_dirs: Sequence[Path | str] = (),
    mappings: dict[str, Mapping] | None = None,
    cache_dir: Path | None = None,
    progress: bool = False,
    roles: LoopRoles | None = None,
    threads: int | None = SOLVE_THREADS,
) -> tuple[ExpertTrajectory, RetargetReport]:
    """Retarget every hand of `demo` to `hands` (side -> robot hand of that side), on `threads`
    torch threads (None: torch's setting as it is).

    A one-hand demo whose side has no robot hand but the other side has is mirrored first. With a
    `cache_dir`, a trajectory computed before with the same inputs is read back instead."""
    from unibyd.threads import torch_threads

    with torch_threads(threads):
        return _retarget_demo(demo, hands, config, object_dirs, mappings, cache_dir, progress, roles)


def _retarget_demo(
    demo: HumanDemo,
    hands: dict[str, HandModel],
    config: RetargetConfig | None,
    object_dirs: Sequence[Path | str],
    mappings: dict[str, Mapping] | None,
    cache_dir: Path | None,
    progress: bool,
    roles: LoopRoles | None,
) -> tuple[ExpertTrajectory, RetargetReport]:
    from unibyd.retarget.expert import load_expert

    cfg = config or RetargetConfig()
    mappings = dict(mappings or {})
    side: Side | None = None
    if len(demo.hands) == 1 and demo.sides[0] not in hands and len(hands) == 1:
        side = "left" if next(iter(hands)) == "left" else "right"
    missing = [s for s in (side and (side,)) or demo.sides if s not in hands]
    if missing:
        raise MappingError(
            f"the demo has a {missing[0]} hand but no robot hand was given for it (given: {sorted(hands)})"
        )
    key = cache_key(demo, hands, cfg, mappings)
    path = cache_dir / f"{key}.npz" if cache_dir is not None else None
    if path is not None and path.exists():
        expert = load_expert(path)
        report = RetargetReport(expert.num_steps, 0.0, [HandReport(**r) for r in expert.meta["report"]], cached=True)
        return expert, report
    start = time.perf_counter()
    prepared = prepare_demo(demo, fps=cfg.fps, side=side, object_dirs=object_dirs, crop=cfg.crop)
    shape = prepared.shape(object_dirs)
    analysis = analyse_contacts(prepared, shape)
    if progress and shape is not None and cfg.contact:
        object_sdf(shape, cfg.sdf_step, progress=True)  # built (or read) here, with its bar, once
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=prepared.num_frames * len(prepared.hands), desc="retarget", unit="frame")
    out_hands, reports = [], []
    for track in prepared.hands:
        hand = hands[track.side]
        loop = None
        if track.side not in mappings and cfg.search:
            r = roles or LoopRoles()
            loop = run_loop(
                prepared, track.side, hand, shape, cfg, analysis.contact[track.side], analysis.held[track.side],
                r.mapper, r.validator, r.judge, cfg.max_rounds, progress=progress,
            )  # fmt: skip
            mappings[track.side] = loop.mapping
        p, rot, q, mapping, scale, targets, raw = retarget_track(
            prepared,
            track,
            hand,
            shape,
            cfg,
            mappings.get(track.side),
            _progress(bar),
            analysis.distance[track.side],
            analysis.contact[track.side],
        )
        eh = hand_outputs(hand, track.side, p, rot, q, mapping, raw, analysis.contact[track.side], shape, prepared)
        kin = HandKinematics(hand)
        m = hand.model
        sid = [m.site(lk.site).id for lk in mapping.links]
        pose = kin.forward(torch.as_tensor(p), torch.as_tensor(rot), torch.as_tensor(q))
        x = kin.points(pose, torch.as_tensor(m.site_bodyid[sid]), torch.as_tensor(m.site_pos[sid])).numpy()
        kp_err = np.linalg.norm(x - targets, axis=-1)
        reports.append(
            HandReport(
                track.side,
                hand.name,
                scale,
                *fingertip_error_mm(eh),
                1e3 * float(kp_err.mean()),
                0.0,
                0.0,
                mapping.to_json(),
                loop.accepted if loop else None,
                [rd.to_dict() for rd in loop.rounds] if loop else [],
            )
        )
        out_hands.append(eh)
    if bar is not None:
        bar.close()
    fps = prepared.fps
    expert = ExpertTrajectory(
        fps=fps, t=np.arange(prepared.num_frames) / fps, hands=tuple(out_hands), obj_pos=prepared.obj_pos,
        obj_quat=prepared.obj_quat, obj_linvel=linear_velocity(prepared.obj_pos, fps),
        obj_angvel=angular_velocity(prepared.obj_quat, fps), obj_angle=prepared.obj_angle,
    )  # fmt: skip
    table = table_of(prepared, shape)
    chosen: list[dict[str, Any]] = []
    starts = [init for init in cfg.choose_starts if init != cfg.ik.init]
    if starts and shape is not None and len(out_hands) == 1:
        from unibyd.retarget.choose import choose_per_segment

        others = [
            retarget_demo(
                demo, hands, dataclasses.replace(cfg, choose_starts=(), refine_grasps=False,
                                                 ik=dataclasses.replace(cfg.ik, init=init)),
                object_dirs, mappings, cache_dir,
            )[0]
            for init in starts
        ]  # fmt: skip
        expert, choices = choose_per_segment([expert, *others], hands, shape, table, cfg.refine)
        inits = [cfg.ik.init, *starts]
        chosen = [dataclasses.asdict(c) | {"init": inits[c.chosen], "starts": inits} for c in choices]
        reports[0].fingertip_err_mm, reports[0].fingertip_err_p95_mm = fingertip_error_mm(expert.hands[0])
    refined: list[dict[str, Any]] = []
    if cfg.refine_grasps and shape is not None and len(out_hands) == 1:
        rbar = None
        if progress:
            from tqdm import tqdm

            rbar = tqdm(desc="refine grasps", unit="segment")  # the held segments are found inside
        expert, segments = refine_expert(expert, hands, shape, table, cfg.refine, progress=_progress(rbar))
        if rbar is not None:
            rbar.close()
        refined = [dataclasses.asdict(r) for r in segments]
        reports[0].fingertip_err_mm, reports[0].fingertip_err_p95_mm = fingertip_error_mm(expert.hands[0])
    seconds = time.perf_counter() - start
    pen = measure_penetration(expert, {h.side: hands[h.side] for h in out_hands}, shape, table)
    for r in reports:
        r.max_penetration_mm, r.max_table_penetration_mm = 1e3 * pen[r.side][0], 1e3 * pen[r.side][1]
    report = RetargetReport(prepared.num_frames, seconds, reports)
    expert.meta = {
        "key": key, "demo": demo.source, "demo_path": str(demo.path or ""), "window": prepared.meta.get("window"),
        "config": dataclasses.asdict(cfg), "report": [dataclasses.asdict(r) for r in reports], "refined": refined,
        "chosen": chosen,
    }  # fmt: skip
    if path is not None:
        expert.save(path)
    return expert, report


def _progress(bar: Any) -> Callable[[int], None] | None:
    """A frames-done callback for a tqdm bar (None without one)."""
    if bar is None:
        return None

    def update(n: int) -> None:
        bar.update(n)

    return update
