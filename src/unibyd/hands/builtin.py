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
        joint.damping = np.array([0.05, 0.0, 0.0])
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
            eq = spec.add_equality(type=mujoco.mjtEq.mjEQ_JOINT, name1=joint.name, name2=f"{prefix}_{leader}_joint")
            data = np.zeros(len(eq.data))
            data[:2] = [c0, c1]
            eq.data = data
        offset, q = [0.0, 0.0, link.length], [1.0, 0.0, 0.0, 0.0]


def _palm_box(spec: mujoco.MjSpec, half: Sequence[float], mass: float) -> mujoco.MjsBody:
    palm = spec.worldbody.add_body(name="palm")
    palm.add_geom(
        name="palm_geom", type=mujoco.mjtGeom.mjGEOM_BOX, size=list(half), pos=[0, 0, half[2]], mass=mass, rgba=DARK
    )
    return palm


def parallel_gripper() -> mujoco.MjSpec:
    """Franka-like parallel jaw gripper: 0.73 kg body, 2 x 40 mm stroke, 70 N, jaws mimic-coupled."""
    spec = mujoco.MjSpec()
    spec.modelname = "parallel_gripper"
    palm = spec.worldbody.add_body(name="palm")
    palm.add_geom(
        name="palm_geom",
        type=mujoco.mjtGeom.mjGEOM_BOX,
        size=[0.02, 0.1, 0.026],
        pos=[0, 0, 0.026],
        mass=0.73,
        rgba=DARK,
    )
    for side, sign in (("a", 1.0), ("b", -1.0)):
        jaw = palm.add_body(name=f"jaw_{side}", pos=[0, 0, 0.058])
        joint = jaw.add_joint(name=f"jaw_{side}_joint", type=mujoco.mjtJoint.mjJNT_SLIDE, axis=[0, sign, 0])
        joint.range = np.array([0.0, 0.04])
        joint.limited = mujoco.mjtLimited.mjLIMITED_TRUE
        joint.actfrcrange = np.array([-70.0, 70.0])
        joint.damping = np.array([2.0, 0.0, 0.0])
        jaw.add_geom(
            name=f"jaw_{side}_base",
            type=mujoco.mjtGeom.mjGEOM_BOX,
            size=[0.011, 0.006, 0.012],
            pos=[0, sign * 0.013, 0.012],
            density=2700.0,
            rgba=GREY,
        )
        jaw.add_geom(
            name=f"jaw_{side}_pad",
            type=mujoco.mjtGeom.mjGEOM_BOX,
            size=[0.0095, 0.004, 0.013],
            pos=[0, sign * 0.005, 0.038],
            density=1200.0,
            rgba=GREY,
        )
    eq = spec.add_equality(type=mujoco.mjtEq.mjEQ_JOINT, name1="jaw_b_joint", name2="jaw_a_joint")
    data = np.zeros(len(eq.data))
    data[1] = 1.0
    eq.data = data
    return spec


def three_finger() -> mujoco.MjSpec:
    """CASIA Hand-G / Barrett-like: two spreading fingers facing an opposing one; 10 actuated DoF.

    Fingers a, b: spread (b mimics a, mirrored), proximal, middle, distal flexion; finger c (the
    opposing one): proximal, middle, distal flexion. 1.1 kg.
    """
    spec = mujoco.MjSpec()
    spec.modelname = "three_finger"
    palm = spec.worldbody.add_body(name="palm")
    palm.add_geom(
        name="palm_geom",
        type=mujoco.mjtGeom.mjGEOM_CYLINDER,
        size=[0.045, 0.02, 0],
        pos=[0, 0, 0.02],
        mass=0.7,
        rgba=DARK,
    )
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
    eq = spec.add_equality(type=mujoco.mjtEq.mjEQ_JOINT, name1="finger_b_spread_joint", name2="finger_a_spread_joint")
    data = np.zeros(len(eq.data))
    data[1] = 1.0
    eq.data = data
    return spec


def _four_fingers(
    spec: mujoco.MjSpec, palm: mujoco.MjsBody, top: float, rows: Sequence[tuple[str, float, Sequence[Link]]]
) -> None:
    for name, y, links in rows:
        _chain(spec, palm, name, [0.0, y, top], links)


def five_finger_underactuated() -> mujoco.MjSpec:
    """Inspire-like: 6 actuated DoF (thumb yaw + pitch, one flexion per finger), 6 mimic joints. 0.55 kg."""
    spec = mujoco.MjSpec()
    spec.modelname = "five_finger_underactuated"
    palm = _palm_box(spec, [0.012, 0.042, 0.048], 0.35)
    rows = []
    for name, y, scale in (
        ("index", 0.028, 1.0),
        ("middle", 0.0095, 1.08),
        ("ring", -0.0095, 1.0),
        ("little", -0.028, 0.85),
    ):
        rows.append(
            (
                name,
                y,
                [
                    Link("proximal", (0, 1, 0), (0.0, 1.47), 1.0, 0.034 * scale, 0.0085),
                    Link("intermediate", (0, 1, 0), (0.0, 1.6), 1.0, 0.038 * scale, 0.008, ("proximal", 0.0, 1.064)),
                ],
            )
        )
    _four_fingers(spec, palm, 0.096, rows)
    thumb = [
        Link("yaw", (0, 0, -1), (0.0, 1.3), 1.0, 0.0, 0.011),
        Link("pitch", (0, 1, 0), (0.0, 0.6), 1.0, 0.035, 0.009),
        Link("intermediate", (0, 1, 0), (0.0, 0.8), 1.0, 0.028, 0.0085, ("pitch", 0.0, 1.334)),
        Link("distal", (0, 1, 0), (0.0, 0.4), 1.0, 0.024, 0.008, ("pitch", 0.0, 0.667)),
    ]
    thumb_base = palm.add_body(name="thumb_base", pos=[0.014, 0.03, 0.02], quat=_rot_x(-0.93))
    _chain(spec, thumb_base, "thumb", [0.0, 0.0, 0.0], thumb)
    return spec


def five_finger_dexterous() -> mujoco.MjSpec:
    """Shadow-like: 20 actuated DoF (thumb 4, each finger abduction + 3 flexions). 0.9 kg."""
    spec = mujoco.MjSpec()
    spec.modelname = "five_finger_dexterous"
    palm = _palm_box(spec, [0.015, 0.045, 0.05], 0.4)
    rows = []
    for name, y, scale in (
        ("index", 0.033, 1.0),
        ("middle", 0.011, 1.06),
        ("ring", -0.011, 1.0),
        ("little", -0.033, 0.86),
    ):
        rows.append(
            (
                name,
                y,
                [
                    Link("knuckle", (1, 0, 0), (-0.35, 0.35), 1.5, 0.0, 0.010),
                    Link("proximal", (0, 1, 0), (0.0, 1.57), 2.0, 0.045 * scale, 0.0095),
                    Link("middle", (0, 1, 0), (0.0, 1.75), 1.5, 0.026 * scale, 0.009),
                    Link("distal", (0, 1, 0), (0.0, 1.4), 1.0, 0.024 * scale, 0.0085),
                ],
            )
        )
    _four_fingers(spec, palm, 0.1, rows)
    thumb = [
        Link("rotation", (0, 0, -1), (0.0, 1.2), 2.0, 0.0, 0.012),
        Link("proximal", (0, 1, 0), (0.0, 1.0), 2.0, 0.040, 0.0105),
        Link("middle", (0, 1, 0), (0.0, 1.0), 1.5, 0.030, 0.0095),
        Link("distal", (0, 1, 0), (0.0, 1.4), 1.0, 0.028, 0.009),
    ]
    thumb_base = palm.add_body(name="thumb_base", pos=[0.018, 0.034, 0.02], quat=_rot_x(-0.93))
    _chain(spec, thumb_base, "thumb", [0.0, 0.0, 0.0], thumb)
    return spec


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
