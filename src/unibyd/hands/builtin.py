"""Built-in procedural hands: MJCF made of primitives, no files or network needed.

Each is written once as a right hand; the left one is its mirror image (`hands.mirror`). Frame of
the hand root (the wrist): +z points along the fingers, +x out of the palm (the side the fingers
close towards), +y towards the thumb of a right hand. Sizes, masses, ranges and efforts follow the
real hands each one imitates; actuators and gains are added by the common build step from the
joints' `actuatorfrcrange` (their effort), as for any URDF/MJCF hand.

| name                         | like            | fingers | actuated DoF | joints |
|------------------------------|-----------------|---------|--------------|--------|
| `parallel_gripper`           | Franka / xArm   | 2       | 1            | 2 (1 mimic) |
| `three_finger`               | CASIA-G/Barrett | 3       | 10           | 11 (spread mimic) |
| `five_finger_underactuated`  | Inspire         | 5       | 6            | 12 (6 mimic) |
| `five_finger_dexterous`      | Shadow          | 5       | 20           | 20 |
"""

from __future__ import annotations

import dataclasses
import difflib
from collections.abc import Callable, Sequence

import mujoco
import numpy as np

from unibyd.hands.spec import Side

DENSITY = 1300.0  # [kg/m^3] links: aluminium frame + plastic shell, averaged
GREY = [0.72, 0.74, 0.78, 1.0]
DARK = [0.25, 0.27, 0.3, 1.0]


@dataclasses.dataclass(frozen=True)
class Link:
    """One finger link: a hinge at its base, then a capsule of `length` [m] along its +z."""

    name: str
    axis: tuple[float, float, float]
    range: tuple[float, float]  # [rad]
    effort: float  # [N m]
    length: float  # [m]; 0 makes a knuckle (a small sphere)
    radius: float = 0.009  # [m]
    mimic: tuple[str, float, float] | None = None  # (leader joint, offset, multiplier)


def _rot_x(angle: float) -> list[float]:
    return [float(np.cos(angle / 2)), float(np.sin(angle / 2)), 0.0, 0.0]


def _couple(spec: mujoco.MjSpec, follower: str, leader: str, c0: float, c1: float) -> None:
    """Mimic joint: `q_follower = c0 + c1 q_leader` as a MuJoCo joint equality."""
    eq = spec.add_equality(type=mujoco.mjtEq.mjEQ_JOINT, name1=follower, name2=leader)
    data = np.zeros(len(eq.data))
    data[:2] = [c0, c1]
    eq.data = data


def _new_hand(
    name: str, shape: mujoco.mjtGeom, half: Sequence[float], height: float, mass: float
) -> tuple[mujoco.MjSpec, mujoco.MjsBody]:
    """A spec with a palm body whose single geom (`shape`, half-sizes `half`) rests on z = 0."""
    spec = mujoco.MjSpec()
    spec.compiler.degree = False  # ranges below are radians (MjSpec's default unit is degrees)
    spec.modelname = name
    palm = spec.worldbody.add_body(name="palm")
    palm.add_geom(name="palm_geom", type=shape, size=list(half), pos=[0, 0, height], mass=mass, rgba=DARK)
    return spec, palm


def _chain(
    spec: mujoco.MjSpec,
    parent: mujoco.MjsBody,
    prefix: str,
    pos: Sequence[float],
    links: Sequence[Link],
    quat: Sequence[float] = (1.0, 0.0, 0.0, 0.0),
) -> None:
    """A serial finger: each link's body sits at the end of the previous one."""
    body, offset, q = parent, list(pos), list(quat)
    for link in links:
        body = body.add_body(name=f"{prefix}_{link.name}", pos=offset, quat=q)
        joint = body.add_joint(
            name=f"{prefix}_{link.name}_joint", type=mujoco.mjtJoint.mjJNT_HINGE, axis=list(link.axis)
        )
        joint.range = np.array(link.range)
        joint.limited = mujoco.mjtLimited.mjLIMITED_TRUE
        joint.actfrcrange = np.array([-link.effort, link.effort])
        # mimic followers get no damping of their own: on a light link it would make the (soft) coupling
        # creep for seconds; the leader's critically damped servo damps the whole chain
        joint.damping = np.array([0.05 if link.mimic is None else 0.0, 0.0, 0.0])
        if link.length > 0:
            body.add_geom(
                name=f"{prefix}_{link.name}_geom",
                type=mujoco.mjtGeom.mjGEOM_CAPSULE,
                fromto=[0, 0, 0, 0, 0, link.length],
                size=[link.radius, 0, 0],
                density=DENSITY,
                rgba=GREY,
            )
        else:
            body.add_geom(type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[link.radius, 0, 0], density=DENSITY, rgba=DARK)
        if link.mimic is not None:
            leader, c0, c1 = link.mimic
            _couple(spec, joint.name, f"{prefix}_{leader}_joint", c0, c1)
        offset, q = [0.0, 0.0, link.length], [1.0, 0.0, 0.0, 0.0]


def parallel_gripper() -> mujoco.MjSpec:
    """Franka-like parallel jaw gripper: 0.73 kg body, 2 x 40 mm stroke, 70 N, jaws mimic-coupled."""
    spec, palm = _new_hand("parallel_gripper", mujoco.mjtGeom.mjGEOM_BOX, [0.02, 0.1, 0.026], 0.026, 0.73)
    for side, sign in (("a", 1.0), ("b", -1.0)):
        jaw = palm.add_body(name=f"jaw_{side}", pos=[0, 0, 0.058])
        joint = jaw.add_joint(name=f"jaw_{side}_joint", type=mujoco.mjtJoint.mjJNT_SLIDE, axis=[0, sign, 0])
        joint.range = np.array([0.0, 0.04])
        joint.limited = mujoco.mjtLimited.mjLIMITED_TRUE
        joint.actfrcrange = np.array([-70.0, 70.0])
        joint.damping = np.array([2.0, 0.0, 0.0])
        # (part, half-sizes [m], lateral offset [m], height [m], density [kg/m^3]): aluminium base, rubber pad
        for part, half, y, z, density in (
            ("base", [0.011, 0.006, 0.012], 0.013, 0.012, 2700.0),
            ("pad", [0.0095, 0.004, 0.013], 0.005, 0.038, 1200.0),
        ):
            jaw.add_geom(
                name=f"jaw_{side}_{part}",
                type=mujoco.mjtGeom.mjGEOM_BOX,
                size=half,
                pos=[0, sign * y, z],
                density=density,
                rgba=GREY,
            )
    _couple(spec, "jaw_b_joint", "jaw_a_joint", 0.0, 1.0)
    return spec


def three_finger() -> mujoco.MjSpec:
    """CASIA Hand-G / Barrett-like: two spreading fingers facing an opposing one; 10 actuated DoF.

    Fingers a, b: spread (b mimics a, mirrored), proximal, middle, distal flexion; finger c (the
    opposing one): proximal, middle, distal flexion. 1.1 kg.
    """
    spec, palm = _new_hand("three_finger", mujoco.mjtGeom.mjGEOM_CYLINDER, [0.045, 0.02, 0], 0.02, 0.7)
    flex = [
        Link("proximal", (0, 0, 0), (0.0, 1.57), 3.0, 0.055, 0.011),
        Link("middle", (0, 0, 0), (0.0, 1.57), 2.0, 0.045, 0.010),
        Link("distal", (0, 0, 0), (0.0, 1.2), 1.2, 0.032, 0.009),
    ]
    # fingers a and b (dorsal side, -x) close towards +x; finger c (palmar side, +x) towards -x
    ab = [dataclasses.replace(link, axis=(0, 1, 0)) for link in flex]
    for name, y, spread_axis in (("a", 0.025, (0.0, 0.0, 1.0)), ("b", -0.025, (0.0, 0.0, -1.0))):
        spread = Link("spread", spread_axis, (0.0, 1.0), 2.0, 0.0, 0.012)
        _chain(spec, palm, f"finger_{name}", [-0.025, y, 0.04], [spread, *ab])
    c = [dataclasses.replace(link, axis=(0, -1, 0)) for link in flex]
    _chain(spec, palm, "finger_c", [0.03, 0.0, 0.04], c)
    _couple(spec, "finger_b_spread_joint", "finger_a_spread_joint", 0.0, 1.0)
    return spec


FingerRows = Sequence[tuple[str, float, float]]  # (name, lateral position y [m], length scale)
HUMAN_ROWS: FingerRows = (("index", 1.0, 1.0), ("middle", 1 / 3, 1.07), ("ring", -1 / 3, 1.0), ("little", -1.0, 0.86))


def _anthropomorphic(
    name: str,
    palm_half: Sequence[float],
    palm_mass: float,
    finger: Callable[[float], list[Link]],
    thumb_pos: Sequence[float],
    thumb: list[Link],
) -> mujoco.MjSpec:
    """A box palm with four fingers across its top edge and a thumb on its +y side."""
    spec, palm = _new_hand(name, mujoco.mjtGeom.mjGEOM_BOX, palm_half, palm_half[2], palm_mass)
    spread = 0.75 * palm_half[1]
    for fname, y, scale in HUMAN_ROWS:
        _chain(spec, palm, fname, [0.0, y * spread, 2 * palm_half[2]], finger(scale))
    thumb_base = palm.add_body(name="thumb_base", pos=list(thumb_pos), quat=_rot_x(-0.93))
    _chain(spec, thumb_base, "thumb", [0.0, 0.0, 0.0], thumb)
    return spec


def five_finger_underactuated() -> mujoco.MjSpec:
    """Inspire-like: 6 actuated DoF (thumb yaw + pitch, one flexion per finger), 6 mimic joints. 0.5 kg."""
    return _anthropomorphic(
        "five_finger_underactuated",
        [0.012, 0.0375, 0.048],
        0.35,
        lambda s: [
            Link("proximal", (0, 1, 0), (0.0, 1.47), 1.0, 0.034 * s, 0.0085),
            Link("intermediate", (0, 1, 0), (0.0, 1.6), 1.0, 0.038 * s, 0.008, ("proximal", 0.0, 1.064)),
        ],
        [0.014, 0.03, 0.02],
        [
            Link("yaw", (0, 0, -1), (0.0, 1.3), 1.0, 0.0, 0.011),
            Link("pitch", (0, 1, 0), (0.0, 0.6), 1.0, 0.035, 0.009),
            Link("intermediate", (0, 1, 0), (0.0, 0.8), 1.0, 0.028, 0.0085, ("pitch", 0.0, 1.334)),
            Link("distal", (0, 1, 0), (0.0, 0.4), 1.0, 0.024, 0.008, ("pitch", 0.0, 0.667)),
        ],
    )


def five_finger_dexterous() -> mujoco.MjSpec:
    """Shadow-like: 20 actuated DoF (thumb 4, each finger abduction + 3 flexions). 0.66 kg."""
    return _anthropomorphic(
        "five_finger_dexterous",
        [0.015, 0.044, 0.05],
        0.4,
        lambda s: [
            Link("knuckle", (1, 0, 0), (-0.35, 0.35), 1.5, 0.0, 0.010),
            Link("proximal", (0, 1, 0), (0.0, 1.57), 2.0, 0.045 * s, 0.0095),
            Link("middle", (0, 1, 0), (0.0, 1.75), 1.5, 0.026 * s, 0.009),
            Link("distal", (0, 1, 0), (0.0, 1.4), 1.0, 0.024 * s, 0.0085),
        ],
        [0.018, 0.034, 0.02],
        [
            Link("rotation", (0, 0, -1), (0.0, 1.2), 2.0, 0.0, 0.012),
            Link("proximal", (0, 1, 0), (0.0, 1.0), 2.0, 0.040, 0.0105),
            Link("middle", (0, 1, 0), (0.0, 1.0), 1.5, 0.030, 0.0095),
            Link("distal", (0, 1, 0), (0.0, 1.4), 1.0, 0.028, 0.009),
        ],
    )


BUILDERS: dict[str, Callable[[], mujoco.MjSpec]] = {
    "parallel_gripper": parallel_gripper,
    "three_finger": three_finger,
    "five_finger_underactuated": five_finger_underactuated,
    "five_finger_dexterous": five_finger_dexterous,
}
SIDES: tuple[Side, ...] = ("right", "left")


def names() -> list[str]:
    """Every built-in hand name: the base names (right hands) and their `_left`/`_right` versions."""
    return [*BUILDERS, *(f"{b}_{s}" for b in BUILDERS for s in SIDES)]


def split_name(name: str) -> tuple[str, Side]:
    """(`base`, side) of a built-in name; a bare base name is the right hand."""
    for side in SIDES:
        if name.endswith(f"_{side}") and name.removesuffix(f"_{side}") in BUILDERS:
            return name.removesuffix(f"_{side}"), side
    return name, "right"


def build_spec(base: str) -> mujoco.MjSpec:
    """The raw (right-hand) spec of built-in hand `base`."""
    return BUILDERS[base]()


def unknown_message(name: str) -> str:
    """Error text for an unknown hand name, with close matches and every valid kind of source."""
    close = difflib.get_close_matches(name, names(), n=3, cutoff=0.4)
    hint = f" Did you mean {', '.join(map(repr, close))}?" if close else ""
    return (
        f"unknown hand {name!r}.{hint} Known built-in hands: {', '.join(BUILDERS)} (add _left/_right); "
        "or give a .urdf / .xml path, or menagerie:NAME"
    )
