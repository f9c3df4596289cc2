"""An object described by a URDF: one rigid link, or two links on one revolute joint (ARCTIC's objects).

Read: each link's collision mesh (else its visual mesh, when that file exists), its mass, and the
joint's origin, axis, limits and dynamics. A link named `world` and a fixed joint to it (a
`*_fixed_base.urdf`) are skipped: the base's pose comes from the demonstration.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from unibyd.errors import DemoError
from unibyd.human.articulation import ObjectJoint
from unibyd.human.objects import ObjectGeometry
from unibyd.human.rotations import quat_wxyz


def read_object_urdf(path: Path | str, name: str | None = None, absolute: bool = False) -> ObjectGeometry:
    """The object of the URDF `path`: a rigid mesh object, or an articulated one (`ObjectGeometry.joint`).

    Mesh file names are kept as the URDF gives them (relative to its folder, found on the mesh search
    path like any object's) unless `absolute`. `name` defaults to the robot's name. `DemoError` names
    what is missing or unsupported.
    """
    path = Path(path)
    try:
        root = ET.parse(path).getroot()
    except (OSError, ET.ParseError) as err:
        raise DemoError(f"object URDF {path}: not a readable URDF file: {err}") from err
    obj_name = name or root.get("name") or path.stem
    links = {link.get("name", ""): link for link in root.findall("link") if link.get("name") != "world"}
    joints = [j for j in root.findall("joint") if (j.find("parent") is not None and _attr(j, "parent") != "world")]
    if not links:
        raise DemoError(f"object URDF {path}: no <link>")
    if len(links) == 1 and not joints:
        (link,) = links.values()
        mesh, mass = _link_mesh(link, path, absolute), _mass(link)
        return ObjectGeometry(obj_name, mesh=mesh, mass=mass)
    if len(links) != 2 or len(joints) != 1:
        raise DemoError(
            f"object URDF {path}: {len(links)} links and {len(joints)} joints; an object has one link, or two on "
            "one joint"
        )
    joint = joints[0]
    kind = joint.get("type", "")
    if kind not in ("revolute", "continuous"):
        raise DemoError(f"object URDF {path}: joint {joint.get('name')!r} is {kind!r}; only revolute joints are read")
    parent, child = _attr(joint, "parent"), _attr(joint, "child")
    if parent not in links or child not in links:
        raise DemoError(f"object URDF {path}: joint {joint.get('name')!r} joins unknown links {parent!r}, {child!r}")
    origin = joint.find("origin")
    xyz = _floats(origin.get("xyz") if origin is not None else None, 3, path)
    rpy = _floats(origin.get("rpy") if origin is not None else None, 3, path)
    axis_el = joint.find("axis")
    axis = _floats(axis_el.get("xyz") if axis_el is not None else "1 0 0", 3, path)
    limit = joint.find("limit")
    if kind == "continuous":
        lower, upper = -math.inf, math.inf
    elif limit is None:
        raise DemoError(f"object URDF {path}: revolute joint {joint.get('name')!r} has no <limit>")
    else:
        lower, upper = float(limit.get("lower", "0")), float(limit.get("upper", "0"))
    dyn = joint.find("dynamics")
    quat = quat_wxyz(Rotation.from_euler("xyz", rpy))  # URDF rpy: fixed-axis roll, pitch, yaw
    hinge = ObjectJoint(
        mesh=_link_mesh(links[child], path, absolute),
        axis=(axis[0], axis[1], axis[2]),
        pos=(xyz[0], xyz[1], xyz[2]),
        quat=(float(quat[0]), float(quat[1]), float(quat[2]), float(quat[3])),
        lower=lower,
        upper=upper,
        mass=_mass(links[child]),
        damping=float(dyn.get("damping", "0")) if dyn is not None else 0.0,
        friction=float(dyn.get("friction", "0")) if dyn is not None else 0.0,
        name=joint.get("name", "hinge"),
    )
    return ObjectGeometry(
        obj_name, mesh=_link_mesh(links[parent], path, absolute), mass=_mass(links[parent]), joint=hinge
    )


def _attr(joint: ET.Element, tag: str) -> str:
    el = joint.find(tag)
    return "" if el is None else el.get("link", "")


def _floats(text: str | None, n: int, path: Path) -> list[float]:
    if text is None:
        return [0.0] * n
    try:
        values = [float(v) for v in text.split()]
    except ValueError as err:
        raise DemoError(f"object URDF {path}: {text!r} is not {n} numbers") from err
    if len(values) != n or not np.all(np.isfinite(values)):
        raise DemoError(f"object URDF {path}: {text!r} is not {n} finite numbers")
    return values


def _mass(link: ET.Element) -> float | None:
    el = link.find("inertial/mass")
    if el is None:
        return None
    mass = float(el.get("value", "0"))
    return mass if mass > 0 else None


def _link_mesh(link: ET.Element, path: Path, absolute: bool) -> str:
    """The link's collision mesh file (or its visual one, when the collision mesh is missing)."""
    names = [
        el.get("filename", "")
        for tag in ("collision", "visual")
        for el in link.findall(f"{tag}/geometry/mesh")
        if el.get("filename")
    ]
    if not names:
        raise DemoError(f"object URDF {path}: link {link.get('name')!r} has no mesh")
    for file in names:
        file = file.removeprefix("package://").removeprefix("file://")
        full = path.parent / file
        if full.is_file():
            return str(full.resolve()) if absolute else file
    raise DemoError(f"object URDF {path}: link {link.get('name')!r}: none of its meshes exists ({', '.join(names)})")
