"""Articulated objects: the joint's kinematics by hand, the URDF reader, a demo carrying the angle, and
the distance to the nearer part."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from tests.human.arctic_layout import URDF, box_obj
from unibyd.errors import DemoError
from unibyd.human.articulation import ObjectJoint, part_signed_distance, posed_surface_points
from unibyd.human.demo import HandTrack, HumanDemo, load_demo
from unibyd.human.kinematics import resample
from unibyd.human.mesh import read_mesh, winding_numbers
from unibyd.human.mirror import mirror_demo
from unibyd.human.object_urdf import read_object_urdf
from unibyd.human.objects import ObjectGeometry


def test_a_quarter_turn_about_minus_z_by_hand() -> None:
    """Child point (1, 0, 0) at angle pi/2 about -z lands at (0, -1, 0) + the joint's origin."""
    joint = ObjectJoint(mesh="lid.obj", axis=(0.0, 0.0, -2.0), pos=(0.1, 0.0, 0.0))
    assert joint.axis == (0.0, 0.0, -1.0)  # normalised
    base = joint.to_base(np.array([[1.0, 0.0, 0.0]]), np.array([np.pi / 2]))
    np.testing.assert_allclose(base, [[[0.1, -1.0, 0.0]]], atol=1e-12)
    np.testing.assert_allclose(joint.to_child(base, np.array([np.pi / 2])), [[[1.0, 0.0, 0.0]]], atol=1e-12)


def test_the_joint_frame_rotates_the_axis() -> None:
    """A joint frame turned 90 deg about x (URDF rpy) spins the child about the base's -y for axis +z."""
    joint = ObjectJoint(mesh="lid.obj", axis=(0.0, 0.0, 1.0), quat=(np.cos(np.pi / 4), np.sin(np.pi / 4), 0.0, 0.0))
    rot = joint.child_rotation(np.array([0.3]))[0]
    np.testing.assert_allclose(rot @ np.array([0.0, 0.0, 1.0]), [0.0, -1.0, 0.0], atol=1e-12)  # the axis stays put
    with pytest.raises(DemoError, match="no direction"):
        ObjectJoint(mesh="lid.obj", axis=(0.0, 0.0, 0.0))
    with pytest.raises(DemoError, match="lower limit"):
        ObjectJoint(mesh="lid.obj", lower=1.0, upper=0.5)


def _object(tmp_path: Path) -> ObjectGeometry:
    (tmp_path / "box").mkdir()
    box_obj(tmp_path / "box" / "bottom.obj", [-0.1, -0.1, 0.0], [0.1, 0.1, 0.1])
    box_obj(tmp_path / "box" / "top.obj", [0.0, -0.1, 0.1], [0.2, 0.1, 0.11])
    (tmp_path / "box" / "box.urdf").write_text(URDF.format(name="box"))
    return read_object_urdf(tmp_path / "box" / "box.urdf")


def test_urdf_reader_and_its_errors(tmp_path: Path) -> None:
    obj = _object(tmp_path)
    assert obj.name == "box" and obj.mesh == "bottom.obj" and obj.mass == 0.9  # the collision mesh
    assert obj.joint is not None and obj.joint.mesh == "top.obj" and obj.joint.name == "rotation"
    assert (obj.joint.lower, obj.joint.upper, obj.joint.friction) == (0.0, 2.5, 0.0001)
    assert ObjectGeometry.from_json(obj.to_json()) == obj
    bad = tmp_path / "bad.urdf"
    for text, match in (
        ("<robot", "not a readable URDF"),
        (URDF.replace('type="revolute"', 'type="prismatic"'), "only revolute"),
        (URDF.replace("top.obj", "gone.obj").replace("bottom.obj", "bottom.obj"), "none of its meshes exists"),
        (URDF.replace("</robot>", '<link name="x"/></robot>'), "3 links and 1 joints"),
        (URDF.replace('<axis xyz="0 0 -1"/>', '<axis xyz="0 a -1"/>'), "is not 3 numbers"),
    ):
        bad.write_text(text.format(name="box") if "{name}" in text else text)
        if "gone.obj" in text or "revolute" not in text or "a -1" in text or "<link" in text:
            (tmp_path / "top.obj").write_bytes((tmp_path / "box" / "top.obj").read_bytes())
            (tmp_path / "bottom.obj").write_bytes((tmp_path / "box" / "bottom.obj").read_bytes())
        with pytest.raises(DemoError, match=match):
            read_object_urdf(bad)


def _demo(obj: ObjectGeometry, tmp_path: Path, frames: int = 5) -> HumanDemo:
    t = frames
    hand = HandTrack("right", np.full((t, 21, 3), 0.5), np.full((t, 3), 0.5), np.tile([1.0, 0, 0, 0], (t, 1)))
    return HumanDemo(
        hands=(hand,),
        obj_pos=np.zeros((t, 3)),
        obj_quat=np.tile([1.0, 0, 0, 0], (t, 1)),
        obj=obj,
        fps=10.0,
        obj_angle=np.linspace(0.0, 1.0, t),
        path=tmp_path / "d.npz",
    )


def test_a_demo_carries_the_angle_through_io_crop_and_resampling(tmp_path: Path) -> None:
    obj = _object(tmp_path)
    demo = _demo(obj, tmp_path)
    back = load_demo(demo.save(tmp_path / "d.npz"))
    assert back.obj == obj and back.obj_angle is not None
    np.testing.assert_allclose(back.obj_angle, np.linspace(0.0, 1.0, 5), atol=1e-7)
    assert back.frames(slice(1, 3)).obj_angle.tolist() == pytest.approx([0.25, 0.5])  # type: ignore[union-attr]
    fine = resample(back, 20.0)  # the angle is linear in time: interpolation is exact
    np.testing.assert_allclose(fine.obj_angle, np.linspace(0.0, 1.0, 9), atol=1e-6)  # type: ignore[arg-type]
    with pytest.raises(DemoError, match=r"has no obj_angle .* articulated"):
        dataclasses.replace(demo, obj_angle=None)
    with pytest.raises(DemoError, match=r"has an obj_angle .* rigid"):
        dataclasses.replace(demo, obj=ObjectGeometry("box", kind="box", size=(0.1, 0.1, 0.1)))
    with pytest.raises(DemoError, match="obj_angle has NaN"):
        dataclasses.replace(demo, obj_angle=np.array([0.0, np.nan, 0.0, 0.0, 0.0]))
    with pytest.raises(DemoError, match=r"mirroring .* articulated"):
        mirror_demo(demo)


def test_the_distance_is_to_the_nearer_part(tmp_path: Path) -> None:
    """The lid (x 0-0.2, y -0.1-0.1, z 0.1-0.11 at angle 0) turned by pi/2 about -z lies over y 0-(-0.2):
    a point above it is 1 cm from it; with the lid closed, the point is 5.1 cm from the lid's edge (and
    5.4 cm from the base's)."""
    demo = _demo(_object(tmp_path), tmp_path)
    shape = demo.shape()
    point = np.array([[[0.05, -0.15, 0.12]]])
    at_open = part_signed_distance(shape, point, np.array([np.pi / 2]), exact_within=np.inf)
    assert at_open[0, 0] == pytest.approx(0.01, abs=1e-9)  # above the turned lid's top face
    closed = part_signed_distance(shape, point, np.array([0.0]), exact_within=np.inf)
    assert closed[0, 0] == pytest.approx(np.hypot(0.05, 0.01), abs=1e-9)  # the closed lid's edge
    with pytest.raises(DemoError, match="need the joint angle"):
        part_signed_distance(shape, point, None)
    pts = posed_surface_points(shape, np.array([0.0, np.pi / 2]))
    assert pts.shape == (2, 16, 3) and pts[1, 8:, 1].min() == pytest.approx(-0.2)


def test_far_points_beside_a_thin_part_are_outside(tmp_path: Path) -> None:
    """A 4 mm slab: 15 cm off its face, the nearest candidate triangles can read 'inside'; the winding
    number decides. The signs must match the exact computation."""
    mesh = read_mesh(box_obj(tmp_path / "slab.obj", [-0.15, -0.002, -0.15], [0.15, 0.002, 0.15]))
    rng = np.random.default_rng(0)
    pts = rng.uniform([-0.3, -0.3, -0.3], [0.3, 0.3, 0.3], size=(400, 3))
    approx = mesh.signed_distance(pts, exact_within=0.02)
    exact = mesh.signed_distance(pts, exact_within=np.inf)
    assert (exact > 0).all() and (approx > 0).all()
    np.testing.assert_allclose(winding_numbers(np.array([[0.0, 0.0, 0.0], [0.0, 0.2, 0.0]]), mesh.vertices[mesh.faces]), [1.0, 0.0], atol=1e-9)  # fmt: skip


def test_an_angle_past_the_joints_limits_is_a_warning_and_a_jump_an_error(tmp_path: Path) -> None:
    from unibyd.human.validate import validate_demo

    demo = _demo(_object(tmp_path), tmp_path)
    past = dataclasses.replace(demo, obj_angle=np.array([0.0, 1.0, 2.0, 2.6, 2.7]))  # the URDF's upper is 2.5
    codes = {p.code: p.severity for p in validate_demo(past)[0]}
    assert codes.get("joint_limit") == "warning" and "joint_speed" not in codes
    jump = dataclasses.replace(demo, obj_angle=np.array([0.0, 0.0, 2.0, 0.0, 0.0]))  # 2 rad in 0.1 s: 20 rad/s
    assert "joint_speed" not in {p.code for p in validate_demo(jump)[0]}
    jump = dataclasses.replace(demo, obj_angle=np.array([0.0, 0.0, 2.4, 0.0, 0.0]), fps=30.0)  # 72 rad/s
    assert {p.code: p.severity for p in validate_demo(jump)[0]}.get("joint_speed") == "error"
