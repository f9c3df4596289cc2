"""URDF hands: resolve mesh paths, drop unreadable visuals, keep collisions, hand the rest to MuJoCo.

MuJoCo's own URDF compiler does the conversion (mimic joints become joint equality constraints,
`effort` becomes the joint's actuator force range). Before it runs we rewrite mesh file names to
absolute paths (`package://` and relative), drop `<visual>` elements whose mesh is missing or in a
format MuJoCo cannot read (`.glb`, `.dae`), and fail clearly on a missing collision mesh.
"""

from __future__ import annotations

import os
import xml.etree.ElementTree as ET
from pathlib import Path

import mujoco

from unibyd.errors import HandError

READABLE_MESHES = (".stl", ".obj", ".msh")


def _resolve_mesh(filename: str, urdf_dir: Path) -> Path:
    """Absolute path of a URDF mesh reference (`package://pkg/x`, `file://x`, or relative)."""
    if filename.startswith("file://"):
        filename = filename[len("file://") :]
    if filename.startswith("package://"):
        rest = filename[len("package://") :]
        parts = Path(rest).parts[1:]  # drop the package name; search upwards from the URDF
        for base in (urdf_dir, *urdf_dir.parents):
            candidate = base.joinpath(*parts)
            if candidate.is_file():
                return candidate
        return urdf_dir.joinpath(*parts)
    path = Path(filename)
    return path if path.is_absolute() else (urdf_dir / path).resolve()


def urdf_to_xml(path: Path) -> tuple[str, list[str]]:
    """The URDF at `path` prepared for MuJoCo, and the list of dropped visual meshes."""
    if not path.is_file():
        raise HandError(f"URDF file not found: {path}")
    try:
        robot = ET.parse(path).getroot()
    except ET.ParseError as e:
        raise HandError(f"malformed URDF {path}: {e}") from None
    if robot.tag != "robot":
        raise HandError(f"{path} is not a URDF: its root element is <{robot.tag}>, expected <robot>")
    dropped: list[str] = []
    for link in robot.iter("link"):
        for tag in ("visual", "collision"):
            for el in list(link.findall(tag)):
                mesh = el.find("geometry/mesh")
                if mesh is None or not mesh.get("filename"):
                    continue
                file = _resolve_mesh(mesh.get("filename", ""), path.parent)
                readable = file.is_file() and file.suffix.lower() in READABLE_MESHES and os.access(file, os.R_OK)
                if readable:
                    mesh.set("filename", str(file))
                elif tag == "visual":
                    link.remove(el)
                    dropped.append(str(file))
                else:
                    why = "is missing" if not file.is_file() else f"has an unsupported format ({file.suffix})"
                    raise HandError(
                        f"URDF {path.name}: collision mesh of link {link.get('name')!r} {why}: {file}; "
                        f"MuJoCo reads {', '.join(READABLE_MESHES)}"
                    )
    for old in robot.findall("mujoco"):
        robot.remove(old)
    ext = ET.SubElement(robot, "mujoco")
    ET.SubElement(
        ext,
        "compiler",
        {"strippath": "false", "discardvisual": "false", "fusestatic": "false", "balanceinertia": "true"},
    )
    return ET.tostring(robot, encoding="unicode"), dropped


def load_urdf(path: Path) -> tuple[mujoco.MjSpec, list[str]]:
    """A MuJoCo spec of the URDF hand at `path` (visuals kept where readable), and the dropped visuals."""
    xml, dropped = urdf_to_xml(path)
    try:
        return mujoco.MjSpec.from_string(xml), dropped
    except ValueError as e:
        raise HandError(f"MuJoCo cannot read URDF {path}: {e}") from None
