"""The demo format: GRAB files load as they are, save/load round trips, and bad files are named."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from unibyd.errors import DemoError
from unibyd.human.demo import HandTrack, HumanDemo, load_demo
from unibyd.human.objects import OBJECT_PATH_ENV, ObjectGeometry
from unibyd.human.rotations import to_world


def _box_demo(sides: tuple[str, ...] = ("right",), t: int = 20) -> HumanDemo:
    rng = np.random.default_rng(0)
    local = rng.normal(scale=0.05, size=(21, 3))
    hands = []
    for k, side in enumerate(sides):
        pos = np.stack([np.linspace(0, 0.1, t), np.full(t, 0.1 * k), np.full(t, 0.2)], axis=1)
        quat = np.tile([1.0, 0.0, 0.0, 0.0], (t, 1))
        hands.append(HandTrack(side, to_world(local, pos, quat), pos, quat))  # type: ignore[arg-type]
    return HumanDemo(
        hands=tuple(hands),
        obj_pos=np.tile([0.0, 0.0, 0.03], (t, 1)),
        obj_quat=np.tile([1.0, 0.0, 0.0, 0.0], (t, 1)),
        obj=ObjectGeometry("crate", kind="box", size=(0.03, 0.04, 0.03), mass=0.2),
        fps=30.0,
        source="test",
        meta={"task": "unit"},
    )


def test_grab_file_loads_as_is(grab) -> None:
    demo = grab("apple_lift")
    assert demo.sides == ("right",)
    assert demo.hands[0].joints.shape == (demo.num_frames, 21, 3)
    assert demo.fps == 120.0 and demo.obj.name == "apple" and demo.obj.kind == "mesh"
    # the README's invariant: joints[t] = R(wrist_quat[t]) @ local + wrist_pos[t], the wrist keypoint is the root
    np.testing.assert_allclose(demo.hands[0].joints[:, 0], demo.hands[0].wrist_pos, atol=1e-5)


@pytest.mark.parametrize("sides", [("right",), ("left",), ("right", "left")])
def test_save_load_round_trip(tmp_path: Path, sides: tuple[str, ...]) -> None:
    demo = _box_demo(sides)
    back = load_demo(demo.save(tmp_path / "d.npz"))
    assert back.sides == demo.sides and back.obj == demo.obj and back.meta == demo.meta
    assert back.source == "test" and back.fps == 30.0
    for a, b in zip(demo.hands, back.hands, strict=True):
        np.testing.assert_allclose(a.joints, b.joints, atol=1e-6)
        np.testing.assert_allclose(a.wrist_quat, b.wrist_quat, atol=1e-7)
    np.testing.assert_allclose(back.obj_pos, demo.obj_pos, atol=1e-7)
    assert not list(tmp_path.glob(".*tmp")), "the atomic write left a temporary file"


def test_grab_round_trip_keeps_grab_layout(grab, tmp_path: Path) -> None:
    demo = grab("mug_lift").frames(slice(0, 50))
    path = demo.save(tmp_path / "mug.npz")
    keys = set(np.load(path).files)
    assert {"joints", "wrist_pos", "wrist_quat", "obj_pos", "obj_quat", "obj_name", "side", "fps"} <= keys


def test_nan_named_with_frames() -> None:
    demo = _box_demo()
    joints = demo.hands[0].joints.copy()
    joints[[3, 7], 5, 1] = np.nan
    with pytest.raises(DemoError, match=r"right joints has NaN or inf values in 2 frames \(first: \[3, 7\]\)"):
        dataclasses.replace(demo, hands=(dataclasses.replace(demo.hands[0], joints=joints),))


def test_wrong_shape_named() -> None:
    demo = _box_demo()
    with pytest.raises(DemoError, match=r"obj_quat has shape \(20, 3\); expected \(T, 4\)"):
        dataclasses.replace(demo, obj_quat=demo.obj_quat[:, :3])


def test_bad_files(tmp_path: Path) -> None:
    with pytest.raises(DemoError, match="does not exist"):
        load_demo(tmp_path / "nope.npz")
    (tmp_path / "junk.npz").write_bytes(b"not a zip")
    with pytest.raises(DemoError, match=r"not a readable \.npz"):
        load_demo(tmp_path / "junk.npz")
    np.savez(tmp_path / "partial.npz", joints=np.zeros((5, 21, 3)))
    with pytest.raises(DemoError, match="has no 'wrist_pos' array"):
        load_demo(tmp_path / "partial.npz")


def test_bad_primitive_geometry() -> None:
    with pytest.raises(DemoError, match="a box needs 3 positive sizes"):
        ObjectGeometry("b", kind="box", size=(0.1, 0.1))
    with pytest.raises(DemoError, match="unknown kind 'cone'"):
        ObjectGeometry("c", kind="cone", size=(0.1,))  # type: ignore[arg-type]


def test_mesh_search_path(grab, shared: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    demo = grab("apple_lift")
    monkeypatch.setenv("XDG_DATA_HOME", str(tmp_path / "xdg"))
    monkeypatch.delenv(OBJECT_PATH_ENV, raising=False)
    with pytest.raises(DemoError, match=r"object 'apple': mesh apple.stl or apple.obj not found .*UNIBYD_OBJECT_PATH"):
        demo.shape()
    # the environment variable
    monkeypatch.setenv(OBJECT_PATH_ENV, str(shared / "assets" / "objects"))
    shape = demo.shape()
    assert shape.mesh_path == shared / "assets" / "objects" / "apple" / "apple.stl"
    assert len(shape.collision_paths) > 1 and all(p.name.startswith("contact") for p in shape.collision_paths)
    # the demo's own folder: a copy of the demo beside an objects/ folder
    monkeypatch.delenv(OBJECT_PATH_ENV)
    (tmp_path / "mine" / "objects" / "apple").mkdir(parents=True)
    (tmp_path / "mine" / "objects" / "apple" / "apple.stl").write_bytes(shape.mesh_path.read_bytes())
    local = load_demo(demo.frames(slice(0, 10)).save(tmp_path / "mine" / "apple.npz"))
    assert local.shape().mesh_path == tmp_path / "mine" / "objects" / "apple" / "apple.stl"
