"""Synthetic demonstration tasks: one hand (lift, move, rotate, pour) and two hands (six categories).

World frame as in GRAB: z up, the table top at `TABLE_HEIGHT`, the person on the +y side facing -y,
the right hand towards -x. A one-hand task grasps from the side (palm towards +x, fingers forward,
thumb up); a left-hand task is the mirror image (`human.mirror`). Each task randomises, from its
seed, the object's start position, heights, distances, angles and durations.

| task | hands | what happens |
|------|-------|--------------|
| lift | 1 | grasp, lift, hold, put back down, release |
| move | 1 | grasp, lift, carry to a new place, put down |
| rotate | 1 | grasp, lift, turn about the vertical, put down turned |
| pour | 1 | grasp, lift, tilt towards the middle as if pouring, tilt back, put down |
| lift_large | 2 | both palms press a large box from its sides, lift it, put it down |
| carry_large | 2 | as lift_large, carrying the box forward before putting it down |
| tilt_large | 2 | as lift_large, tilting the box towards the person and back |
| handover_r2l | 2 | the right hand lifts a bottle and hands it to the left, which puts it down |
| handover_l2r | 2 | the mirror image: left to right |
| regrasp_rotate | 2 | the left hand holds a box up; the right takes it from below, turns it, gives it back |
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

import numpy as np
import numpy.typing as npt

from unibyd.errors import DemoError
from unibyd.human.demo import HumanDemo, Side
from unibyd.human.mirror import mirror_demo
from unibyd.human.objects import ObjectGeometry, ObjectShape, search_dirs
from unibyd.human.rotations import from_matrices, matrices, quat_wxyz, rotation, to_local, to_world
from unibyd.human.skeleton import BONES
from unibyd.human.synth.grasp import Grasp, GraspConfig, synthesize_grasp
from unibyd.human.synth.hand import OPEN, hand_keypoints
from unibyd.human.synth.motion import Timeline, compose

FloatArray = npt.NDArray[np.float64]
TABLE_HEIGHT = 0.75
"""Height of the table top [m]."""
DEFAULT_FPS = 120.0
"""GRAB's capture rate."""
IDENTITY = np.array([1.0, 0.0, 0.0, 0.0])

OBJECTS: dict[str, ObjectGeometry] = {
    "box": ObjectGeometry("box", kind="box", size=(0.03, 0.03, 0.05), mass=0.15),
    "ball": ObjectGeometry("ball", kind="sphere", size=(0.035,), mass=0.12),
    "can": ObjectGeometry("can", kind="cylinder", size=(0.03, 0.07), mass=0.2),
    "bottle": ObjectGeometry("bottle", kind="cylinder", size=(0.03, 0.1), mass=0.3),
    "large_box": ObjectGeometry("large_box", kind="box", size=(0.15, 0.1, 0.08), mass=1.0),
}
"""Built-in objects (MuJoCo primitive sizes: half-extents, radius, radius and half-height) [m]."""


@dataclasses.dataclass(frozen=True)
class SynthTask:
    """A registered task: its builder, default object, number of hands and a one-line description."""

    name: str
    build: Callable[[_Context], None]
    default_object: str
    hands: int
    description: str


@dataclasses.dataclass
class _Context:
    """What a task builder works with: the timeline, the object and the seeded random generator."""

    timeline: Timeline
    shape: ObjectShape
    rest_height: float
    """Height of the object's origin above the table when it rests upright [m]."""
    rng: np.random.Generator
    grasp_config: GraspConfig
    grasps: list[dict[str, object]] = dataclasses.field(default_factory=list)
    """Every grasp made: the hand, the frame it was planned at, the fingers touching the object."""

    def jitter(self, value: float, rel: float = 0.15) -> float:
        return float(value * (1.0 + self.rng.uniform(-rel, rel)))

    @property
    def obj_pos(self) -> FloatArray:
        return self.timeline.obj_pos.copy()

    @property
    def obj_quat(self) -> FloatArray:
        return self.timeline.obj_quat.copy()


def _rest_height(shape: ObjectShape) -> float:
    """Height of the object origin above its lowest point, upright (identity orientation) [m]."""
    return float(-shape.surface_points[:, 2].min())


def _rest_pose(side: Side) -> tuple[FloatArray, FloatArray]:
    """Where a hand waits, relative to the object's start: beside the person, palm down, fingers forward."""
    sign = -1.0 if side == "right" else 1.0
    # palm (x) down, fingers (z) forward (-y); the thumb is towards the middle for both hands
    x, z = np.array([0.0, 0.0, -1.0]), np.array([0.0, -1.0, 0.0])
    y = np.cross(z, x)  # a left hand's thumb is its -y (see synth.hand): towards the middle as well
    return np.array([0.28 * sign, 0.32, 0.2]), from_matrices(np.stack([x, y, z], axis=1))


def _grasp(
    ctx: _Context, side: Side, approach_world: FloatArray, fingers_world: FloatArray, target: FloatArray
) -> Grasp:
    """A grasp of the object at its current pose, directions given in the world frame."""
    r = matrices(ctx.obj_quat)
    height_above_table = ctx.obj_pos[2] - TABLE_HEIGHT
    up = r.T @ np.array([0.0, 0.0, 1.0])
    floor = (up, float(-height_above_table)) if height_above_table < ctx.rest_height + 0.02 else None
    # the other hand, where it is now, is an obstacle too
    others = [_bone_points(h.pos, h.quat, h.pose, s) for s, h in ctx.timeline.hands.items() if s != side]
    avoid = to_local(np.concatenate(others)[None], ctx.obj_pos[None], ctx.obj_quat[None])[0] if others else None
    grasp = synthesize_grasp(
        ctx.shape, r.T @ approach_world, r.T @ fingers_world, side, target, ctx.grasp_config, floor, avoid
    )
    ctx.grasps.append({"side": side, "frame": ctx.timeline.num_frames, "fingers": list(grasp.contacts)})
    return grasp


def _backed_off(pos: FloatArray, quat: FloatArray, distance: float = 0.08) -> FloatArray:
    """A wrist position `distance` [m] back from the palm's facing direction (the wrist's +x), 3 cm up."""
    return pos - distance * matrices(quat)[:, 0] + [0.0, 0.0, 0.03]


def _bone_points(pos: FloatArray, quat: FloatArray, pose: FloatArray, side: Side) -> FloatArray:
    """Points every 1/4 along the bones of a hand (world frame) (80, 3)."""
    kp = to_world(hand_keypoints(pose, side), pos[None], quat[None])[0]
    parents, children = (np.array(x) for x in zip(*BONES, strict=True))
    u = np.linspace(0.0, 1.0, 5)[1:, None, None]
    return (kp[parents][None] * (1 - u) + kp[children][None] * u).reshape(-1, 3)


def _reach_and_grasp(ctx: _Context, side: Side, grasp: Grasp) -> None:
    """Reach the pre-grasp (backed off from the palm, fingers open), approach, close, attach."""
    tl = ctx.timeline
    pos, quat = compose(ctx.obj_pos, ctx.obj_quat, grasp.wrist_pos, grasp.wrist_quat)
    pre = _backed_off(pos, quat)
    tl.move_hand(side, pre, quat, ctx.jitter(1.0), grasp.open_pose, name=f"reach_{side}")
    tl.move_hand(side, pos, quat, ctx.jitter(0.5), name=f"approach_{side}")
    tl.shape_hand(side, grasp.pose, ctx.jitter(0.4), name=f"grasp_{side}")
    tl.attach(side)


def _path_clearance(ctx: _Context, side: Side, a: FloatArray, b: FloatArray, quat: FloatArray) -> float:
    """Smallest object distance [m] of the hand's keypoints (current hand pose) moving from a to b."""
    local = hand_keypoints(ctx.timeline.hands[side].pose, side)
    path = a[None] + np.linspace(0.0, 1.0, 25)[:, None] * (b - a)[None]
    world = to_world(local, path, np.tile(quat, (len(path), 1)))
    obj = to_local(world, np.tile(ctx.obj_pos, (len(path), 1)), np.tile(ctx.obj_quat, (len(path), 1)))
    return float(ctx.shape.signed_distance(obj, exact_within=0.05).min())


def _release_and_retreat(ctx: _Context, side: Side, rest: bool = True) -> None:
    """Open the fingers, back off from the palm (further if needed to clear the object on the way to the
    resting place), then go sideways to above the resting place and down into it."""
    tl = ctx.timeline
    hand = tl.hands[side]
    tl.detach(side)
    tl.shape_hand(side, np.concatenate([OPEN[:5], hand.pose[5:]]), ctx.jitter(0.4), name=f"release_{side}")
    pos, quat = _rest_pose(side)
    rest_pos = ctx.obj_pos * [1, 1, 0] + pos + [0, 0, TABLE_HEIGHT]
    start = hand.pos.copy()
    for distance in (0.08, 0.12, 0.16, 0.2, 0.25):
        back = _backed_off(start, hand.quat, distance)
        back[2] = max(back[2], TABLE_HEIGHT + 0.06)
        clear = np.array([rest_pos[0], rest_pos[1], max(back[2], TABLE_HEIGHT + 0.1)])
        if (
            min(_path_clearance(ctx, side, start, back, hand.quat), _path_clearance(ctx, side, back, clear, hand.quat))
            > 0.01
        ):
            break
    tl.move_hand(side, back, hand.quat, ctx.jitter(0.5), name=f"retreat_{side}")
    if rest:
        tl.move_hand(side, clear, hand.quat, ctx.jitter(0.6), name=f"clear_{side}")
        tl.move_hand(side, rest_pos, quat, ctx.jitter(0.6), OPEN, f"rest_{side}")


def _turn(quat: FloatArray, axis: npt.ArrayLike, degrees: float) -> FloatArray:
    """`quat` turned by `degrees` about the world axis `axis`."""
    step = rotation(IDENTITY).from_rotvec(np.radians(degrees) * np.asarray(axis, float) / np.linalg.norm(axis))
    return quat_wxyz(step * rotation(quat))


def _on_table(ctx: _Context, xy: npt.ArrayLike) -> FloatArray:
    return np.array([*np.asarray(xy, float)[:2], TABLE_HEIGHT + ctx.rest_height])


SIDE_APPROACH = np.array([1.0, 0.0, 0.0])
"""Palm direction of a right hand grasping from the side (the hand on the object's -x side)."""
FORWARD = np.array([0.0, -1.0, 0.0])


def _one_hand(ctx: _Context, manipulate: Callable[[_Context], None]) -> None:
    tl = ctx.timeline
    tl.wait(ctx.jitter(0.3), "rest")
    target = np.array([0.0, 0.0, min(0.01, 0.3 * ctx.rest_height)])
    grasp = _grasp(ctx, "right", SIDE_APPROACH, FORWARD, target)
    _reach_and_grasp(ctx, "right", grasp)
    lifted = ctx.obj_pos + np.array([0.0, 0.0, ctx.jitter(0.12)])
    tl.move_object(lifted, ctx.obj_quat, ctx.jitter(0.8), "lift")
    tl.wait(ctx.jitter(0.3), "hold")
    manipulate(ctx)
    tl.move_object(_on_table(ctx, ctx.obj_pos), ctx.obj_quat, ctx.jitter(0.8), "place")
    _release_and_retreat(ctx, "right")
    tl.wait(ctx.jitter(0.3), "rest")


def _lift(ctx: _Context) -> None:
    _one_hand(ctx, lambda c: c.timeline.wait(c.jitter(0.8), "hold"))


def _move(ctx: _Context) -> None:
    def carry(c: _Context) -> None:
        offset = np.array([-c.jitter(0.12), -c.jitter(0.15), 0.0])
        c.timeline.move_object(c.obj_pos + offset, c.obj_quat, c.jitter(1.2), "move")

    _one_hand(ctx, carry)


def _rotate(ctx: _Context) -> None:
    def turn(c: _Context) -> None:
        # clockwise seen from above: the hand turns towards the person
        c.timeline.move_object(c.obj_pos, _turn(c.obj_quat, [0, 0, 1], -c.jitter(80.0)), c.jitter(1.2), "rotate")

    _one_hand(ctx, turn)


def _pour(ctx: _Context) -> None:
    def pour(c: _Context) -> None:
        upright = c.obj_quat
        c.timeline.move_object(
            c.obj_pos + np.array([0.03, 0, 0.02]), _turn(upright, [0, 1, 0], c.jitter(95.0)), c.jitter(1.2), "tilt"
        )
        c.timeline.wait(c.jitter(0.8), "pour")
        c.timeline.move_object(c.obj_pos - [0.03, 0, 0.02], upright, c.jitter(1.0), "tilt_back")

    _one_hand(ctx, pour)


def _two_hand_large(ctx: _Context, manipulate: Callable[[_Context], None]) -> None:
    """Both palms on the large box's side faces (fingers pointing forward), lift, manipulate, put down."""
    tl = ctx.timeline
    tl.wait(ctx.jitter(0.3), "rest")
    approach = {"right": SIDE_APPROACH, "left": -SIDE_APPROACH}
    grasps = {s: _grasp(ctx, s, approach[s], FORWARD, np.array([0.0, 0.0, 0.0])) for s in ("right", "left")}
    _reach_and_grasp(ctx, "right", grasps["right"])
    _reach_and_grasp(ctx, "left", grasps["left"])
    tl.move_object(ctx.obj_pos + np.array([0, 0, ctx.jitter(0.15)]), ctx.obj_quat, ctx.jitter(1.0), "lift")
    tl.wait(ctx.jitter(0.4), "hold")
    manipulate(ctx)
    tl.move_object(_on_table(ctx, ctx.obj_pos), ctx.obj_quat, ctx.jitter(1.0), "place")
    _release_and_retreat(ctx, "right")
    _release_and_retreat(ctx, "left")


def _lift_large(ctx: _Context) -> None:
    _two_hand_large(ctx, lambda c: c.timeline.wait(c.jitter(0.8), "hold"))


def _carry_large(ctx: _Context) -> None:
    def carry(c: _Context) -> None:
        c.timeline.move_object(c.obj_pos + np.array([0.0, -c.jitter(0.2), 0.0]), c.obj_quat, c.jitter(1.4), "carry")

    _two_hand_large(ctx, carry)


def _tilt_large(ctx: _Context) -> None:
    def tilt(c: _Context) -> None:
        upright = c.obj_quat
        c.timeline.move_object(c.obj_pos, _turn(upright, [1, 0, 0], c.jitter(30.0)), c.jitter(1.0), "tilt")
        c.timeline.wait(c.jitter(0.5), "hold_tilted")
        c.timeline.move_object(c.obj_pos, upright, c.jitter(1.0), "tilt_back")

    _two_hand_large(ctx, tilt)


def _handover_r2l(ctx: _Context) -> None:
    """The right hand grasps the bottle low, lifts it to the middle; the left grasps it high and takes it."""
    tl = ctx.timeline
    tl.wait(ctx.jitter(0.3), "rest")
    h = ctx.rest_height
    grasp_r = _grasp(ctx, "right", SIDE_APPROACH, FORWARD, np.array([0.0, 0.0, -0.25 * h]))
    _reach_and_grasp(ctx, "right", grasp_r)
    middle = np.array([0.0, ctx.obj_pos[1], ctx.obj_pos[2] + ctx.jitter(0.15)])
    tl.move_object(middle, ctx.obj_quat, ctx.jitter(1.2), "lift_to_middle")
    grasp_l = _grasp(ctx, "left", -SIDE_APPROACH, FORWARD, np.array([0.0, 0.0, 0.55 * h]))
    _reach_and_grasp(ctx, "left", grasp_l)
    tl.wait(ctx.jitter(0.3), "both_hold")
    _release_and_retreat(ctx, "right")
    target = _on_table(ctx, [ctx.jitter(0.18), ctx.obj_pos[1]])
    tl.move_object(target + np.array([0, 0, 0.05]), ctx.obj_quat, ctx.jitter(1.0), "carry_left")
    tl.move_object(target, ctx.obj_quat, ctx.jitter(0.6), "place")
    _release_and_retreat(ctx, "left")


def _regrasp_rotate(ctx: _Context) -> None:
    """The left hand lifts the box from above and holds it up; the right hand takes it from below and
    turns it about the vertical; the left hand takes it back from above and puts it down."""
    tl = ctx.timeline
    tl.wait(ctx.jitter(0.3), "rest")
    h = ctx.rest_height
    down, up, towards_right = np.array([0.0, 0.0, -1.0]), np.array([0.0, 0.0, 1.0]), np.array([-1.0, 0.0, 0.0])
    # the hands wrap different faces: the left's fingers the -x face, the right's the front (-y) face
    grasp = _grasp(ctx, "left", down, towards_right, np.array([0.0, 0.0, 0.5 * h]))
    _reach_and_grasp(ctx, "left", grasp)
    tl.move_object(ctx.obj_pos + np.array([0.0, 0.0, ctx.jitter(0.18)]), ctx.obj_quat, ctx.jitter(1.0), "lift")
    grasp = _grasp(ctx, "right", up, FORWARD, np.array([0.0, 0.0, -0.5 * h]))
    _reach_and_grasp(ctx, "right", grasp)
    _release_and_retreat(ctx, "left", rest=False)
    tl.move_object(ctx.obj_pos, _turn(ctx.obj_quat, [0, 0, 1], ctx.jitter(90.0, 0.1)), ctx.jitter(1.2), "rotate")
    grasp = _grasp(ctx, "left", down, towards_right, np.array([0.0, 0.0, 0.5 * h]))
    _reach_and_grasp(ctx, "left", grasp)
    _release_and_retreat(ctx, "right")
    tl.move_object(_on_table(ctx, ctx.obj_pos), ctx.obj_quat, ctx.jitter(0.9), "place")
    _release_and_retreat(ctx, "left")


TASKS: dict[str, SynthTask] = {
    t.name: t
    for t in [
        SynthTask("lift", _lift, "can", 1, "grasp, lift, hold, put back down"),
        SynthTask("move", _move, "box", 1, "grasp, lift, carry to a new place, put down"),
        SynthTask("rotate", _rotate, "box", 1, "grasp, lift, turn about the vertical, put down"),
        SynthTask("pour", _pour, "can", 1, "grasp, lift, tilt as if pouring, tilt back, put down"),
        SynthTask("lift_large", _lift_large, "large_box", 2, "both palms lift a large box and put it down"),
        SynthTask("carry_large", _carry_large, "large_box", 2, "both hands carry a large box forward"),
        SynthTask("tilt_large", _tilt_large, "large_box", 2, "both hands lift a large box and tilt it"),
        SynthTask("handover_r2l", _handover_r2l, "bottle", 2, "the right hand hands a bottle to the left"),
        SynthTask("handover_l2r", _handover_r2l, "bottle", 2, "the left hand hands a bottle to the right"),
        SynthTask("regrasp_rotate", _regrasp_rotate, "box", 2, "left holds a box; right takes, turns, returns it"),
    ]
}
MIRRORED = {"handover_l2r"}
"""Tasks made as the mirror image of another's builder."""


def synthesize(
    task: str,
    seed: int = 0,
    obj: ObjectGeometry | str | None = None,
    side: Side = "right",
    fps: float = DEFAULT_FPS,
    object_dirs: tuple[str, ...] = (),
) -> HumanDemo:
    """A synthetic demonstration of `task` (see `TASKS`), deterministic for a given `seed`.

    Args:
        obj: a built-in object name (`OBJECTS`), a mesh object name found on the search path, or a
            geometry; default the task's own object.
        side: the hand of a one-hand task (a left-hand demo is the mirror image of the right-hand one).
        fps: frame rate [Hz].
    """
    if task not in TASKS:
        raise DemoError(f"unknown synthetic task {task!r}; valid: {', '.join(TASKS)}")
    spec = TASKS[task]
    geometry = _object(obj if obj is not None else spec.default_object)
    shape = ObjectShape.resolve(geometry, search_dirs(object_dirs))
    rng = np.random.default_rng(seed)
    rest = _rest_height(shape)
    start = np.array([rng.uniform(-0.03, 0.03), rng.uniform(-0.03, 0.03), TABLE_HEIGHT + rest])
    tl = Timeline(fps, start, IDENTITY)
    for s in ("right", "left")[: spec.hands]:
        pos, quat = _rest_pose(s)  # type: ignore[arg-type]
        tl.add_hand(s, start * [1, 1, 0] + pos + [0, 0, TABLE_HEIGHT], quat, OPEN)  # type: ignore[arg-type]
    ctx = _Context(tl, shape, rest, rng, GraspConfig())
    spec.build(ctx)
    hands, obj_pos, obj_quat = tl.tracks()
    left = "left" if spec.hands == 1 and side == "left" else None
    demo = HumanDemo(
        hands=hands,
        obj_pos=obj_pos,
        obj_quat=obj_quat,
        obj=geometry,
        fps=fps,
        table_pos=np.array([0.0, 0.0, TABLE_HEIGHT]),
        table_quat=IDENTITY.copy(),
        source=_source(task, seed, None if geometry.name == spec.default_object else geometry.name, left),
        meta={
            "synthetic": True,
            "task": task,
            "seed": seed,
            "object": geometry.name,
            "grasping_fingers": ctx.grasps,
            "phases": [list(p) for p in tl.phases],
        },
    )
    if task in MIRRORED or (spec.hands == 1 and side == "left"):
        demo = mirror_demo(demo)
        other = {"right": "left", "left": "right"}
        grasps = [{**g, "side": other[str(g["side"])]} for g in ctx.grasps]
        phases = [[_swap_side(name), a, b] for name, a, b in tl.phases]
        demo = dataclasses.replace(demo, meta={**demo.meta, "grasping_fingers": grasps, "phases": phases})
    return demo


def _source(task: str, seed: int, obj: str | None, side: str | None) -> str:
    """The demo's `source`: `unibyd.synth:<task>:seed=<seed>`, then `:object=<name>` where the object
    is not the task's own and `:side=left` for a left-hand one-hand demo, so demos that differ are
    named apart (the expert cache's key hashes the arrays, not this name)."""
    return f"unibyd.synth:{task}:seed={seed}" + (f":object={obj}" if obj else "") + (f":side={side}" if side else "")


def _swap_side(phase: str) -> str:
    stem, _, side = phase.rpartition("_")
    return f"{stem}_{'left' if side == 'right' else 'right'}" if side in ("right", "left") else phase


def _object(obj: ObjectGeometry | str) -> ObjectGeometry:
    if isinstance(obj, ObjectGeometry):
        return obj
    return OBJECTS.get(obj, ObjectGeometry(obj))
