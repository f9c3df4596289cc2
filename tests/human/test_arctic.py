"""ARCTIC conversion: a layout written by the test (exact ground truth), then the real sequences of
../shared/data/arctic (skipped without them)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from tests.human.arctic_layout import write_arctic
from unibyd.errors import DemoError
from unibyd.human.articulation import part_signed_distance
from unibyd.human.convert import convert
from unibyd.human.convert.arctic import (
    ARCTIC_TO_MANO,
    MANO_TO_WRIST,
    convert_arctic,
    find_sequences,
    load_sequence,
    table_footprint,
)
from unibyd.human.demo import Side, load_demo
from unibyd.human.inspect import summarize
from unibyd.human.rotations import matrices, to_local
from unibyd.human.skeleton import PALM_KEYPOINTS, PALM_TEMPLATE, TIPS


def test_converts_a_written_layout_exactly(tmp_path: Path) -> None:
    src, out = tmp_path / "arctic", tmp_path / "out"
    truth = write_arctic(src, frames=40, lead=3, tail=5)
    write_arctic(src, name="scissors_use_01", with_object=False)
    rows = {r["sequence"]: r for r in convert_arctic(src, out, progress=False)}
    assert "no object track" in rows["s1/scissors_use_01"]["skipped"]
    row = rows["s1/box_use_01"]
    assert row["placeholders_cut"] == {"start": 3, "end": 5} and row["frames"] == 32
    demo = load_demo(row["file"])
    keep = slice(3, 35)
    for side in ("right", "left"):
        hand = demo.hand(side)
        np.testing.assert_allclose(hand.joints, truth[f"{side}_joints"][keep], atol=1e-6)  # MANO order, metres
        np.testing.assert_allclose(hand.wrist_pos, truth[f"{side}_joints"][keep, 0], atol=1e-6)
        np.testing.assert_allclose(matrices(hand.wrist_quat), truth[f"{side}_rot"][keep], atol=1e-6)
    np.testing.assert_allclose(demo.obj_pos, truth["obj_pos"][keep], atol=1e-6)  # from millimetres
    np.testing.assert_allclose(matrices(demo.obj_quat), truth["obj_rot"][keep], atol=1e-6)
    assert demo.obj_angle is not None
    np.testing.assert_allclose(demo.obj_angle, truth["angle"][keep], atol=1e-6)
    assert demo.fps == 30.0 and demo.table_pos[2] == pytest.approx(0.95)  # the first kept frame's lowest point
    joint = demo.obj.joint
    assert joint is not None and (joint.lower, joint.upper) == (0.0, 2.5) and joint.axis == (0.0, 0.0, -1.0)
    assert (demo.obj.mass, joint.mass, joint.damping) == (0.9, 0.1, 0.05)
    shape = demo.shape()  # the meshes were copied beside the demo
    assert shape.child is not None and shape.child.mesh_path == out / "box" / "top.obj"
    assert json.loads((out / "arctic_report.json").read_text())[0]["sequence"] == "s1/box_use_01"


def test_the_table_stops_where_a_hand_goes_under_its_top(tmp_path: Path) -> None:
    write_arctic(tmp_path / "a")
    convert_arctic(tmp_path / "a", tmp_path / "out", progress=False, decompose=False)
    demo = load_demo(tmp_path / "out" / "s1_box_use_01.npz")
    lo, hi = table_footprint(demo, demo.shape())
    assert demo.meta["table_half_extents"][:2] == pytest.approx([0.6, 0.45])  # no hand below the top: full reach
    right = demo.hand("right")
    right.joints[7, 8] = [0.5, 0.25, 0.9]  # beside the box (x), over its footprint's y, 5 cm under the top
    right.joints[9, 8] = [0.05, 0.2, 0.9]  # under the box's own footprint: the box stood there, not cut
    lo2, hi2 = table_footprint(demo, demo.shape())
    assert hi2[0] == pytest.approx(0.5) and (lo2 == lo).all() and hi2[1] == hi[1]


def test_the_registry_runs_the_converter_and_bad_folders_say_why(tmp_path: Path) -> None:
    write_arctic(tmp_path / "a")
    assert [p.name for p in convert("arctic", tmp_path / "a", tmp_path / "out")] == ["s1_box_use_01.npz"]
    with pytest.raises(DemoError, match="not an ARCTIC folder"):
        find_sequences(tmp_path)
    with pytest.raises(DemoError, match=r"no ARCTIC sequences .* matching laptop"):
        find_sequences(tmp_path / "a", only=["laptop"])
    (tmp_path / "a" / "arctic" / "box" / "box.urdf").unlink()
    with pytest.raises(DemoError, match=r"URDF .* is missing"):
        load_sequence(find_sequences(tmp_path / "a")[0])


def test_a_sequence_of_placeholders_only_is_refused(tmp_path: Path) -> None:
    write_arctic(tmp_path, frames=6, lead=3, tail=3)
    with pytest.raises(DemoError, match="every frame is a placeholder"):
        load_sequence(find_sequences(tmp_path)[0])


@pytest.fixture(scope="module")
def arctic_dir(shared: Path) -> Path:
    path = shared / "data" / "arctic"
    if not (path / "mano_double").is_dir():
        pytest.skip("no ARCTIC demonstrations in the shared data")
    return path


@pytest.fixture(scope="module")
def converted(arctic_dir: Path, tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, list[dict]]:
    out = tmp_path_factory.mktemp("arctic")
    return out, convert_arctic(arctic_dir, out, progress=False, decompose=False)  # pieces: test_decompose


def test_every_real_sequence_with_an_object_converts(converted: tuple[Path, list[dict]]) -> None:
    _, rows = converted
    skipped = [r["sequence"] for r in rows if "skipped" in r]
    assert len(rows) == 71 and len(skipped) == 6 and all("scissors" in s for s in skipped)
    done = [r for r in rows if "file" in r]
    assert all(0.949 <= r["table_z"] <= 0.955 for r in done)  # the README's table top
    assert all(3 <= r["placeholders_cut"]["start"] + r["placeholders_cut"]["end"] <= 34 for r in done)
    box = next(r for r in done if r["sequence"] == "s1/box_use_01")
    assert box["table_xy_m"][1][1] < 0.05  # its hands hang past the table's front edge, by the box's front
    uses = [r for r in done if r["action"] == "use"]
    assert all(r["angle_range_rad"][1] > 1.0 for r in uses)  # `use` sequences open the object


def test_mano_to_wrist_matches_the_palm_keypoints(arctic_dir: Path) -> None:
    """UniBYD's wrist frame built from MANO's global orientation holds the palm keypoints where the
    GRAB-measured template has them, within a few degrees (two subjects, both sides)."""
    for label in ("s1/box_use_01", "s2/laptop_grab_01"):
        subject, name = label.split("/")
        mano = np.load(arctic_dir / "mano_double" / subject / f"{name}.mano.npy", allow_pickle=True).item()
        sides: tuple[tuple[Side, float], ...] = (("right", 1.0), ("left", -1.0))
        for side, mirror in sides:
            kp = np.load(arctic_dir / "mano_double" / "ee" / subject / f"{name}_{side[0]}.npy")[:, list(ARCTIC_TO_MANO)]
            k = len(kp) // 2
            frame = Rotation.from_rotvec(mano[side]["rot"][k]).as_matrix() @ MANO_TO_WRIST[side]
            template = PALM_TEMPLATE * np.array([1.0, mirror, 1.0])
            fit = Rotation.align_vectors(kp[k, list(PALM_KEYPOINTS)] - kp[k, 0], template)[0]
            off = np.degrees((Rotation.from_matrix(frame).inv() * fit).magnitude())
            assert off < 3.0, (label, side, off)


def test_the_lid_opens_the_way_the_hands_push_it(converted: tuple[Path, list[dict]]) -> None:
    """The stored angle turns the moving part about the URDF's axis to where the fingertips are: with the
    angle negated, they are far from it."""
    out, _ = converted
    for name in ("s1_box_use_01", "s1_microwave_use_01"):
        demo = load_demo(out / f"{name}.npz")
        shape, angle = demo.shape(), demo.obj_angle
        assert angle is not None and shape.child is not None and demo.obj.joint is not None
        opened = np.flatnonzero(angle > 0.5)
        tips = np.concatenate([h.joints[opened][:, list(TIPS)] for h in demo.hands], axis=1)
        local = to_local(tips, demo.obj_pos[opened], demo.obj_quat[opened])
        near = {}
        for sign in (1.0, -1.0):
            lid = shape.child.signed_distance(demo.obj.joint.to_child(local, sign * angle[opened]), 0.05)
            near[sign] = float(np.median(np.abs(lid).min(axis=1)))
        assert near[1.0] < 0.01 < 0.05 < near[-1.0], near
        both = part_signed_distance(shape, local, angle[opened], 0.05)
        assert float(np.median(np.abs(both).min(axis=1))) <= near[1.0] + 1e-9


def test_real_sequences_inspect_valid_with_a_window(converted: tuple[Path, list[dict]]) -> None:
    """Both hands hold the object (fingertip contacts on either part); the thin laptop once read as
    fingertips deep inside it (a distance's sign 20 cm away), which the winding-number check fixed."""
    out, _ = converted
    for name in ("s1_box_use_01", "s1_laptop_use_01"):
        info, _ = summarize(load_demo(out / f"{name}.npz"))
        assert info["valid"] and info["window"] is not None, info["problems"]
        assert min(info["held_fraction"].values()) > 0.5
    ketchup = load_demo(out / "s2_ketchup_use_04.npz")  # opened to 3.18 rad, past its URDF's 2.5
    assert ketchup.obj.joint is not None and ketchup.obj.joint.upper == pytest.approx(3.18 + 0.05, abs=0.01)
    assert ketchup.obj.joint.lower == 0.0 and ketchup.meta["conversion"]["beyond_urdf_limits_rad"] > 0.6
    info, _ = summarize(ketchup)
    assert info["valid"] and not info["problems"]
